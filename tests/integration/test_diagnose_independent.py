"""tcrig diagnose on physics it did not write (issue 22): every effect of the library, two at a
time, and two effects outside it, written into a clean simulated session after the fact by
independent_truths.py (other models and other laws of the same mechanisms; its docstrings say
what makes each independent). The diagnosis must name the hidden effect first, both of a pair in
its top three, nothing on the clean session, never an instrument effect for physics outside the
library, and bring the error down once the named effect is enabled.

The twin is test_diagnose.py's quick twin (linear gravel of the lab's 280 MPa, 12.5 mm zones),
the session the whole 9-hour -20 °C test at 0.2 Hz; the table of cases is printed and kept as the
artifact independent-hidden.txt (docs/diagnose.md, "On physics it did not write")."""
import json
import os
import shutil

import independent_truths as it
from tcrig_test import ROOT, artifact, run
from test_diagnose import DiagnoseCase

INSTRUMENTS = ("gauge_drift", "gauge_thermal")
SINGLES = list(it.GENERATORS)
PAIRS = [("relaxation", "gauge_drift"), ("gravel_contraction", "sensor_lag"),
         ("pore_freeze", "gauge_thermal")]
STEP = "20"  # a sample every 20 s of the 0.2 Hz session: a quarter of the time, the same verdicts
OUTSIDE = list(it.OUTSIDE)


class Independent(DiagnoseCase):
    CLEAN = {}  # the clean sessions, made once for the class: {name: bytes}

    def setUp(self):
        super().setUp()
        plain_text = self.quick_text.replace('enabled = ["alpha_T"];', "enabled = [];", 1)
        self.plain = self.write("plain.conf", plain_text)
        self.clean = self.path("clean.h5")
        # alpha_T hidden: a twin with the constant coefficient, and its own clean run
        self.clean_plain = self.path("clean-plain.h5")
        if not self.CLEAN:
            self.session("clean", {})
            truth = self.write("plain-truth.conf", plain_text)
            run(["run", "--sim", "--speed", "max", "--truth", truth, "--no-twin", "--quiet",
                 "-o", self.clean_plain, "-c", self.rig], check=0, timeout=300)
            for p in (self.clean, self.clean_plain):
                with open(p, "rb") as f:
                    Independent.CLEAN[os.path.basename(p)] = f.read()
        else:
            for p in (self.clean, self.clean_plain):
                with open(p, "wb") as f:
                    f.write(self.CLEAN[os.path.basename(p)])
        self.rows = []

    def tearDown(self):
        with open(artifact("independent-hidden-%s.txt" % self._testMethodName), "w",
                  encoding="utf-8") as f:
            f.write("\n".join(self.rows) + "\n")
        print("\n" + "\n".join(self.rows), end="")
        super().tearDown()

    def case(self, *hidden):
        """The diagnosis of the clean session with these generators' physics written in."""
        name = "+".join(hidden) or "none"
        plain = "alpha_T" in hidden
        h5 = self.path("case-%s.h5" % name)
        shutil.copy(self.clean_plain if plain else self.clean, h5)
        it.hide(h5, *hidden)
        d = self.diagnose(h5, "--step", STEP, twin=self.plain if plain else self.quick)
        names = [c["effect"] for c in d["candidates"]]
        self.rows.append("%-34s named %-40s first three %-48s RMSE %6.2f -> %6.2f µε "
                         "(noise %.2f)" % (name, ",".join(d["missing"]) or "-",
                                           ",".join(names[:3]), d["rmse_ue"],
                                           d["rmse_ue_with_missing"], d["noise_ue"]))
        return d, names

    def assert_error_falls(self, d):
        """Enabling what is named takes at least a fifth off the error above the noise. To the
        noise it cannot go where the library's form is not the truth's: what is left is the
        difference of the two forms (the table in docs/diagnose.md)."""
        excess0 = d["rmse_ue"] - d["noise_ue"]
        excess1 = d["rmse_ue_with_missing"] - d["noise_ue"]
        self.assertLessEqual(excess1, 0.8 * excess0, (d["rmse_ue"], d["rmse_ue_with_missing"]))

    def test_each_effect_of_the_library_in_another_form_is_named_first(self):
        for effect in SINGLES:
            with self.subTest(effect=effect):
                d, names = self.case(effect)
                self.assertEqual(names[0], effect, names)
                self.assertEqual(d["missing"][:1], [effect], d["missing"])
                cand = d["candidates"][0]
                self.assertTrue(cand["plausible"], cand["checks"])
                if effect != "sensor_lag":  # temperatures only: the strains stay at the noise
                    self.assert_error_falls(d)
                if effect in ("bond_softening", "gravel_contraction", "pore_freeze"):
                    # the composite's physics is not an instrument's
                    for e in INSTRUMENTS:
                        self.assertNotIn(e, d["missing"])

    def test_two_at_once(self):
        """Both in the top three and both named. (Not with a film in another form: the top
        face only, behind a coefficient that follows natural convection, leaves 30 µε that the
        library's film cannot take, and the coat's letting go, 7 µε, is lost under it; the
        table in docs/diagnose.md.)"""
        for pair in PAIRS:
            with self.subTest(pair=pair):
                d, names = self.case(*pair)
                for e in pair:
                    self.assertIn(e, names[:3])
                    self.assertIn(e, d["missing"])

    def test_physics_outside_the_library_is_not_an_instrument(self):
        """The restraint fading as the tack coat creeps, and physical hardening through the
        final hold: neither is in the library; neither is called a gauge's drift or thermal
        output (both were before the plausibility checks); the diagnosis says that what is
        missing is outside the library, and where."""
        for effect in OUTSIDE:
            with self.subTest(effect=effect):
                d, names = self.case(effect)
                for e in INSTRUMENTS:
                    self.assertNotIn(e, d["missing"])
                    c = next(c for c in d["candidates"] if c["effect"] == e)
                    self.assertFalse(c["plausible"], c)
                    self.assertTrue([k for k in c["checks"] if not k["passed"]], c)
                self.assertTrue(d["outside_library"])
                self.assertGreater(d["rmse_ue_with_missing"], 1.5 * d["noise_ue"])
                worst = d["failures"][:4]
                self.assertTrue(worst)
                for w in worst:
                    self.assertGreaterEqual(w["t_start_s"], it.T_COOL_S - 900, w)
                    if effect == "tack_creep":
                        self.assertTrue(w["channel"].startswith("composite"), w)
                    else:
                        self.assertEqual(w["phase"], "final_hold", w)
        self.check_the_json_and_the_text(self.path("case-tack_creep.h5"))
        d, names = self.case()
        self.assertEqual(d["missing"], [])
        self.assertFalse(d["outside_library"])

    def check_the_json_and_the_text(self, h5):
        """The composite's fading restraint: gauge_drift's fit puts a drift on the composite's
        gauges through the initial hold, where they read only noise; the JSON gives each check,
        the text says why the candidate is not plausible."""
        d = self.diagnose(h5, "--step", STEP)
        c = next(c for c in d["candidates"] if c["effect"] == "gauge_drift")
        failed = [k for k in c["checks"] if not k["passed"]]
        hold = [k for k in failed if k["where"] == "initial_hold/composite"]
        self.assertTrue(hold, c["checks"])
        self.assertGreaterEqual(hold[0]["predicted_sigma"], 2.0)
        self.assertLess(hold[0]["residual_sigma"], 1.5)
        self.assertLess(hold[0]["aligned"], 0.5)
        only = [k for k in c["checks"] if k["rule"] == "not_composite_only"]
        self.assertEqual([k["passed"] for k in only], [False])
        # every candidate says which checks it passed
        for cand in d["candidates"]:
            self.assertIn("plausible", cand)
            for k in cand["checks"]:
                self.assertEqual(set(k), {"rule", "where", "predicted_sigma", "residual_sigma",
                                          "explained", "aligned", "passed"})
        p = run(["diagnose", h5, "-c", self.quick, "--quiet", "--step", STEP], check=0)
        self.assertRegex(p.stdout, r"gauge_drift .*\n(.*\n)*?\s+not plausible: in "
                                   r"initial_hold/composite it changes the readings by")
        self.assertIn("interface, base or restraint physics, not an instrument", p.stdout)
        self.assertRegex(p.stdout, r"missing: none")
        # the example in docs/diagnose.md is this output
        with open(os.path.join(ROOT, "docs", "diagnose.md"), encoding="utf-8") as f:
            doc = f.read()
        block = doc.split("text prints under an implausible candidate why, e.g.\n\n", 1)[1]
        lines = [ln.strip() for ln in block.split("\n\n", 1)[0].splitlines()]
        self.assertEqual(len(lines), 3, lines)
        out = [ln.strip() for ln in p.stdout.splitlines()]
        for ln in lines:
            self.assertIn(ln, out)


if __name__ == "__main__":
    import unittest
    unittest.main()
