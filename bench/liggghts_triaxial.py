#!/usr/bin/python3
"""bench/liggghts_triaxial.py - tcrig's triaxial test run again in LIGGGHTS, and the two curves
compared (docs/twin-triaxial.md, "Cross-check against LIGGGHTS").

Given a sample `tcrig twin --triaxial --export-sample DIR` wrote (DIR/sample-<kPa>.data and
.json) it writes the walls' meshes and the LIGGGHTS input (bench/liggghts-triaxial.in filled in,
then tcrig's platen path as one run per stretch of constant rate), runs liggghts, reads the
deviator–axial strain curve from its records and compares it with the curve of the same
confining stress in `tcrig twin --triaxial --json`: the largest and rms difference of the
deviator at matched strains up to tcrig's peak (of tcrig's peak), the peaks, the elastic-stage
slopes. Used by bench/liggghts-triaxial.sh and tests/integration/test_liggghts_crosscheck.py.

What LIGGGHTS cannot take from tcrig, and what stands in:
- PFC's local damping (α = local_damping on each particle's unbalanced force and moment):
  LIGGGHTS has none. A viscous dashpot at each contact, normal and tangential, at the fraction
  of critical damping ζ = α/π, which dissipates the same share of a cycle's energy in a
  spring-mass oscillator (local damping: 4α of the stored energy a cycle; viscous: 4πζ).
- tcrig's servo (each side wall moved by its relative stress error and that error's sum):
  LIGGGHTS' own servo wall (mesh/surface/stress/servo), a PI controller on the same relative
  error with the same gains: kp · vel_max = tcrig's step a step, ki matched to tcrig's integral.
"""
import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
TEMPLATE = os.path.join(HERE, "liggghts-triaxial.in")
SERVO_SCALE = 0.25  # LIGGGHTS' servo gains, of tcrig's (render)
BRANCH_UPTO = 0.7   # the pre-peak branch: tcrig's curve up to this fraction of its peak


def damping_ratio(alpha):
    """The viscous fraction of critical damping that takes a cycle's energy as local damping α."""
    return alpha / math.pi


def contact_damping(p, zeta=None):
    """gamman, gammat per pair of types (LIGGGHTS multiplies them by the pair's effective mass
    unless absolute_damping is on): ζ of critical (default damping_ratio of tcrig's local
    damping), 2 ζ sqrt(k / m_eff)."""
    m = p["class_inertial_mass_kg"]
    nc = len(m)
    if zeta is None:
        zeta = damping_ratio(p["local_damping"])
    kn, ks = p["law"]["kn_N_m"], p["law"]["ks_N_m"]
    gn = [[0.0] * (nc + 1) for _ in range(nc + 1)]
    gt = [[0.0] * (nc + 1) for _ in range(nc + 1)]
    for a in range(nc + 1):
        for b in range(nc + 1):
            if a == nc and b == nc:
                continue
            if a < nc and b < nc:
                meff = m[a] * m[b] / (m[a] + m[b])
            else:
                meff = m[a if a < nc else b]
            gn[a][b] = 2 * zeta * math.sqrt(kn[a][b] / meff)
            gt[a][b] = 2 * zeta * math.sqrt(ks[a][b] / meff)
    return gn, gt


def flat(mat):
    return " ".join("%.17g" % v for row in mat for v in row)


def write_stl(path, corners):
    """A rectangle (four corners in order) as two triangles, ASCII STL."""
    a, b, c, d = corners
    with open(path, "w") as f:
        f.write("solid wall\n")
        for tri in ((a, b, c), (a, c, d)):
            f.write(" facet normal 0 0 0\n  outer loop\n")
            for v in tri:
                f.write("   vertex %.17g %.17g %.17g\n" % tuple(v))
            f.write("  endloop\n endfacet\n")
        f.write("endsolid wall\n")


def write_walls(p, work):
    """The six walls as meshes half the sample's side larger than it each way (the sample
    never reaches their edges), at tcrig's walls' places; their centres (the servo's com)."""
    lo, hi = p["lo"], p["hi"]
    m = [0.5 * (hi[k] - lo[k]) for k in range(3)]
    coms = {}
    for name, ax, at in (("xlo", 0, lo[0]), ("xhi", 0, hi[0]), ("ylo", 1, lo[1]),
                         ("yhi", 1, hi[1]), ("bot", 2, lo[2]), ("top", 2, hi[2])):
        a, b = (ax + 1) % 3, (ax + 2) % 3
        pts = []
        for ua, ub in ((lo[a] - m[a], lo[b] - m[b]), (hi[a] + m[a], lo[b] - m[b]),
                       (hi[a] + m[a], hi[b] + m[b]), (lo[a] - m[a], hi[b] + m[b])):
            v = [0.0, 0.0, 0.0]
            v[ax], v[a], v[b] = at, ua, ub
            pts.append(v)
        write_stl(os.path.join(work, name + ".stl"), pts)
        c = [0.5 * (lo[k] + hi[k]) for k in range(3)]
        c[ax] = at
        coms[name] = " ".join("%.17g" % v for v in c)
    return coms


def shear_runs(p, end_strain):
    """The platen's path as LIGGGHTS runs: per segment its rate (m/s, down) and where the
    platen starts it, so that v_ztop is its height at every step. Returns the text and the
    path as (first step, steps, strain a step, in cycle) up to end_strain."""
    H0 = p["hi"][2] - p["lo"][2]
    dt = p["dt_s"]
    z = p["hi"][2]
    step = 0
    strain = 0.0
    lines, path = [], []
    for first, n, de, cyc in p["platen_path"]:
        if strain > end_strain:
            break
        if de > 0 and strain + n * de > end_strain:
            n = min(n, int((end_strain - strain) / de) + 1)
        v = -H0 * de / dt
        lines.append("variable vz equal %.17g" % v)
        lines.append("variable ztop equal %.17g+%.17g*(step-%d)" % (z, v * dt, step))
        lines.append("run %d%s" % (n, "" if step == 0 else " pre no post no"))
        path.append((first, n, de, cyc))
        z += v * dt * n
        step += n
        strain += de * n
    return "\n".join(lines) + "\n", path


def render(p, data, work, end_strain, zeta=None):
    """The input file for the sample p (its data file `data`) in work; returns its path and
    the platen path it runs."""
    nc = len(p["class_radius_m"])
    nt = nc + 1
    gn, gt = contact_damping(p, zeta)
    coms = write_walls(p, work)
    step = p["servo"]["step_m"]
    dt = p["dt_s"]
    # tcrig: a wall moves step (e + ki Σe) a step, e its relative error; LIGGGHTS: vel_max (kp e
    # + ki Σ(e dt)), its move answering the force a step later. At tcrig's gains the walls
    # oscillate and lose the sample (one wall at 0, the opposite at twice σ3 within 500 steps);
    # at SERVO_SCALE of them they hold σ3 within 0.5 %. vel_max twice tcrig's proportional rate.
    vmax = 2 * step / dt
    kp = SERVO_SCALE * step / dt / vmax
    ki = SERVO_SCALE * p["servo"]["ki"] * step / dt / dt / vmax
    runs, path = shear_runs(p, end_strain)
    values = {
        "DATA": os.path.abspath(data), "DIR": os.path.abspath(work), "SKIN": "%.17g" % p["skin_m"],
        "NT": str(nt), "WALL": str(nt), "KN": flat(p["law"]["kn_N_m"]),
        "KT": flat(p["law"]["ks_N_m"]), "GN": flat(gn), "GT": flat(gt),
        "MU": flat(p["law"]["friction"]), "DT": "%.17g" % dt, "ZHI": "%.17g" % p["hi"][2],
        "ZLO": "%.17g" % p["lo"][2], "S3": "%.17g" % (p["confining_kPa"] * 1e3),
        "VMAX": "%.17g" % vmax, "KP": "%.17g" % kp, "KI": "%.17g" % ki,
        "EVERY": str(p["record_every"]),
        "XLO_COM": coms["xlo"], "XHI_COM": coms["xhi"], "YLO_COM": coms["ylo"],
        "YHI_COM": coms["yhi"],
    }
    with open(TEMPLATE) as f:
        text = f.read()
    for k, v in values.items():
        text = text.replace("@%s@" % k, v)
    left = re.findall(r"@[A-Z_]+@", text)
    if left:
        raise ValueError("bench/liggghts-triaxial.in: %s left unfilled" % ", ".join(left))
    path_in = os.path.join(work, "triaxial.in")
    with open(path_in, "w") as f:
        f.write(text + runs)
    return path_in, path


def run_liggghts(path_in, work, exe="liggghts"):
    """Runs LIGGGHTS on the input; returns its wall time. Raises with the log's tail on failure."""
    t0 = time.monotonic()
    log = os.path.join(work, "log.liggghts")
    r = subprocess.run([exe, "-in", path_in, "-log", log, "-screen", os.path.join(work, "screen.txt"),
                        "-nocite"],
                       cwd=work, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        tail = ""
        if os.path.exists(log):
            with open(log) as f:
                tail = "".join(f.readlines()[-15:])
        raise RuntimeError("liggghts exited %d:\n%s%s" % (r.returncode, r.stdout[-2000:], tail))
    return time.monotonic() - t0


def step_table(path):
    """Per LIGGGHTS step k (after k steps): the platen's strain and whether tcrig, at that
    step, is in its unload-reload cycle (whose records its curve leaves out)."""
    strain, cyc = [0.0], [False]
    for _, n, de, c in path:
        for _ in range(n):
            strain.append(strain[-1] + de)
            cyc.append(c)
    return strain, cyc


def read_curve(p, work, path):
    """The monotonic curve LIGGGHTS recorded: axial strain, deviator (Pa), as tcrig reads its
    own: σ1 the mean of the two platens' stresses on the area between the side walls, less σ3;
    also the side walls' largest relative stress error at each record (0 over the first 400
    steps, the platen starting from rest)."""
    s3 = p["confining_kPa"] * 1e3
    strain, cyc = step_table(path)
    ea, q, servo = [], [], []
    with open(os.path.join(work, "records.txt")) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            v = [float(x) for x in line.split()]
            k = int(v[0])
            ft, fb, xl, xh, yl, yh, fxl, fxh, fyl, fyh, zt = v[1:12]
            if k >= len(strain) or cyc[k]:
                continue
            area = (xh - xl) * (yh - yl)
            s1 = 0.5 * (abs(ft) + abs(fb)) / area
            e = 0.0
            for fw, a in ((fxl, (yh - yl) * (zt - p["lo"][2])), (fxh, (yh - yl) * (zt - p["lo"][2])),
                          (fyl, (xh - xl) * (zt - p["lo"][2])), (fyh, (xh - xl) * (zt - p["lo"][2]))):
                if k > 400:
                    e = max(e, abs(abs(fw) / a - s3) / s3)
            servo.append(e)
            ea.append(strain[k])
            q.append(s1 - s3)
    return ea, q, servo


def running_mean(q, w):
    """The mean of each w records ending at k (k >= w - 1), as tcrig smooths its curve."""
    out, s = [], 0.0
    for k in range(len(q)):
        s += q[k] - (q[k - w] if k >= w else 0.0)
        out.append(s / w if k >= w - 1 else None)
    return out


def lsq_slope(x, y):
    n = len(x)
    mx, my = sum(x) / n, sum(y) / n
    sxx = sum((a - mx) ** 2 for a in x)
    return sum((a - mx) * (b - my) for a, b in zip(x, y)) / sxx


def figures(ea, q, w, upto):
    """tcrig's figures of a curve (twin_triaxial.c): the peak of the running mean over w
    records and where it falls, the elastic-stage slope (least squares from the start to where
    the smoothed curve first reaches upto of the peak), E50 (the secant at half the peak)."""
    sm = running_mean(q, w)
    best, at = 0.0, float("nan")
    for k, s in enumerate(sm):
        if s is not None and s > best:
            best, at = s, ea[k - w // 2]

    def first(level):
        for k, s in enumerate(sm):
            if s is not None and s >= level:
                return k
        return len(q)

    k = first(upto * best)
    elastic = lsq_slope(ea[:k + 1], q[:k + 1]) if 3 <= k < len(q) else float("nan")
    k = first(best / 2)
    e50 = (sum(q[k - w + 1:k + 1]) / sum(ea[k - w + 1:k + 1])) if k < len(q) else float("nan")
    return {"peak_kPa": best / 1e3, "peak_strain": at, "elastic_MPa": elastic / 1e6,
            "E50_MPa": e50 / 1e6}


def stride_of(n, points=400):
    """keep_curve's stride: n records into at most `points` points."""
    return max(1, (n + points - 2) // (points - 1))


def centred_mean3(y):
    return [sum(y[max(0, k - 1):k + 2]) / len(y[max(0, k - 1):k + 2]) for k in range(len(y))]


def interp(x, xs, ys):
    if x <= xs[0]:
        return ys[0]
    for k in range(1, len(xs)):
        if xs[k] >= x:
            u = (x - xs[k - 1]) / (xs[k] - xs[k - 1]) if xs[k] > xs[k - 1] else 0.0
            return ys[k - 1] + u * (ys[k] - ys[k - 1])
    return ys[-1]


def compare(tc, ea, q, p):
    """The LIGGGHTS curve (ea, q in Pa) against tcrig's test tc (its --json entry): both as
    tcrig's JSON holds its curve (every stride-th record), each smoothed over three points, the
    difference at tcrig's strains up to tcrig's peak, relative to tcrig's peak."""
    lf = figures(ea, q, p["smooth_w"], p["elastic_upto"])
    st = stride_of(len(q))
    le, lq = ea[::st], centred_mean3([v / 1e3 for v in q[::st]])
    te, tq = tc["curve"]["strain"], centred_mean3(tc["curve"]["deviator_kPa"])
    peak_e = tc["peak_strain"]
    qp = tc["peak_deviator_kPa"]
    diffs = [abs(interp(e, le, lq) - t) / qp for e, t in zip(te, tq) if 0 < e <= min(peak_e, le[-1])]
    # the pre-peak branch: up to where tcrig's (smoothed) curve first reaches BRANCH_UPTO of
    # its peak, before the first slips part the two runs
    branch_e = next((e for e, t in zip(te, tq) if t >= BRANCH_UPTO * qp), peak_e)
    branch = [abs(interp(e, le, lq) - t) / qp for e, t in zip(te, tq) if 0 < e <= min(branch_e, le[-1])]
    # the plateau: the curve's mean from that strain to tcrig's peak, in each code
    pl = [(t, interp(e, le, lq)) for e, t in zip(te, tq) if branch_e <= e <= min(peak_e, le[-1])]
    return {
        "confining_kPa": p["confining_kPa"],
        "particles": p["particles"],
        "classes": len(p["class_radius_m"]),
        "matched_points": len(diffs),
        "max_diff_of_peak": max(diffs) if diffs else float("nan"),
        "rms_diff_of_peak": math.sqrt(sum(d * d for d in diffs) / len(diffs)) if diffs else float("nan"),
        "branch_upto": BRANCH_UPTO,
        "branch_strain": branch_e,
        "branch_max_diff_of_peak": max(branch) if branch else float("nan"),
        "plateau_tcrig_kPa": sum(a for a, _ in pl) / len(pl) if pl else float("nan"),
        "plateau_liggghts_kPa": sum(b for _, b in pl) / len(pl) if pl else float("nan"),
        "tcrig": {"peak_kPa": qp, "peak_strain": peak_e, "elastic_MPa": tc["elastic_MPa"],
                  "E50_MPa": tc["E50_MPa"]},
        "liggghts": lf,
        "peak_diff": lf["peak_kPa"] / qp - 1,
        "elastic_diff": lf["elastic_MPa"] / tc["elastic_MPa"] - 1,
        "E50_diff": lf["E50_MPa"] / tc["E50_MPa"] - 1,
    }


def crosscheck(sample_json, tcrig_json, work, end_strain=None, exe="liggghts", zeta=None):
    """The whole cross-check of one exported sample; returns compare()'s figures with the
    LIGGGHTS run's wall time and servo error."""
    with open(sample_json) as f:
        p = json.load(f)
    with open(tcrig_json) as f:
        tr = json.load(f)
    tc = min(tr["tests"], key=lambda t: abs(t["confining_kPa"] - p["confining_kPa"]))
    if abs(tc["confining_kPa"] - p["confining_kPa"]) > 0.05:
        raise ValueError("%s: no test at %.1f kPa" % (tcrig_json, p["confining_kPa"]))
    if p.get("rolling_friction", 0) or p.get("bond_tensile_Pa", 0) or p.get("bond_shear_Pa", 0):
        raise ValueError("%s: the sample's law has rolling resistance %g and contact bonds "
                         "of %g / %g Pa, which the LIGGGHTS input does not model; export it "
                         "with the plain linear law (rolling_friction and the bonds at 0, "
                         "no dem calibrated block)" % (sample_json, p.get("rolling_friction", 0),
                                                       p.get("bond_tensile_Pa", 0),
                                                       p.get("bond_shear_Pa", 0)))
    if end_strain is None:
        end_strain = p["end_strain"]
    os.makedirs(work, exist_ok=True)
    data = sample_json[:-len(".json")] + ".data"
    path_in, path = render(p, data, work, end_strain, zeta)
    wall = run_liggghts(path_in, work, exe)
    ea, q, servo = read_curve(p, work, path)
    out = compare(tc, ea, q, p)
    out["liggghts_wall_s"] = wall
    out["liggghts_servo_max"] = max(servo, default=0.0)
    # up to LIGGGHTS' own peak: the stretch the pre-peak comparison and the peak rest on
    ipk = max(range(len(q)), key=lambda i: q[i]) if q else -1
    out["liggghts_servo_to_peak_max"] = max(servo[:ipk + 1], default=0.0)
    out["end_strain"] = ea[-1] if ea else 0.0
    return out


def show(r):
    t, l = r["tcrig"], r["liggghts"]
    print("LIGGGHTS cross-check at %.1f kPa: %d particles in %d radius classes, to %.2f %% strain"
          % (r["confining_kPa"], r["particles"], r["classes"], 100 * r["end_strain"]))
    print("  deviator at matched strains up to tcrig's peak (%d points): largest difference "
          "%.1f %% of the peak, rms %.1f %%" % (r["matched_points"], 100 * r["max_diff_of_peak"],
                                                100 * r["rms_diff_of_peak"]))
    print("  pre-peak branch (to %.0f %% of the peak, %.2f %% strain): largest difference %.1f %% "
          "of the peak" % (100 * r["branch_upto"], 100 * r["branch_strain"],
                           100 * r["branch_max_diff_of_peak"]))
    print("  plateau (from there to tcrig's peak): tcrig %.1f kPa, LIGGGHTS %.1f kPa (%+.1f %%)"
          % (r["plateau_tcrig_kPa"], r["plateau_liggghts_kPa"],
             100 * (r["plateau_liggghts_kPa"] / r["plateau_tcrig_kPa"] - 1)))
    print("  peak:           tcrig %7.1f kPa at %.2f %%, LIGGGHTS %7.1f kPa at %.2f %% (%+.1f %%)"
          % (t["peak_kPa"], 100 * t["peak_strain"], l["peak_kPa"], 100 * l["peak_strain"],
             100 * r["peak_diff"]))
    print("  elastic slope:  tcrig %7.1f MPa, LIGGGHTS %7.1f MPa (%+.1f %%)"
          % (t["elastic_MPa"], l["elastic_MPa"], 100 * r["elastic_diff"]))
    print("  E50:            tcrig %7.1f MPa, LIGGGHTS %7.1f MPa (%+.1f %%)"
          % (t["E50_MPa"], l["E50_MPa"], 100 * r["E50_diff"]))
    print("  LIGGGHTS: side walls within %.1f %% of sigma3, %.1f s" % (100 * r["liggghts_servo_max"],
                                                                     r["liggghts_wall_s"]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sample", required=True, help="DIR/sample-<kPa>.json from --export-sample")
    ap.add_argument("--tcrig", required=True, help="tcrig twin --triaxial --json output")
    ap.add_argument("--work", required=True, help="directory for LIGGGHTS' files")
    ap.add_argument("--end-strain", type=float, default=None)
    ap.add_argument("--zeta", type=float, default=None,
                    help="the contacts' fraction of critical damping (default: local damping / pi)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = ap.parse_args()
    if shutil.which("liggghts") is None:
        sys.exit("liggghts-triaxial: liggghts is not on PATH (Debian: apt-get install liggghts)")
    r = crosscheck(a.sample, a.tcrig, a.work, a.end_strain, zeta=a.zeta)
    if a.json:
        print(json.dumps(r, indent=1))
    else:
        show(r)


if __name__ == "__main__":
    main()
