"""tcrig diagnose (issue 7): sessions simulated with an effect hidden in the truth model, that the
twin diagnosing them does not have, must have it named, fitted and, once enabled, explained; with
nothing hidden nothing is named; a broken gauge is a sensor fault, not physics; physics outside
the library is located and described. A quick twin (linear gravel, 12.5 mm zones, 120 s heat steps)
is both the truth and the twin, so that what differs is only the hidden effect; the program is the
whole 9-hour test to -20 °C, sampled at 0.2 Hz."""
import json
import math
import os
import re
import subprocess
import unittest

import h5py
import numpy as np

from tcrig_test import ROOT, TCRIG, TCRIG_SAN, TempDirTest, artifact, run

# The hidden effects, at realistic sizes (EFFECTS.md section 1), and why those sizes:
HIDDEN = {
    # asphalt mixtures relax over minutes to hours at -10 °C; 40 % of the modulus relaxing,
    # τ 2000 s there, a common Prony span
    "relaxation": {"g": 0.4, "log10_tau_s": 3.3},
    # a film coefficient of 16.7 W/(m²·K), inside the 10-30 of still chamber air
    "film": {"resistance_m2K_kW": 60.0},
    # a gauge lot whose self-temperature compensation misses asphalt by 2.5 µε/°C, within the
    # ±1.8 µε/°C scatter of a matched lot plus the mismatch of α
    "gauge_thermal": {"beta_ue_C": -2.5},
    # zero drift of 1-3 µε/h, different on every gauge
    "gauge_drift": {"rate_0": 2.0, "rate_1": -1.5, "rate_2": 3.0, "rate_3": 1.0, "rate_4": -2.0},
    # the tack coat keeps 1 % of its shear stiffness after slipping 0.05 µm (a bond that lets go)
    "bond_softening": {"log10_kept": -2.0, "onset_um": 0.05},
    # limestone's coefficient (the study assumed the gravel does not contract)
    "gravel_contraction": {"alpha": 6.8},
    # a damp base: 3 % water by volume, a fifth of the ice's expansion not taken by the voids
    "pore_freeze": {"water": 0.03, "expansion": 0.2, "Tf_C": -0.5},
    # a taped sensor of 2 minutes
    "sensor_lag": {"tau_s": 120.0},
}


def quick_twin(text, calibrated=False):
    """The quick twin: linear gravel of RIG.md's 280 MPa, isotropic, 12.5 mm zones, 120 s heat
    steps. RIG.md's gravel, not the calibrated one (twin.conf's calibrated block): these
    tests were built on it; `calibrated`: the calibrated gravel kept (docs/diagnose.md, "What the tests
    show")."""
    for old, new in (('gravel_model = "dem";', 'gravel_model = "linear";'),
                     ("  zone_mm = 5.0;", "  zone_mm = 12.5;"),
                     ("thermal_dt_s = 30.0;", "thermal_dt_s = 120.0;")):
        assert old in text, old
        text = text.replace(old, new, 1)
    if calibrated:
        return text
    text, n = re.subn(r"\n    gravel_E_MPa = [0-9.e+-]+;\n", "\n    gravel_E_MPa = 280;\n", text)
    assert n == 1, "the calibrated block sets gravel_E_MPa"
    text, n = re.subn(r"\n    gravel_Ev_ratio = [0-9.e+-]+;\n", "\n    gravel_Ev_ratio = 1;\n", text)
    assert n == 1, "the calibrated block sets gravel_Ev_ratio"
    return text


def with_effects(text, enabled, params):
    """A twin-style configuration with these effects enabled and these parameters."""
    old = 'enabled = ["alpha_T"];'
    assert old in text
    blocks = " ".join("%s = { %s };" % (e, " ".join("%s = %r;" % kv for kv in p.items()))
                      for e, p in params.items())
    return text.replace(old, "enabled = [%s]; %s" % (", ".join('"%s"' % e for e in enabled),
                                                      blocks), 1)


def close(fit, truth, unit):
    """Within 20 %: of the value itself, of 10^value for a log10 parameter."""
    if unit.startswith("log10"):
        return abs(10 ** fit - 10 ** truth) <= 0.2 * 10 ** truth
    return abs(fit - truth) <= 0.2 * abs(truth)


class DiagnoseCase(TempDirTest):
    TRUTH = "twin"

    def setUp(self):
        super().setUp()
        self.edit("rig.conf", "scan_rate_hz = 1.0;", "scan_rate_hz = 0.2;")
        with open(os.path.join(self.cfgdir, "twin.conf"), encoding="utf-8") as f:
            self.quick_text = quick_twin(f.read())
        self.quick = self.write("quick.conf", self.quick_text)
        self.units = self.effect_units()

    def write(self, name, text):
        p = self.path(name)
        with open(p, "w", encoding="utf-8") as f:
            f.write(text)
        return p

    def effect_units(self):
        """{effect: {param: unit}} from tcrig twin --effects-list."""
        p = run(["twin", "--effects-list"], check=0)
        units, cur = {}, None
        for line in p.stdout.splitlines():
            m = re.match(r"^(\w+)\s{2,}", line)
            if m:
                cur = m.group(1)
                units[cur] = {}
                continue
            m = re.match(r"^\s+(\w+)\s+default \S+\s+in \[[^]]*\]\s*(\S*)", line)
            if m and cur:
                units[cur][m.group(1)] = m.group(2)
        return units

    def session(self, name, hidden, twin_text=None, final=None):
        """A simulated 9-hour session whose truth has the hidden effects (dict of params)."""
        truth = self.write(name + "-truth.conf",
                           with_effects(twin_text or self.quick_text,
                                        ["alpha_T"] + list(hidden), hidden))
        out = self.path(name + ".h5")
        run(["run", "--sim", "--speed", "max", "--truth", truth, "--no-twin", "--quiet",
             "-o", out, "-c", self.rig] + (["--final", str(final)] if final is not None else []),
            check=0, timeout=300)
        return out

    def diagnose(self, h5, *args, twin=None):
        p = run(["diagnose", h5, "-c", twin or self.quick, "--json", "--quiet"] + list(args),
                timeout=600)
        self.assertEqual(p.returncode, 0, p.stderr)
        return json.loads(p.stdout)

    def assert_found_and_explained(self, effect, params, h5, twin=None):
        d = self.diagnose(h5, twin=twin)
        names = [c["effect"] for c in d["candidates"]]
        self.assertEqual(names[0], effect, "ranked %s" % names)
        self.assertEqual(d["missing"][:1], [effect], d["missing"])
        # the hidden effect shows: strains, or (sensor_lag) the temperatures, well above noise
        worst = max(ch["rmse"] / ch["noise"] for ch in d["channels"].values())
        self.assertGreater(worst, 2.0, d["channels"])
        d2 = self.diagnose(h5, "--effects", effect, twin=twin)
        fitted = d2["twin"]["calibrated"][effect]
        for k, v in params.items():
            if k in ("Ea_kJ_mol", "Tref_C"):
                continue  # not fitted: the binder's
            self.assertTrue(close(fitted[k], v, self.units[effect][k]),
                            "%s.%s fitted %g, truth %g" % (effect, k, fitted[k], v))
        # the error falls to the noise: strains, and the temperatures where the effect is there
        self.assertLessEqual(d2["rmse_ue"], 1.5 * d2["noise_ue"], d2["rmse_ue"])
        for name, ch in d2["channels"].items():
            if ch["unit"] == "°C":
                self.assertLessEqual(ch["rmse"], 1.5 * ch["noise"], name)
        self.assertEqual(d2["missing"], [])
        self.assertFalse(d2["outside_library"])
        print("\n  %s: fitted %s (truth %s), RMSE %.3f µε = %.2f × noise" % (
            effect, {k: round(v, 4) for k, v in fitted.items()}, params, d2["rmse_ue"],
            d2["rmse_ue"] / d2["noise_ue"]), end="")
        self.assertEqual([h["effects"] for h in d2["history"]],
                         [["alpha_T"], ["alpha_T", effect]])
        self.assertLess(d2["history"][1]["rmse_ue"], d2["history"][0]["rmse_ue"] + 1e-9)
        return d, d2


class HiddenEffects(DiagnoseCase):
    """For each effect, a session with it hidden: named first, fitted within 20 %, explained."""

    def check(self, effect):
        self.assert_found_and_explained(effect, HIDDEN[effect],
                                        self.session(effect, {effect: HIDDEN[effect]}))

    def test_relaxation(self):
        self.check("relaxation")

    def test_film(self):
        self.check("film")

    def test_gauge_thermal(self):
        self.check("gauge_thermal")

    def test_gauge_drift(self):
        self.check("gauge_drift")

    def test_bond_softening(self):
        self.check("bond_softening")

    def test_bond_softening_on_the_calibrated_gravel(self):
        """On the shipped calibrated gravel (E_h 805 MPa, E_v/E_h 3.89) the coat's letting go is
        a large and strongly nonlinear effect (R 0.118 -> 0.068): the screen's linearised step
        from the effect's defaults overshoots (31 % explained, ranked fourth behind
        gauge_drift), and a fraction of the step is what finds it. Named first, fitted within
        20 %, the strain RMSE to the noise."""
        with open(os.path.join(self.cfgdir, "twin.conf"), encoding="utf-8") as f:
            text = quick_twin(f.read(), calibrated=True)
        self.assertRegex(text, r"\n    gravel_Ev_ratio = [0-9.]+;\n")
        quick = self.write("quick-calibrated.conf", text)
        effect = "bond_softening"
        h5 = self.session("bond-calibrated", {effect: HIDDEN[effect]}, twin_text=text)
        self.assert_found_and_explained(effect, HIDDEN[effect], h5, twin=quick)

    def test_gravel_contraction(self):
        self.check("gravel_contraction")

    def test_pore_freeze(self):
        self.check("pore_freeze")

    def test_sensor_lag(self):
        self.check("sensor_lag")


class Cases(DiagnoseCase):
    def test_two_hidden_effects_are_both_found(self):
        hidden = {"relaxation": HIDDEN["relaxation"], "gauge_drift": HIDDEN["gauge_drift"]}
        d = self.diagnose(self.session("two", hidden))
        top3 = [c["effect"] for c in d["candidates"][:3]]
        for e in hidden:
            self.assertIn(e, top3)
            self.assertIn(e, d["missing"])
        self.assertLessEqual(d["rmse_ue_with_missing"], 1.5 * d["noise_ue"])

    def test_nothing_hidden_names_nothing(self):
        d = self.diagnose(self.session("none", {}))
        self.assertEqual(d["missing"], [])
        self.assertFalse(d["outside_library"])
        self.assertEqual(d["sensor_faults"], [])
        self.assertLessEqual(d["rmse_ue"], 1.2 * d["noise_ue"])
        for c in d["candidates"]:
            self.assertLess(c["explained"], 0.1, c)

    def test_broken_gauge_is_a_sensor_fault_not_physics(self):
        self.edit("rig.conf", "    truth = ", '    faults = ( { channel = "composite-1/5"; '
                  'kind = "flat"; start_s = 15000.0; duration_s = 20000.0; } );\n    truth = ')
        d = self.diagnose(self.session("broken", {}))
        faults = [f["channel"] for f in d["sensor_faults"]]
        self.assertEqual(faults, ["composite-1/5"], d["sensor_faults"])
        self.assertIn("stuck", d["sensor_faults"][0]["what"])
        self.assertEqual(d["missing"], [])
        self.assertTrue(d["channels"]["composite-1/5"]["fault"])

    def test_physics_outside_the_library_is_located_and_described(self):
        """Physical hardening (EFFECTS.md 1.3) is in no effect file: added to a session's
        strains after the fact, -A ln(1 + t/τ) through the final hold at -20 °C."""
        h5 = self.session("hard", {})
        with h5py.File(h5, "r+") as f:
            t = f["acq/time"][:]
            v = f["acq/values"]
            names = [c.decode() if isinstance(c, bytes) else c
                     for c in f["acq/channels"]["name"]]
            hold = 6 * 3600.0
            dt = np.clip(t - hold, 0, None)
            for c, n in enumerate(names):
                if n in ("free-1/5", "free-3/5", "composite-1/5", "composite-3/5",
                         "reference-1/2"):
                    col = v[:, c]
                    col -= 12.0 * np.log1p(dt / 1800.0)
                    v[:, c] = col
        d = self.diagnose(h5)
        self.assertGreater(d["rmse_ue"], 2 * d["noise_ue"])
        self.assertEqual(d["sensor_faults"], [])
        worst = d["failures"][:4]
        self.assertTrue(worst)
        for w in worst:
            self.assertEqual(w["phase"], "final_hold", w)
            self.assertGreaterEqual(w["t_start_s"], hold - 900)
            self.assertLess(w["T_C"][0], -18)
        for ph in ("initial_hold", "ramp"):
            self.assertLess(d["phases"][ph]["rmse_ue"], 2 * d["noise_ue"], ph)
        self.assertEqual(d["signatures"]["shapes"][0]["shape"], "hold_growth",
                         d["signatures"]["shapes"][:3])
        # no effect of the library explains it down to the noise, and it says so
        self.assertGreater(d["rmse_ue_with_missing"], 1.5 * d["noise_ue"])
        self.assertTrue(d["outside_library"])

    def test_the_sma13_session_without_alpha_T_points_to_alpha_T(self):
        """Simulated to match RIG.md's SMA13 free rows (the shipped alpha_T), diagnosed by a
        twin whose contraction coefficient is the constant one."""
        plain = self.write("plain.conf", self.quick_text.replace('enabled = ["alpha_T"];',
                                                                 "enabled = [];", 1))
        for final in (-20, -10):
            with self.subTest(final=final):
                h5 = self.session("sma13%d" % final, {}, final=final)
                d = self.diagnose(h5, twin=plain)
                self.assertEqual(d["twin"]["effects"], [])
                self.assertEqual(d["candidates"][0]["effect"], "alpha_T")
                self.assertEqual(d["missing"][:1], ["alpha_T"])
                d2 = self.diagnose(h5, "--effects", "alpha_T", twin=plain)
                self.assertLessEqual(d2["rmse_ue"], 1.5 * d2["noise_ue"])
                self.assertLess(d2["rmse_ue"], 0.2 * d["rmse_ue"])


class Propose(DiagnoseCase):
    def test_a_confounded_pair_gets_a_program_that_parts_them(self):
        """On the shipped calibrated gravel, the gravel contracting (limestone's 6.8 ×10⁻⁶/°C)
        is explained alike by gravel_contraction and by the coat letting go (97 and 92 %):
        confounded at the fit. --propose simulates both, fitted, on the programs the chamber can
        run and writes the one where they part most (a final temperature 10 °C lower: 6.6 σ at
        the upper composite gauge, against 5.3 σ on the session's own program) as a program
        file that `tcrig run` takes; run with the same truth, its session names the gravel's
        contraction first again. The two stay confounded there (98 and 94 %): what would part
        them, a re-heat (the coat's softening does not come back, the gravel's contraction
        does), is not a program the program file can say (docs/diagnose.md)."""
        with open(os.path.join(self.cfgdir, "twin.conf"), encoding="utf-8") as f:
            text = quick_twin(f.read(), calibrated=True)
        quick = self.write("quick-calibrated.conf", text)
        hidden = {"gravel_contraction": HIDDEN["gravel_contraction"]}
        h5 = self.session("gc", hidden, twin_text=text)
        nxt = self.path("next.conf")
        d = self.diagnose(h5, "--propose", nxt, twin=quick)
        self.assertEqual(d["missing"][:1], ["gravel_contraction"])
        cands = {c["effect"]: c for c in d["candidates"]}
        self.assertIn("bond_softening", cands["gravel_contraction"]["confounded_with"])
        self.assertIn("gravel_contraction", cands["bond_softening"]["confounded_with"])
        pr = d["proposal"]
        self.assertTrue(pr["made"], pr)
        self.assertEqual(pr["candidates"], ["gravel_contraction", "bond_softening"])
        progs = {p["name"]: p for p in pr["programs"]}
        self.assertEqual(pr["programs"][0]["name"], "session")
        best = progs[pr["best"]]
        self.assertGreaterEqual(best["separation_sigma"], 3.0)
        self.assertEqual(best["separation_sigma"],
                         max(p["separation_sigma"] for p in pr["programs"]))
        # every program is one the chamber may run (rig.conf: -30 °C, 30 °C/h)
        for p in pr["programs"]:
            self.assertGreaterEqual(p["program"]["final_C"], -30.0)
            self.assertLessEqual(-p["program"]["ramp_C_per_h"], 30.0)
        with open(nxt, encoding="utf-8") as f:
            conf = f.read()
        self.assertIn("tells gravel_contraction from bond_softening", conf)
        self.assertIn('name = "propose-%s";' % pr["best"], conf)
        # the program runs, and the session it makes names the gravel again
        self.edit("rig.conf", 'program = "final-m20";', 'program = "%s";' % nxt)
        truth = self.write("gc-next-truth.conf",
                           with_effects(text, ["alpha_T"] + list(hidden), hidden))
        h5n = self.path("gc-next.h5")
        run(["run", "--sim", "--speed", "max", "--truth", truth, "--no-twin", "--quiet",
             "-o", h5n, "-c", self.rig], check=0, timeout=300)
        with h5py.File(h5n, "r") as f:
            self.assertEqual(f.attrs["program"], "propose-%s" % pr["best"])
            self.assertAlmostEqual(float(f.attrs["final_C"]), best["program"]["final_C"])
        d2 = self.diagnose(h5n, twin=quick)
        self.assertEqual(d2["missing"][:1], ["gravel_contraction"])
        # nothing is written, and it says why, when there is nothing to tell apart
        h5c = self.session("clean", {}, twin_text=text)
        nothing = self.path("nothing.conf")
        d3 = self.diagnose(h5c, "--propose", nothing, twin=quick)
        self.assertFalse(d3["proposal"]["made"])
        self.assertIn("nothing to tell apart", d3["proposal"]["why_not"])
        self.assertFalse(os.path.exists(nothing))


class InstrumentTemperature(DiagnoseCase):
    def test_a_gauge_s_thermal_output_follows_its_own_temperature(self):
        """gauge_thermal acts with the gauge's own temperature (the side face at its depth),
        which lags the air behind a film, not with its partner sensor's reading (the top
        sensor reads the air): the apparent strain is β (T_gauge - T0), warmer than the air."""
        film = {"film": {"resistance_m2K_kW": 150.0}}
        beta = -12.0
        a = self.session("film", film, final=0)
        b = self.session("film-gt", dict(film, gauge_thermal={"beta_ue_C": beta}), final=0)
        with h5py.File(a, "r") as f:
            va, t = f["acq/values"][:], f["acq/time"][:]
        with h5py.File(b, "r") as f:
            vb = f["acq/values"][:]
        # the same seed, the same noise: the difference is the thermal output alone
        T_own = (vb[:, 0] - va[:, 0]) / beta          # free-1/5, °C from the start
        air = va[:, 8] - 10.0                          # T-air, as recorded
        late_ramp = (t > 10800 + 1800) & (t <= 10800 + 3600)
        lag = (T_own[late_ramp] - air[late_ramp]).mean()
        self.assertGreater(lag, 0.3)                   # behind the film, warmer than the air
        self.assertLess(lag, 5.0)
        end = t > t[-1] - 600                          # 3 h into the hold: caught up
        self.assertAlmostEqual((T_own[end] - air[end]).mean(), 0.0, delta=0.1)
        # the top surface behind the same film: its sensor lags the air too
        top = va[:, 5] - 10.0                          # T-free
        self.assertGreater((top[late_ramp] - air[late_ramp]).mean(), 0.3)


class Command(DiagnoseCase):
    def test_text_report_and_history(self):
        h5 = self.session("relax", {"relaxation": HIDDEN["relaxation"]})
        p = run(["diagnose", h5, "-c", self.quick, "--quiet"], check=0)
        self.assertRegex(p.stdout, r"missing: relaxation")
        self.assertRegex(p.stdout, r"enable it: tcrig diagnose \S+ -c \S+ --effects relaxation")
        rep = artifact("diagnose-report.html")
        p = run(["diagnose", h5, "-c", self.quick, "--quiet", "--effects", "relaxation",
                 "--report", rep, "--force"], check=0)  # the artifact of an earlier run
        self.assertIn("missing: none", p.stdout)
        with open(h5 + ".diagnosis.json", encoding="utf-8") as f:
            hist = json.load(f)
        self.assertEqual(hist["format"], "tcrig-diagnosis-history 1")
        self.assertEqual(len(hist["runs"]), 2)
        self.assertGreater(hist["runs"][0]["rmse_ue"], 3 * hist["runs"][1]["rmse_ue"])
        with open(rep, encoding="utf-8") as f:
            html = f.read()
        for sec in ("sec-diag-where", "sec-diag-signature", "sec-diag-candidates",
                    "sec-diag-history", "diag-res-strain", "diag-candidates"):
            self.assertIn(sec, html)
        self.assertNotIn("<script src=", html)
        # in a real browser: the residual plots and the falling history drawn, the ranking
        import chromium_cdp as cdp
        b = cdp.Browser(1280, 2400)
        try:
            b.open("file://" + rep)
            for plot in ("diag-res-strain", "diag-res-temp", "diag-history"):
                b.wait_for("document.getElementById(%r).getAttribute('data-ready') === '1'"
                           % plot, 30)
                self.assertGreater(b.eval("document.getElementById(%r).querySelectorAll("
                                          "'canvas').length" % plot), 0, plot)
            self.assertEqual(b.eval("document.getElementById('diag-missing').textContent"),
                             "none")
            self.assertEqual(b.eval("document.getElementById('diag-rmse').textContent"),
                             "%.2f" % hist["runs"][1]["rmse_ue"])
            rows = b.eval("Array.from(document.querySelectorAll('#diag-history-table tbody tr'))"
                          ".map(function (r) { return r.cells[3].textContent; }).join(' ')")
            first, second = [float(v) for v in rows.split()]
            self.assertGreater(first, 3 * second)
            b.screenshot(artifact("diagnose-report.png"))
        finally:
            b.close()

    def test_a_diagnosis_is_clean_under_asan_and_ubsan(self):
        """The whole diagnosis (calibration, screening, refits, forward selection, report) with
        the sanitizers' build: no error, no leak."""
        h5 = self.session("san", {"sensor_lag": HIDDEN["sensor_lag"]})
        rep = self.path("san.html")
        p = run(["diagnose", h5, "-c", self.quick, "--json", "--quiet", "--step", "60",
                 "--report", rep], binary=TCRIG_SAN, timeout=900)
        self.assertEqual(p.returncode, 0, p.stderr[-3000:])
        self.assertNotIn("Sanitizer", p.stderr)
        self.assertEqual(json.loads(p.stdout)["missing"], ["sensor_lag"])

    def test_the_twin_config_can_say_what_to_calibrate(self):
        """effects.calibrate in twin.conf: as --effects, from the configured values."""
        h5 = self.session("relaxcfg", {"relaxation": HIDDEN["relaxation"]})
        conf = self.write("cal.conf", self.quick_text.replace(
            'enabled = ["alpha_T"];', 'enabled = ["alpha_T", "relaxation"]; '
            'calibrate = ["relaxation"]; relaxation = { g = 0.2; log10_tau_s = 3.0; };', 1))
        d = self.diagnose(h5, twin=conf)
        self.assertEqual(d["twin"]["effects"], ["alpha_T", "relaxation"])
        fit = d["twin"]["calibrated"]["relaxation"]
        self.assertTrue(close(fit["g"], 0.4, ""), fit)
        self.assertLessEqual(d["rmse_ue"], 1.5 * d["noise_ue"])
        bad = self.write("bad.conf", self.quick_text.replace(
            'enabled = ["alpha_T"];', 'enabled = ["alpha_T"]; calibrate = ["relaxion"];', 1))
        p = run(["diagnose", h5, "-c", bad, "--quiet"])
        self.assertEqual(p.returncode, 2)
        self.assertRegex(p.stderr, r"bad.conf:\d+: .*relaxion")

    def test_the_regression_session_with_relaxation_hidden_guards_the_finding(self):
        """replay/sessions/sma13-hidden-relaxation.h5: its expected results hold the diagnosis,
        and they say relaxation, first and missing."""
        path = os.path.join(ROOT, "replay", "sessions", "sma13-hidden-relaxation.h5")
        with open(path + ".expected.json", encoding="utf-8") as f:
            q = json.load(f)["quantities"]["diagnosis"]["values"]
        self.assertEqual(q["relaxation rank"], 1)
        self.assertEqual(q["missing relaxation"], 1)
        self.assertEqual([k for k in q if k.startswith("missing ")], ["missing relaxation"])
        self.assertLess(q["rmse_ue_with_missing"], 0.1 * q["rmse_ue"])
        p = run(["replay", "--check", path], timeout=300)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertRegex(p.stdout, r"in 11 quantities: all within their tolerance")

    def test_bad_input_is_refused_with_its_name(self):
        p = run(["diagnose", self.path("nothing.h5")])
        self.assertEqual(p.returncode, 2)
        self.assertIn("nothing.h5", p.stderr)
        h5 = self.session("s", {})
        p = run(["diagnose", h5, "-c", self.quick, "--effects", "no_such_effect"])
        self.assertEqual(p.returncode, 2)
        self.assertIn("no_such_effect", p.stderr)
        self.assertIn("relaxation", p.stderr)  # names the known ones
        p = run(["diagnose", h5, "--step", "zero"])
        self.assertEqual(p.returncode, 2)
        self.assertIn("--step zero", p.stderr)
        # a history that is not one is kept aside, not overwritten
        with open(h5 + ".diagnosis.json", "w", encoding="utf-8") as f:
            f.write("{ not json")
        p = run(["diagnose", h5, "-c", self.quick, "--quiet"], check=0)
        self.assertIn(".diagnosis.json:1:", p.stderr)
        with open(h5 + ".diagnosis.json.bad", encoding="utf-8") as f:
            self.assertEqual(f.read(), "{ not json")


if __name__ == "__main__":
    unittest.main()
