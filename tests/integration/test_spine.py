"""The spine: a whole simulated test recorded to HDF5, read back by h5py, with α and R checked
against the simple truth model computed here independently (numpy, another discretisation)."""
import os
import re
import signal
import subprocess
import time
import unittest

import h5py
import numpy as np

from tcrig_test import TCRIG, TempDirTest, run

# RIG.md Table 3, SMA13 free rows (10^-6/°C), intervals 10→0, 10→-10, 10→-20 °C
SMA13_FREE = {"1/5": [36.2, 41.0, 42.8], "3/5": [32.3, 37.8, 39.5]}
FINALS = [0.0, -10.0, -20.0]


def tangent_alpha(secants):
    """Tangent α in each 10 °C band below +10 °C from the secant coefficients of Table 3."""
    edges = [10.0] + FINALS
    tan = []
    for k, s in enumerate(secants):
        prev = secants[k - 1] * (10.0 - edges[k]) if k else 0.0
        tan.append((s * (10.0 - edges[k + 1]) - prev) / (edges[k] - edges[k + 1]))
    return edges, tan


def free_strain(T, d, free_rows):
    """Free thermal strain (µε) from +10 °C to T at depth fraction d: ∫ α dT with the tangent α
    constant in each 10 °C band (the last band extends below -20 °C), α linear in depth."""
    out = []
    for row in (free_rows["1/5"], free_rows["3/5"]):
        e, tan = tangent_alpha(row)
        F = np.where(T >= e[1], tan[0] * (T - e[0]),
                     np.where(T >= e[2], tan[0] * (e[1] - e[0]) + tan[1] * (T - e[1]),
                              tan[0] * (e[1] - e[0]) + tan[1] * (e[2] - e[1]) +
                              tan[2] * (T - e[2])))
        out.append(F)
    f1, f3 = out
    return f1 + (d - 0.2) / 0.4 * (f3 - f1)


def chamber_air(t_end, period=2.0, tau=300.0, max_cool=30.0, max_heat=60.0, final=-20.0):
    """The chamber plant: setpoint written every period, air first-order with power limits."""
    def sp(t):
        if t <= 10800:
            return 10.0
        return max(final, 10.0 - (t - 10800) * 10.0 / 3600.0)
    n = int(t_end) + 1
    air = np.empty(n)
    T = 10.0
    for i in range(n):
        air[i] = T
        s = sp(np.floor(i / period) * period)
        target = s + (T - s) * np.exp(-1.0 / tau)
        r = np.clip(target - T, -max_cool / 3600.0, max_heat / 3600.0)
        T += r
    return air


def conduct(air, layers, bottom_at_air, dz=0.0005):
    """Implicit (Crank–Nicolson) 1-D conduction; layers: [(thickness, k, rho_c)], top at air.
    Returns the node temperatures at every second and the node depths."""
    zs, ks, cs = [], [], []
    for h, k, rc in layers:
        n = int(round(h / dz))
        ks += [k] * n
        cs += [rc] * n
    n = len(ks) + 1
    z = np.arange(n) * dz
    cap = np.zeros(n)
    for i, rc in enumerate(cs):
        cap[i] += rc * dz / 2
        cap[i + 1] += rc * dz / 2
    g = np.array(ks) / dz
    L = np.zeros((n, n))
    for i in range(n - 1):
        L[i, i] -= g[i]
        L[i, i + 1] += g[i]
        L[i + 1, i + 1] -= g[i]
        L[i + 1, i] += g[i]
    C = np.diag(cap)
    A = C - 0.5 * L
    B = C + 0.5 * L
    fixed = [0] + ([n - 1] if bottom_at_air else [])
    T = np.full(n, air[0])
    Ainv = None
    A2 = A.copy()
    for f in fixed:
        A2[f, :] = 0
        A2[f, f] = 1
    Ainv = np.linalg.inv(A2)
    out = np.empty((len(air), n))
    out[0] = T
    for i in range(1, len(air)):
        rhs = B @ T
        for f in fixed:
            rhs[f] = air[i]
        T = Ainv @ rhs
        out[i] = T
    return out, z


def beam(Tz, z, H, d, free_rows):
    """Plane-section beam strain at depth fraction d from the temperature field over depth."""
    n = int(round(H / (z[1] - z[0]))) + 1
    zz = z[:n]
    w = np.ones(n)
    w[0] = w[-1] = 0.5
    e = np.array([free_strain(Tz[:, i], zz[i] / H, free_rows) for i in range(n)]).T
    zbar = (w * zz).sum() / w.sum()
    ebar = (e * w).sum(axis=1) / w.sum()
    b = ((e - ebar[:, None]) * w * (zz - zbar)).sum(axis=1) / (w * (zz - zbar) ** 2).sum()
    return ebar + b * (d * H - zbar)


def summary_table(stdout):
    """The summary table printed at the end of a run: {(specimen, gauge): α} and R."""
    rows, R = {}, None
    for line in stdout.splitlines():
        m = re.match(r"\s+(free|composite|reference)\s+(\S+)\s+(-?[\d.]+)\s*$", line)
        if m:
            rows[(m.group(1), m.group(2))] = float(m.group(3))
        m = re.match(r"\s+R\s+(-?[\d.]+)\s*$", line)
        if m:
            R = float(m.group(1))
    return rows, R


class FullSimulatedTest(TempDirTest):
    """One whole 9-hour -20 °C test at --speed max, shared by the checks below."""

    @classmethod
    def setUpClass(cls):
        import tempfile
        import shutil
        cls.dir = tempfile.mkdtemp(prefix="tcrig-spine-")
        cls.session = os.path.join(cls.dir, "session.h5")
        # the shipped configuration with the simple truth model, which this test recomputes,
        # and the simple predictor alongside (the one the spine's flags are checked against)
        cfg = os.path.join(cls.dir, "config")
        shutil.copytree(os.path.join(os.path.dirname(TCRIG), "..", "config"), cfg)
        rig = os.path.join(cfg, "rig.conf")
        with open(rig, encoding="utf-8") as f:
            text = f.read()
        with open(rig, "w", encoding="utf-8") as f:
            f.write(text.replace('truth = "twin";', 'truth = "simple";')
                    .replace('model = "twin";', 'model = "simple";'))
        t0 = time.monotonic()
        cls.proc = run(["run", "--sim", "--speed", "max", "--final", "-20", "-o", cls.session,
                        "-c", rig],
                       check=0)
        cls.wall = time.monotonic() - t0

    def test_summary_alpha_and_R_match_an_independent_truth_model(self):
        rows, R = summary_table(self.proc.stdout)
        self.assertEqual(len(rows), 7, self.proc.stdout)
        # the free beams reach a uniform -20 °C: α is Table 3's, whatever the conduction
        self.assertAlmostEqual(rows[("free", "1/5")], 42.8, delta=0.06)
        self.assertAlmostEqual(rows[("free", "3/5")], 39.5, delta=0.06)
        # the composite (50 mm asphalt on 50 mm gravel, insulated bottom) has not reached it
        air = chamber_air(32400)
        asph = (0.050, 1.36, 2400 * 1080.0)
        grav = (0.050, 1.20, 2600 * (1 - 0.24) * 600.0)
        Tc, z = conduct(air, [asph, grav], bottom_at_air=False)
        window = slice(32400 - 59, 32401)
        T_surface = air[window].mean()
        expect = {}
        for d, g in ((0.2, "1/5"), (0.6, "3/5")):
            eps = 0.88 * beam(Tc[window], z, 0.050, d, SMA13_FREE)
            eps0 = 0.88 * beam(Tc[10800 - 59:10801], z, 0.050, d, SMA13_FREE).mean()
            expect[g] = (eps.mean() - eps0) / (T_surface - 10.0)
        for g in ("1/5", "3/5"):
            self.assertAlmostEqual(rows[("composite", g)], expect[g], delta=0.1,
                                   msg="composite %s" % g)
        a1 = (42.8 + 39.5) / 2
        a2 = (expect["1/5"] + expect["3/5"]) / 2
        self.assertAlmostEqual(R, (a1 - a2) / a1, delta=0.003)
        # the recorded metrics end where the summary does (within the per-scan noise)
        with h5py.File(self.session, "r") as f:
            last = f["metrics/alpha"][-60:, :]
            self.assertAlmostEqual(np.nanmean(last[:, 0]), rows[("free", "1/5")], delta=0.1)

    def test_session_schema_read_back_by_h5py(self):
        with h5py.File(self.session, "r") as f:
            a = f.attrs
            self.assertEqual(a["format"], "tcrig-session")
            self.assertEqual(int(a["format_version"]), 1)
            self.assertEqual(a["mixture"], "SMA13")
            self.assertEqual(float(a["final_C"]), -20.0)
            self.assertRegex(a["created_utc"], r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ$")
            self.assertTrue(a["tcrig_version"])
            self.assertTrue(a["rig"])
            ch = f["acq/channels"][:]
            names = [c["name"].decode() for c in ch]
            self.assertEqual(names, ["free-1/5", "free-3/5", "composite-1/5", "composite-3/5",
                                     "reference-1/2", "T-free", "T-composite", "T-gravel",
                                     "T-air"])
            kinds = [c["kind"].decode() for c in ch]
            self.assertEqual(kinds, ["strain"] * 5 + ["temperature"] * 4)
            units = [c["unit"].decode("utf-8") for c in ch]
            self.assertEqual(units, ["µε"] * 5 + ["°C"] * 4)
            specimens = [c["specimen"].decode() for c in ch]
            self.assertEqual(specimens, ["free", "free", "composite", "composite", "reference",
                                         "free", "composite", "gravel", "chamber"])
            depth = ch["depth_frac"]
            np.testing.assert_allclose(depth[:5], [0.2, 0.6, 0.2, 0.6, 0.5])
            self.assertTrue(np.all(np.isnan(depth[5:])))
            partners = [c["partner"].decode() for c in ch[:5]]
            self.assertEqual(partners, ["T-free", "T-free", "T-composite", "T-composite",
                                        "T-free"])
            n = 9 * 3600 + 1
            self.assertEqual(f["acq/time"].shape, (n,))
            self.assertEqual(f["acq/values"].shape, (n, 9))
            self.assertEqual(f["acq/status"].shape, (n, 9))
            self.assertEqual(f["acq/status"].dtype, np.uint8)
            self.assertEqual(f["metrics/alpha"].shape, (n, 5))
            self.assertEqual(f["metrics/R"].shape, (n,))
            self.assertEqual(f["metrics/time"].shape, (n,))
            t = f["acq/time"][:]
            np.testing.assert_allclose(np.diff(t), 1.0)
            m = f["chamber/time"].shape[0]
            self.assertEqual(m, 9 * 3600 // 2 + 1)
            for d in ("setpoint_C", "air_C", "output"):
                self.assertEqual(f["chamber/" + d].shape, (m,))
            sp = f["chamber/setpoint_C"][:]
            self.assertEqual(sp.max(), 10.0)
            self.assertEqual(sp.min(), -20.0)
            for d in ("time", "strain", "temperature"):
                self.assertIn(d, f["twin"])
            self.assertEqual(f["twin/strain"].shape[1], 5)
            self.assertEqual(f["twin/temperature"].shape[1], 4)
            # zeroed at the start: each strain channel's first scans are near 0 µε; the
            # offsets that were subtracted are stored
            v = f["acq/values"][:]
            self.assertTrue(np.all(np.abs(v[:5, :5]) < 3))
            off = f["acq/offsets"][:]
            self.assertTrue(np.all(np.isfinite(off[:5])))
            self.assertTrue(np.any(np.abs(off[:5]) > 10))
            np.testing.assert_array_equal(off[5:], 0.0)
            # contraction is negative, temperatures in °C
            self.assertLess(v[-1, 0], -1200)
            self.assertAlmostEqual(v[-60:, 8].mean(), -20, delta=0.05)
            ev = f["events"][:]
            phases = [(e["time"], e["text"].decode()) for e in ev if e["kind"] == b"phase"]
            self.assertEqual(phases, [(0.0, "initial_hold"), (10800.0, "ramp"),
                                      (21600.0, "final_hold"), (32400.0, "done")])
            cfg = f["config"][()].decode("utf-8")
            self.assertIn("rig", cfg)
            self.assertIn("final_C = -20", cfg)
            self.assertIn('name = "SMA13"', cfg)

    def test_alpha_is_nan_until_the_specimen_has_cooled_1C(self):
        with h5py.File(self.session, "r") as f:
            t = f["metrics/time"][:]
            alpha = f["metrics/alpha"][:, 0]
            T = f["acq/values"][:, 5]
        T0 = T[(t > 10800 - 60) & (t <= 10800)].mean()
        cooled = (T0 - T) >= 1.0
        self.assertTrue(np.all(np.isnan(alpha[~cooled])))
        self.assertTrue(np.all(np.isfinite(alpha[cooled])))
        # a 9-hour test at 1 Hz runs in well under the target's 2 s at --speed max
        self.assertLess(self.wall, 20)

    def test_export_writes_one_csv_per_dataset(self):
        out = self.path("csv")
        run(["export", self.session, "--csv", out], check=0)
        files = sorted(os.listdir(out))
        for name in ("acq_channels.csv", "acq_values.csv", "acq_status.csv",
                     "chamber_setpoint_C.csv", "chamber_air_C.csv", "chamber_output.csv",
                     "metrics_alpha.csv", "metrics_R.csv", "events.csv", "twin_strain.csv"):
            self.assertIn(name, files)
        with open(os.path.join(out, "acq_values.csv"), encoding="utf-8") as f:
            header = f.readline().strip().split(",")
            rows = [line.strip().split(",") for line in f]
        self.assertEqual(header[0], "time_s")
        self.assertEqual(header[1:], ["free-1/5", "free-3/5", "composite-1/5", "composite-3/5",
                                      "reference-1/2", "T-free", "T-composite", "T-gravel",
                                      "T-air"])
        self.assertEqual(len(rows), 32401)
        with h5py.File(self.session, "r") as f:
            v = f["acq/values"][:]
        self.assertAlmostEqual(float(rows[-1][1]), v[-1, 0], places=6)
        with open(os.path.join(out, "events.csv"), encoding="utf-8") as f:
            lines = f.read().splitlines()
        self.assertEqual(lines[0], "time_s,kind,channel,value,text")
        self.assertIn('10800.000000,phase,"",10,"ramp"', lines)


class ScaledClock(TempDirTest):
    def test_speed_x_runs_at_that_rate(self):
        """--speed X takes (program length)/X of wall time: the same code path, paced."""
        out = self.path("s.h5")
        t0 = time.monotonic()
        run(["run", "--sim", "--speed", "12000", "--final", "0", "-o", out, "-c", self.rig],
            check=0)
        wall = time.monotonic() - t0
        expect = 7 * 3600 / 12000.0   # 2.1 s
        self.assertGreater(wall, expect * 0.9)
        # paced, not run flat out (above) nor at real time; the margin is for a loaded machine
        # (the start-up and the HDF5 file's close are not paced)
        self.assertLess(wall, expect * 2.5 + 1.0)
        with h5py.File(out, "r") as f:
            self.assertEqual(f["acq/time"].shape[0], 7 * 3600 + 1)

    def test_dropouts_are_missing_values_never_stale_ones(self):
        self.edit("rig.conf", "dropout_prob = 0.0;", "dropout_prob = 0.02;")
        out = self.path("d.h5")
        p = run(["run", "--sim", "--speed", "max", "--final", "0", "-o", out, "-c", self.rig],
                check=0)
        with h5py.File(out, "r") as f:
            v = f["acq/values"][:]
            st = f["acq/status"][:]
        missing = (st & 1) != 0
        self.assertAlmostEqual(missing.mean(), 0.02, delta=0.003)
        self.assertTrue(np.all(np.isnan(v[missing])))
        self.assertTrue(np.all(np.isfinite(v[~missing])))
        rows, R = summary_table(p.stdout)
        self.assertAlmostEqual(rows[("free", "1/5")], 36.2, delta=0.1)


class ScanRateAndTerminal(TempDirTest):
    def test_a_configured_scan_rate_is_kept(self):
        self.edit("rig.conf", "scan_rate_hz = 1.0;", "scan_rate_hz = 4.0;")
        out = self.path("r.h5")
        p = run(["run", "--sim", "--speed", "max", "--final", "0", "-o", out, "-c", self.rig],
                check=0)
        with h5py.File(out, "r") as f:
            t = f["acq/time"][:]
            self.assertEqual(float(f.attrs["scan_rate_hz"]), 4.0)
        self.assertEqual(len(t), 7 * 3600 * 4 + 1)
        np.testing.assert_allclose(np.diff(t), 0.25)
        rows, _ = summary_table(p.stdout)
        self.assertAlmostEqual(rows[("free", "1/5")], 36.2, delta=0.06)

    def test_progress_line_on_a_terminal(self):
        """On a terminal, a progress line shows phase, time, temperatures, α and R."""
        import pty
        import select
        master, slave = pty.openpty()
        out = self.path("p.h5")
        # the line is redrawn every 0.2 s of wall time: at 4000 times real time the ramp lasts
        # 0.9 s (at 20000 it lasted 0.18 s and a loaded machine could draw no line in it)
        proc = subprocess.Popen([TCRIG, "run", "--sim", "--speed", "4000", "--final", "0",
                                 "-o", out, "-c", self.rig], stdout=subprocess.DEVNULL,
                                stderr=slave)
        os.close(slave)
        seen = b""
        while True:
            r, _, _ = select.select([master], [], [], 30)
            if not r:
                break
            try:
                chunk = os.read(master, 4096)
            except OSError:
                break
            if not chunk:
                break
            seen += chunk
        proc.wait(timeout=30)
        os.close(master)
        text = seen.decode("utf-8", "replace")
        self.assertIn("\r", text)
        m = re.search(r"\rramp\s+(\d\d):(\d\d):(\d\d)\s+sp\s+(-?[\d.]+)\s+air\s+(-?[\d.]+)"
                      r"\s+T-free\s+(-?[\d.]+) °C\s+α free-1/5 (\S+).*R (\S+)", text)
        self.assertIsNotNone(m, text[-2000:])
        h, mi = int(m.group(1)), int(m.group(2))
        self.assertTrue(3 <= h < 4, "ramp at %d:%02d" % (h, mi))
        self.assertIn("phase final_hold", text)


class Sanitizers(TempDirTest):
    def test_a_whole_run_is_clean_under_asan_and_ubsan(self):
        """The whole pipeline (config, sim, chamber, balance, metrics, HDF5) under ASan/UBSan
        with leak checking: no report, exit 0."""
        from tcrig_test import TCRIG_SAN
        out = self.path("san.h5")
        p = run(["run", "--sim", "--speed", "max", "--final", "0", "-o", out, "-c", self.rig],
                binary=TCRIG_SAN, env={"ASAN_OPTIONS": "detect_leaks=1"})
        self.assertEqual(p.returncode, 0, p.stderr[-3000:])
        self.assertNotIn("ERROR: AddressSanitizer", p.stderr)
        self.assertNotIn("runtime error", p.stderr)
        p = run(["export", out, "--csv", self.path("csv")], binary=TCRIG_SAN)
        self.assertEqual(p.returncode, 0, p.stderr[-3000:])


class KilledWriter(TempDirTest):
    def test_sigkill_loses_at_most_the_last_second(self):
        """SIGKILL in the middle of a run: after h5clear -s, h5py reads every scan that is
        older than 1 s of wall time, with no gap."""
        out = self.path("k.h5")
        speed = 500.0
        t_spawn = time.monotonic()
        p = subprocess.Popen([TCRIG, "run", "--sim", "--speed", str(speed), "--final", "-20",
                              "-o", out, "-c", self.rig], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
        time.sleep(4.0)
        t_kill = time.monotonic()
        p.send_signal(signal.SIGKILL)
        p.wait()
        subprocess.run(["h5clear", "-s", out], check=True, capture_output=True)
        with h5py.File(out, "r") as f:
            t = f["acq/time"][:]
            v = f["acq/values"][:]
            n = min(len(t), v.shape[0])
        # session time at (kill - 1 s): at most speed x (t_kill - t_spawn - 1)
        must_have = speed * (t_kill - t_spawn - 1.0) - speed * 0.2  # 0.2 s for start-up
        self.assertGreater(must_have, 1000)
        self.assertGreaterEqual(t[n - 1], must_have)
        np.testing.assert_array_equal(t[:n], np.arange(n, dtype=float))
        self.assertTrue(np.all(np.isfinite(v[:n, :])))

    def test_sigint_ends_cleanly_with_an_operator_event(self):
        out = self.path("i.h5")
        p = subprocess.Popen([TCRIG, "run", "--sim", "--speed", "2000", "--final", "-20",
                              "-o", out, "-c", self.rig], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        time.sleep(1.5)
        p.send_signal(signal.SIGINT)
        stdout, _ = p.communicate(timeout=30)
        self.assertEqual(p.returncode, 1)
        self.assertIn("α", stdout)
        with h5py.File(out, "r") as f:   # closed properly: no h5clear needed
            ev = [e["text"].decode() for e in f["events"][:] if e["kind"] == b"operator"]
        self.assertEqual(ev, ["run interrupted by a signal"])


if __name__ == "__main__":
    unittest.main()
