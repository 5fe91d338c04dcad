"""tcrig's triaxial test cross-checked against LIGGGHTS, a DEM code nobody here wrote: the
sample tcrig consolidates, exported with `tcrig twin --triaxial --export-sample DIR`, sheared
again in LIGGGHTS with the same contact law and micro-parameters (bench/liggghts_triaxial.py),
the two deviator-axial strain curves compared.

The case here is the one where the two codes' laws are the same: monosized spheres (one radius
class, so LIGGGHTS' one stiffness per pair of atom types is the kernel's stiffness exactly, and
its walls' too), 226 of them, a few seconds in each code. What differs is what LIGGGHTS does
not have: PFC's local damping (a contact dashpot stands in) and tcrig's servo (LIGGGHTS' own,
at a quarter of the gain). The curves agree within 5 % of the peak along the pre-peak branch
and in the elastic-stage slope; past it, on the plateau, LIGGGHTS runs lower (docs/twin-
triaxial.md, "Cross-check against LIGGGHTS", says how much and why, on this sample and on the
shipped one). The LIGGGHTS run is skipped, naming the package, where liggghts is not
installed; the export is checked either way."""
import json
import os
import re
import shutil
import sys
import tempfile
import unittest

from tcrig_test import CONFIG, ROOT, run

sys.path.insert(0, os.path.join(ROOT, "bench"))
import liggghts_triaxial  # noqa: E402  (bench/liggghts_triaxial.py)

LIGGGHTS = shutil.which("liggghts")


def monosized_conf(path):
    """The shipped twin.conf with one sieve band that passes everything at the cut: every
    sphere 13.2 mm, the sample four 19 mm wide (226 spheres); the plain linear law at the dem
    block's contact modulus, without the shipped calibration's rolling resistance and bonds,
    which the LIGGGHTS input does not model."""
    with open(os.path.join(CONFIG, "twin.conf")) as f:
        text = f.read()
    text, n = re.subn(r"(# --- dem calibrated \(written by[^\n]*\n).*?(\s*# --- end dem "
                      r"calibrated ---)", r"\1\2", text, flags=re.S)
    if n != 1:
        raise AssertionError("config/twin.conf has no dem calibrated block")
    for key in ("rolling_friction", "bond_tensile_kPa", "bond_shear_kPa"):
        text, n = re.subn(r"(\n\s*%s = )[^;]*;" % key, r"\g<1>0.0;", text, count=1)
        if n != 1:
            raise AssertionError("config/twin.conf has no %s" % key)
    for old, new in (("size_cut_mm = 9.5;", "size_cut_mm = 13.2;"),
                     ("sieve_mm    = [26.5, 19.0, 13.2, 9.5, 4.75, 2.36, 1.18, 0.6, 0.075];",
                      "sieve_mm    = [19.0, 13.2];"),
                     ("passing_pct = [100.0, 86.0, 73.0, 62.0, 45.0, 31.0, 22.0, 15.0, 5.0];",
                      "passing_pct = [100.0, 100.0];")):
        if old not in text:
            raise AssertionError("config/twin.conf no longer has %r" % old)
        text = text.replace(old, new)
    with open(path, "w") as f:
        f.write(text)


class MonosizedSample(unittest.TestCase):
    """tcrig's triaxial test on the monosized sample, each consolidated sample exported."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="tcrig-liggghts-")
        conf = os.path.join(cls.tmp, "mono.conf")
        monosized_conf(conf)
        cls.samples = os.path.join(cls.tmp, "samples")
        p = run(["twin", "-c", conf, "--rig", os.path.join(CONFIG, "rig.conf"), "--triaxial",
                 "--json", "--quiet", "--export-sample", cls.samples], check=0)
        cls.tcrig_json = os.path.join(cls.tmp, "tcrig.json")
        with open(cls.tcrig_json, "w") as f:
            f.write(p.stdout)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)


class ExportSample(MonosizedSample):
    """What --export-sample writes, read back; needs no LIGGGHTS."""

    def test_export_writes_each_consolidated_sample_for_liggghts(self):
        """One data file and one parameter file per confining stress; the data file holds
        every sphere at the kernel's size, the parameters the kernel's own stiffnesses."""
        names = sorted(os.listdir(self.samples))
        self.assertEqual(names, ["sample-103.4kPa.data", "sample-103.4kPa.json",
                                 "sample-27.6kPa.data", "sample-27.6kPa.json",
                                 "sample-68.9kPa.data", "sample-68.9kPa.json"])
        with open(os.path.join(self.samples, "sample-68.9kPa.json")) as f:
            p = json.load(f)
        self.assertEqual(p["particles"], 226)
        self.assertEqual(p["class_radius_m"], [0.0066])
        # kn = E* π r̄² / (r1 + r2) between two spheres, E* π r on a wall (L = r)
        E, r = p["contact_modulus_Pa"], 0.0066
        kn = p["law"]["kn_N_m"]
        self.assertAlmostEqual(kn[0][0] / (E * 3.141592653589793 * r / 2), 1, places=12)
        self.assertAlmostEqual(kn[0][1] / (E * 3.141592653589793 * r), 1, places=12)
        self.assertAlmostEqual(p["law"]["ks_N_m"][0][0], kn[0][0] / p["kn_ks"], delta=1e-6)
        self.assertEqual(p["law"]["friction"], [[0.45, 0.0], [0.0, 0.0]])
        # the path: from rest to 8 % axial strain, the cycle's steps marked
        path = p["platen_path"]
        self.assertAlmostEqual(sum(n * de for _, n, de, _ in path), 0.08, delta=1e-4)
        self.assertTrue(any(c for *_, c in path))
        with open(os.path.join(self.samples, "sample-68.9kPa.data")) as f:
            lines = f.read().split("\n")
        self.assertIn("226 atoms", lines)
        self.assertIn("2 atom types", lines)
        atoms = lines[lines.index("Atoms") + 2:lines.index("Velocities") - 1]
        self.assertEqual(len(atoms), 226)
        for a in atoms:
            v = a.split()
            self.assertEqual((v[1], float(v[2])), ("1", 0.0132))

    def test_export_needs_the_triaxial_test(self):
        p = run(["twin", "--rig", os.path.join(CONFIG, "rig.conf"), "--export-sample",
                 os.path.join(self.tmp, "x")], check=2)
        self.assertIn("--export-sample DIR goes with --triaxial", p.stderr)


@unittest.skipIf(LIGGGHTS is None,
                 "liggghts is not on PATH: the cross-check needs Debian's liggghts package "
                 "(apt-get install liggghts)")
class LiggghtsCrossCheck(MonosizedSample):
    """The 68.9 kPa sample sheared again in LIGGGHTS, the curves compared."""

    @classmethod
    def setUpClass(cls):
        super().setUpClass()
        cls.r = liggghts_triaxial.crosscheck(os.path.join(cls.samples, "sample-68.9kPa.json"),
                                             cls.tcrig_json, os.path.join(cls.tmp, "run"))

    def test_liggghts_follows_tcrig_up_the_pre_peak_branch(self):
        """Same sample, same law: within 5 % of the peak at every matched strain up to 70 % of
        the peak, the elastic-stage slope within 5 %, the peak within 15 % (the plateau is
        where the two runs part), both cells held at σ3. LIGGGHTS' own servo, at a quarter of
        tcrig's gain, holds its walls less well than tcrig's (measured at 68.9 kPa: a wall 6.8 %
        off σ3 up to the peak and 10.6 % on the plateau, against tcrig's 2.3 %)."""
        r = self.r
        self.assertGreater(r["matched_points"], 50)
        self.assertLess(r["branch_max_diff_of_peak"], 0.05, r)
        self.assertLess(abs(r["elastic_diff"]), 0.05, r)
        self.assertLess(abs(r["peak_diff"]), 0.15, r)
        self.assertLess(r["liggghts_servo_to_peak_max"], 0.08, r)
        self.assertLess(r["liggghts_servo_max"], 0.15, r)
        self.assertGreater(r["end_strain"], 0.079)


if __name__ == "__main__":
    unittest.main()
