"""`tcrig twin --interlayer-patch` (issue 20, docs/twin-dem.md "The interlayer"): the DEM
composite's coarse-grained interlayer bond against the resolved layer of bonded spheres, for
the user's configuration: the JSON's figures and differences as the docs' table gives them, the
table's text, the particle sizes following the configuration's size cut, and a coat the patch
cannot resolve refused with a message naming the key."""
import json
import unittest

from tcrig_test import TempDirTest, run

FIGURES = ("kn_tension_N_m", "kn_compression_N_m", "ks_N_m", "tensile_N", "shear_N",
           "rocking_top_Nm_rad", "rocking_centre_Nm_rad")


class InterlayerPatch(TempDirTest):

    def test_json_at_the_shipped_configuration(self):
        p = run(["twin", "--rig", self.rig, "--interlayer-patch", "--json", "--quiet"], check=0)
        out = json.loads(p.stdout)
        self.assertEqual(out["thickness_mm"], 1.0)
        self.assertEqual([q["R_mm"] for q in out["particles"]], [4.75, 9.5])
        for q in out["particles"]:
            self.assertEqual(len(q["gaps"]), 8)
            self.assertAlmostEqual(q["gaps"][0]["gap_mm"], 0.0625)
            self.assertGreater(q["spheres"], 100)
            for name in FIGURES:
                f = q["figures"][name]
                if f["coarse"]:
                    # six digits each in the JSON
                    self.assertAlmostEqual(f["diff_pct"], 100 * (f["coarse"] / f["resolved"] - 1),
                                           delta=0.01)
            # what the docs' table says the coarse bond does: stiffness and tensile strength
            # within 7 %, no moment of its own
            for name in ("kn_tension_N_m", "ks_N_m", "tensile_N"):
                self.assertLess(abs(q["figures"][name]["diff_pct"]), 7.0, (q["R_mm"], name))
            self.assertEqual(q["figures"]["rocking_top_Nm_rad"]["coarse"], 0.0)
            self.assertGreater(q["figures"]["rocking_top_Nm_rad"]["resolved"], 0.0)
        # the cut size's shear strength too
        self.assertLess(abs(out["particles"][0]["figures"]["shear_N"]["diff_pct"]), 5.0)

    def test_table_follows_the_size_cut(self):
        p = run(["twin", "--rig", self.rig, "--interlayer-patch", "--size-cut", "13.2",
                 "--quiet"], check=0)
        self.assertIn("interlayer patch test: a coat 1.00 mm thick", p.stdout)
        self.assertIn("particle of 13.2 mm, the mean over 8 gaps", p.stdout)
        self.assertIn("particle of 26.4 mm", p.stdout)
        self.assertIn("tensile strength (N)", p.stdout)

    def test_a_coat_thicker_than_a_sphere_is_refused(self):
        self.edit("twin.conf", "porosity = 0.01;", "porosity = 0.01; thickness_mm = 2.0;")
        p = run(["twin", "--rig", self.rig, "--interlayer-patch", "--quiet"], check=2)
        self.assertIn("interlayer.thickness_mm 2.00 is more than the largest sphere, 1.0 mm",
                      p.stderr)
        self.assertEqual(p.stdout, "")


if __name__ == "__main__":
    unittest.main()
