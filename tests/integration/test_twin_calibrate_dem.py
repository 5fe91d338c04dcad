"""`tcrig twin --calibrate-dem` (issue 20): the DEM's contact modulus fitted to a gravel
material's elastic-stage slope on a coarse packing (13.2 mm cut, ~500 spheres a sample, for
speed), written into twin.conf's dem calibrated block, which `tcrig twin --triaxial -c` reads
back and meets; a block already there refused without --force before anything runs; a target
the named parameters cannot reach exits 1 naming it and writes nothing; bad blocks refused with
the file and line."""
import json
import os
import re
import time

from tcrig_test import TempDirTest, run

BEGIN = "# --- dem calibrated (written by `tcrig twin --calibrate-dem`"
END = "# --- end dem calibrated ---"
SHIPPED_BLOCK = ('params = ["dem.contact_modulus_MPa", "dem.rolling_friction", '
                 '"dem.bond_strength_kPa"];\n    targets = ["E_MPa", "friction_deg", "cohesion_kPa"];\n'
                 '    max_evaluations = 40;')


class CalibrateDem(TempDirTest):
    def setup_fit(self, cut, params, targets, max_evals=40, **dem):
        """An uncalibrated DEM (the shipped block emptied; spheres without rolling resistance
        or bonds at 300 MPa, unless dem names other values) on the cut, fitting params to
        targets."""
        values = dict(contact_modulus_MPa="300.0", rolling_friction="0.0",
                      bond_tensile_kPa="0.0", bond_shear_kPa="0.0")
        values.update(dem)
        self.set_dem(**values)
        self.edit("twin.conf", "size_cut_mm = 9.5;", "size_cut_mm = %s;" % cut)
        self.edit("twin.conf", SHIPPED_BLOCK,
                  "params = %s;\n    targets = %s;\n    max_evaluations = %d;" %
                  (json.dumps(params), json.dumps(targets), max_evals))
        self.conf = os.path.join(self.cfgdir, "twin.conf")

    def conf_text(self):
        with open(self.conf, encoding="utf-8") as f:
            return f.read()

    def calibrate(self, *args, check=None):
        return run(["twin", "--rig", self.rig, "--calibrate-dem"] + list(args), check=check,
                   timeout=900)

    def test_calibrated_modulus_is_read_back_and_meets_its_target(self):
        """A slope of 150 MPa (today's modulus gives ~90 on this packing): the fit prints every
        evaluation, meets the slope within 10 %, writes the modulus with what it was fitted
        to and its residuals; --triaxial -c on that file gives the same slope; a second
        --calibrate-dem without --force is refused before it runs, the file unchanged."""
        self.setup_fit("13.2", ["dem.contact_modulus_MPa"], ["E_MPa"])
        self.edit("materials/gravel.conf", "E_MPa = 280.0;", "E_MPa = 150.0;")
        p = self.calibrate("--json", check=0)
        o = json.loads(p.stdout)
        self.assertTrue(o["met"], p.stderr)
        self.assertEqual(o["written"], self.conf)
        self.assertIn("calibration evaluation 1: dem.contact_modulus_MPa = 300 -> E_MPa",
                      p.stderr)
        self.assertEqual(len(re.findall(r"calibration evaluation \d+:", p.stderr)),
                         o["evaluations"])
        E = {f["name"]: f for f in o["figures"]}
        self.assertTrue(E["E_MPa"]["fitted"])
        self.assertFalse(E["friction_deg"]["fitted"])  # a prediction
        self.assertLessEqual(abs(E["E_MPa"]["model"] - 150.0), 15.0)
        self.assertIn("dem.friction = 0.45", o["fixed"])
        self.assertIn("dem.kn_ks = 1.4", o["fixed"])
        modulus = o["params"][0]["value"]
        self.assertGreater(modulus, 300.0)
        text = self.conf_text()
        block = text[text.index(BEGIN):text.index(END)]
        m = re.search(r"dem_contact_modulus_MPa = ([0-9.e+-]+);", block)
        self.assertIsNotNone(m, block)
        self.assertAlmostEqual(float(m.group(1)), modulus, delta=1e-5 * modulus)
        self.assertIn('UTC to the gravel material "gravel"', block)
        self.assertRegex(block, r"fitted \d{4}-\d\d-\d\d \d\d:\d\d UTC")
        self.assertIn("150 MPa (± 15)", block)
        self.assertIn("(target 150, residual", block)
        self.assertIn("friction angle of the peaks' envelope", block)  # the prediction
        self.assertIn("a prediction", block)

        # read back: the triaxial test on the written twin.conf gives the calibrated slope
        t = json.loads(run(["twin", "--rig", self.rig, "-c", self.conf, "--triaxial", "--json",
                            "--quiet"], check=0).stdout)
        self.assertLessEqual(abs(t["elastic_MPa"] - 150.0), 15.0, t["elastic_MPa"])
        self.assertAlmostEqual(t["elastic_MPa"], E["E_MPa"]["model"], delta=1e-3)
        self.assertTrue(t["quasi_static"]["ok"])
        for test in t["tests"]:
            self.assertGreaterEqual(test["max_strain"], 0.05)

        # a second calibration without --force: refused before any run, nothing changed
        t0 = time.monotonic()
        p = self.calibrate(check=2)
        self.assertLess(time.monotonic() - t0, 5)
        self.assertIn("holds a dem_calibrated block already", p.stderr)
        self.assertIn("--force", p.stderr)
        self.assertNotIn("calibration evaluation", p.stderr)
        self.assertEqual(self.conf_text(), text)

    def test_a_kept_consolidation_gives_the_figures_of_a_fresh_one(self):
        """The bonds' strength to a cohesion of 45 kPa on the 19 mm cut: the evaluations after
        the first keep the consolidated samples (the bonds are formed at the shear); the
        written strength, read back by --triaxial -c, which consolidates afresh, gives the
        same c and slope."""
        self.setup_fit("19.0", ["dem.bond_strength_kPa"], ["cohesion_kPa"], max_evals=12,
                       bond_tensile_kPa="250.0", bond_shear_kPa="250.0")
        self.edit("materials/gravel.conf", "cohesion_kPa = 69.1;", "cohesion_kPa = 45.0;")
        o = json.loads(self.calibrate("--json", "--quiet", check=0).stdout)
        self.assertTrue(o["met"])
        ev = o["evaluation"]
        self.assertFalse(ev[0]["consolidation_reused"])
        self.assertTrue(all(e["consolidation_reused"] for e in ev[1:]), ev)
        self.assertGreater(len(ev), 1)
        fig = {f["name"]: f["model"] for f in o["figures"]}
        t = json.loads(run(["twin", "--rig", self.rig, "-c", self.conf, "--triaxial", "--json",
                            "--quiet"], check=0).stdout)
        self.assertAlmostEqual(t["cohesion_kPa"], fig["cohesion_kPa"], delta=1e-4)
        self.assertAlmostEqual(t["elastic_MPa"], fig["E_MPa"], delta=1e-3)
        self.assertLessEqual(abs(t["cohesion_kPa"] - 45.0), 6.75)

    def test_unreachable_target_exits_1_naming_it_and_writes_nothing(self):
        """Cohesion of 69.1 kPa from the friction alone (spheres without bonds have none):
        exit 1 after the evaluations allowed, the message names the target and its figure,
        twin.conf as it was."""
        self.setup_fit("19.0", ["dem.friction"], ["cohesion_kPa"], max_evals=3)
        before = self.conf_text()
        p = self.calibrate(check=1)
        self.assertIn("the targets are not met after 3 triaxial runs", p.stderr)
        self.assertIn("cohesion_kPa (cohesion of the peaks' envelope)", p.stderr)
        self.assertIn("against 69.1 ± 10.4", p.stderr)
        self.assertIn("nothing written to %s" % self.conf, p.stderr)
        self.assertIn("NOT met", p.stdout)
        self.assertEqual(self.conf_text(), before)

    def test_bad_blocks_are_refused_with_the_file_and_line(self):
        """An unknown target, an unknown parameter, more parameters than targets: exit 2,
        before any triaxial run."""
        self.setup_fit("19.0", ["dem.contact_modulus_MPa"], ["E_MPa"])
        line = self.line_of("twin.conf", "targets = [\"E_MPa\"]")
        self.edit("twin.conf", 'targets = ["E_MPa"]', 'targets = ["E50"]')
        p = self.calibrate(check=2)
        self.assertIn("twin.conf:%d" % line, p.stderr)
        self.assertIn('no target "E50"', p.stderr)
        self.edit("twin.conf", 'targets = ["E50"]', 'targets = ["E_MPa"]')
        self.edit("twin.conf", '"dem.contact_modulus_MPa"];', '"dem.modulus"];')
        p = self.calibrate(check=2)
        self.assertIn('no calibration parameter "dem.modulus"', p.stderr)
        self.edit("twin.conf", '"dem.modulus"];', '"dem.contact_modulus_MPa", "dem.friction"];')
        p = self.calibrate(check=2)
        self.assertIn("2 parameters for 1 target", p.stderr)
        self.assertNotIn("calibration evaluation", p.stderr)


if __name__ == "__main__":
    import unittest
    unittest.main()
