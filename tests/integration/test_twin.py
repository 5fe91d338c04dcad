"""The twin (issue 5): `tcrig twin` and its JSON, the free rows of RIG.md reproduced at both
gauges, all three intervals and all mixtures, bad input refused with a clear message, ParaView
files read back, the twin as the simulated rig's truth model, and a small DEM composite from an
empty packing cache."""
import json
import shutil
import tempfile
import re
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET

import h5py
import numpy as np

from tcrig_test import CONFIG, TCRIG_SAN, TempDirTest, artifact, run

# RIG.md Table 3, free rows (10^-6/°C) at 10->0, 10->-10, 10->-20 °C
FREE = {
    "SMA13": {"free-1/5": [36.2, 41.0, 42.8], "free-3/5": [32.3, 37.8, 39.5]},
    "AC16": {"free-1/5": [29.3, 32.8, 38.7], "free-3/5": [26.6, 27.7, 29.8]},
    "AC20": {"free-1/5": [25.3, 26.6, 31.0], "free-3/5": [21.1, 20.9, 23.6]},
}
FINALS = [0.0, -10.0, -20.0]


def simulated_run_on_linear_gravel(case, speed="max", quiet=True):
    """A simulated 7-hour test (10 -> 0 °C) with the twin.conf of the case on the continuum
    gravel, for speed (the shipped one is DEM): (session path, the finished process)."""
    case.edit("twin.conf", 'gravel_model = "dem";', 'gravel_model = "linear";')
    out = case.path("s.h5")
    p = run(["run", "--sim", "--speed", speed, "--final", "0", "-o", out, "-c", case.rig] +
            (["--quiet"] if quiet else []), check=0, timeout=180)
    return out, p


class TwinCommand(TempDirTest):
    def twin(self, *args, check=0):
        return run(["twin", "--rig", self.rig, "--cache", self.path("cache")] + list(args),
                   check=check)

    def test_json_is_the_issue_s_object(self):
        p = self.twin("--gravel", "linear", "--json")
        o = json.loads(p.stdout)
        self.assertEqual(set(o), {"mixture", "final_C", "gravel", "effects", "alpha", "R",
                                  "particles", "wall_s"})
        self.assertEqual(o["mixture"], "SMA13")
        self.assertEqual(o["final_C"], -20.0)
        self.assertEqual(o["gravel"], "linear")
        self.assertEqual(o["effects"], ["alpha_T"])
        self.assertEqual(set(o["alpha"]), {"free-1/5", "free-3/5", "composite-1/5",
                                           "composite-3/5"})
        self.assertEqual(o["particles"], 0)
        self.assertGreater(o["wall_s"], 0)
        # α and R as RIG.md defines them: R from the means of the free and composite gauges
        a = o["alpha"]
        a1 = (a["free-1/5"] + a["free-3/5"]) / 2
        a2 = (a["composite-1/5"] + a["composite-3/5"]) / 2
        self.assertAlmostEqual(o["R"], (a1 - a2) / a1, places=6)

    def test_free_rows_within_2_percent_everywhere(self):
        """Both gauges, three intervals, three mixtures: the shipped alpha_T reproduces them.
        The gravel is off ("none", heat only) since the free beam does not see it."""
        for mix, rows in FREE.items():
            for k, final in enumerate(FINALS):
                p = self.twin("--mixture", mix, "--final", str(final), "--gravel", "none",
                              "--json")
                o = json.loads(p.stdout)
                for g in ("free-1/5", "free-3/5"):
                    self.assertLess(abs(o["alpha"][g] - rows[g][k]) / rows[g][k], 0.02,
                                    "%s %s 10->%g: %.2f vs %.1f" % (mix, g, final,
                                                                     o["alpha"][g], rows[g][k]))

    def test_without_alpha_T_the_coefficient_is_constant(self):
        a = [json.loads(self.twin("--gravel", "none", "--effects", "", "--final", str(f),
                                  "--json").stdout)["alpha"]["free-1/5"] for f in (0, -20)]
        self.assertAlmostEqual(a[0], a[1], delta=0.01)

    def test_bad_input_is_refused_with_its_name(self):
        p = self.twin("--effects", "alpha_T,warp_drive", check=2)
        self.assertIn('no effect "warp_drive"', p.stderr)
        self.assertIn("alpha_T", p.stderr)
        p = self.twin("--gravel", "sand", check=2)
        self.assertIn("--gravel sand", p.stderr)
        self.edit("twin.conf", "zone_mm = 5.0;", "zone_mm = -5.0;")
        p = self.twin(check=2)
        line = self.line_of("twin.conf", "zone_mm = -5.0;")
        self.assertIn("twin.conf:%d: twin.zone_mm: expected a number in [0.5, 50] mm" % line,
                      p.stderr)

    def test_the_continuum_composite_is_on_the_dem_composite_s_mesh(self):
        """The three gravel models share one mesh: the composite's beam and its continuum
        gravel in zones of composite_zone_mm (10 mm) in plan and zone_mm (5 mm) in height, as
        the DEM composite's beam, said in the output; against 5 mm in plan too (the mesh the
        continuum composite had before) its α moves by less than 0.1 % and R by less than
        0.001 (docs/twin.md: resolution)."""
        p = self.twin("--gravel", "linear", "--final", "0")
        self.assertRegex(p.stdout, r"zones 5 mm \(the composite 10 × 10 × 5 mm\)")
        coarse = json.loads(self.twin("--gravel", "linear", "--final", "0", "--json").stdout)
        self.edit("twin.conf", "composite_zone_mm = 10.0;", "composite_zone_mm = 5.0;")
        p = self.twin("--gravel", "linear", "--final", "0")
        self.assertRegex(p.stdout, r"zones 5 mm, effects")
        fine = json.loads(self.twin("--gravel", "linear", "--final", "0", "--json").stdout)
        for g in ("composite-1/5", "composite-3/5"):
            self.assertLess(abs(coarse["alpha"][g] / fine["alpha"][g] - 1), 1e-3, g)
            self.assertNotEqual(coarse["alpha"][g], fine["alpha"][g], g)
        for g in ("free-1/5", "free-3/5"):  # the free beam keeps its 5 mm zones
            self.assertEqual(coarse["alpha"][g], fine["alpha"][g], g)
        self.assertAlmostEqual(coarse["R"], fine["R"], delta=1e-3)

    def test_mc_halves_no_step_by_default_and_says_so(self):
        """The shipped twin.conf halves no mc step (mc_max_halvings = 0: docs/twin.md, how far mc's
        answer is known) and the summary line says so; with halvings allowed it names the
        finest sub-step and counts what it halved. 10 -> 0 °C, where a few steps stall."""
        def counted(summary):
            """The count the mc summary line (after its worst ratio) starts with."""
            out = self.twin("--gravel", "mc", "--final", "0").stdout
            m = re.search(r"mc: worst unbalanced-force ratio of a step [\d.e-]+, (\d+) " +
                          summary, out)
            self.assertIsNotNone(m, out)
            return int(m.group(1))

        self.assertGreater(counted(r"steps? accepted above the tolerance, stalled or at "
                                   r"max_iterations \(mc_max_halvings = 0: none halved\)"), 0)
        self.edit("twin.conf", "mc_max_halvings = 0;", "mc_max_halvings = 2;")
        self.assertGreater(counted(r"\(sub\)steps? halved for not converging, \d+ left above "
                                   r"the tolerance at the finest sub-step \(1/4\)"), 0)

    def test_adaptive_steps_keep_the_fixed_steps_alpha(self):
        """The mechanics steps follow the error of the values carried between them: α and R as
        with the configured fixed steps (step_tolerance_ue = 0) within 0.1 %, in fewer steps."""
        def steps(stderr):
            return [int(line.split()[3]) for line in stderr.splitlines()
                    if line.startswith("twin: specimen ") and " steps, " in line]

        args = ["--gravel", "linear", "--final", "-10", "--json"]
        env = {"TCRIG_TWIN_DEBUG": "1"}
        p = run(["twin", "--rig", self.rig, "--cache", self.path("cache")] + args, env=env)
        self.edit("twin.conf", "step_tolerance_ue = 0.25;", "step_tolerance_ue = 0;")
        q = run(["twin", "--rig", self.rig, "--cache", self.path("cache")] + args, env=env)
        a, f = json.loads(p.stdout), json.loads(q.stdout)
        for g, v in f["alpha"].items():
            self.assertLess(abs(a["alpha"][g] - v) / v, 1e-3, g)
        self.assertAlmostEqual(a["R"], f["R"], delta=1e-3 * abs(f["R"]) + 1e-5)
        sa, sf = steps(p.stderr), steps(q.stderr)
        self.assertEqual(len(sa), 3)
        self.assertTrue(all(x < y for x, y in zip(sa, sf)), "%s vs %s" % (sa, sf))
        # and the values carried between the steps stay near the solved ones, at the ramp's
        # start and end too (3.6 µε at the end of the ramp when the air's change of course
        # was seen late)
        off = [float(m) for m in re.findall(r"carried values off by ([\d.]+) µε at most",
                                            p.stderr)]
        self.assertEqual(len(off), 3)
        self.assertLess(max(off), 2.0, p.stderr)

    def test_vtk_files_over_time(self):
        out = self.path("vtk")
        self.twin("--gravel", "linear", "--final", "0", "--vtk", out)
        pvd = ET.parse(os.path.join(out, "twin.pvd")).getroot()
        sets = pvd.findall(".//DataSet")
        times = sorted({float(d.get("timestep")) for d in sets})
        self.assertEqual(times[0], 0.0)
        self.assertGreaterEqual(len(times), 10)
        for d in sets:
            self.assertTrue(os.path.exists(os.path.join(out, d.get("file"))), d.get("file"))
        last = max(d.get("file") for d in sets if d.get("file").startswith("composite_"))
        grid = ET.parse(os.path.join(out, last)).getroot()
        piece = grid.find(".//Piece")
        npts = int(piece.get("NumberOfPoints"))
        disp = [a for a in grid.iter("DataArray") if a.get("Name") == "displacement"][0]
        u = np.array(disp.text.split(), dtype=float).reshape(npts, 3)
        # the composite has contracted: the beam's far end moved towards the middle
        self.assertLess(u[:, 0].min(), -1e-5)
        names = {a.get("Name") for a in grid.iter("DataArray")}
        self.assertTrue({"displacement", "strain", "eigenstrain", "material"} <= names)


class TwinUnderSanitizers(TempDirTest):
    def test_whole_program_clean_under_asan_and_ubsan(self):
        p = run(["twin", "--rig", self.rig, "--gravel", "mc", "--final", "0", "--json"],
                binary=TCRIG_SAN, env={"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=1"},
                check=0)
        self.assertNotIn("AddressSanitizer", p.stderr)
        self.assertNotIn("runtime error", p.stderr)
        o = json.loads(p.stdout)
        self.assertAlmostEqual(o["alpha"]["free-1/5"], 36.2, delta=0.02 * 36.2)


class TwinCalibrated(TempDirTest):
    def test_the_calibrated_gravel_restrains_as_the_lab(self):
        """Linear gravel, 10 -> 0 °C: the shipped calibration (the gravel's horizontal modulus
        and its cross-anisotropy) gives RIG.md's SMA13 R (0.12) within 0.02 and both composite
        α within 3 %; RIG.md's isotropic 280 MPa gravel gives R 0.032; the free beams do not
        notice. As in the lab at 0 °C, the calibrated gravel restrains the upper gauge more
        than the lower (it holds the beam flat); an isotropic gravel of the same horizontal
        modulus restrains the lower one more (the beam, held at its bottom, bends)."""
        args = ["twin", "--rig", self.rig, "--gravel", "linear", "--final", "0", "--json"]
        cal = json.loads(run(args, check=0).stdout)
        rig = json.loads(run(args + ["--set", "gravel.E_MPa=280", "--set", "gravel.Ev_ratio=1"],
                             check=0).stdout)
        iso = json.loads(run(args + ["--set", "gravel.Ev_ratio=1"], check=0).stdout)
        self.assertAlmostEqual(cal["R"], 0.12, delta=0.02)
        self.assertAlmostEqual(rig["R"], 0.032, delta=0.004)
        for g in ("free-1/5", "free-3/5"):
            self.assertEqual(cal["alpha"][g], rig["alpha"][g])
        a = cal["alpha"]
        self.assertAlmostEqual(a["composite-1/5"], 30.8, delta=0.03 * 30.8)
        self.assertAlmostEqual(a["composite-3/5"], 29.3, delta=0.03 * 29.3)

        def restrained(o, g):
            return 1 - o["alpha"]["composite-" + g] / o["alpha"]["free-" + g]
        self.assertGreater(restrained(cal, "1/5"), restrained(cal, "3/5"))
        self.assertLess(restrained(iso, "1/5"), restrained(iso, "3/5"))
        # the bound crust (not calibrated; interlayer.penetration_mm) adds to it
        crust = json.loads(run(args + ["--set", "interlayer.penetration_mm=10", "--set",
                                       "interlayer.crust_modulus_MPa=2000"],
                               check=0).stdout)
        self.assertGreater(crust["R"], cal["R"] + 0.01)

    def test_the_ends_lift_tells_a_base_that_holds_the_beam_flat(self):
        """The text output's ends' lift (the top surface's rise at the beam's end over its
        middle, a measurement the rig does not make): the free beam curls up by its depth
        gradient of α (15.6 µm at 0 °C); the calibrated, vertically stiff gravel holds the
        composite flatter than that (10.7 µm), an isotropic gravel of the same E_h bends it
        further (19.1 µm)."""
        args = ["twin", "--rig", self.rig, "--gravel", "linear", "--final", "0"]
        pat = re.compile(r"^  ends' lift +free ([0-9.-]+) µm, composite ([0-9.-]+) µm", re.M)
        cal = pat.search(run(args, check=0).stdout)
        iso = pat.search(run(args + ["--set", "gravel.Ev_ratio=1"], check=0).stdout)
        self.assertIsNotNone(cal)
        self.assertIsNotNone(iso)
        free, comp = float(cal.group(1)), float(cal.group(2))
        self.assertAlmostEqual(free, 15.6, delta=1.0)
        self.assertEqual(float(iso.group(1)), free)
        self.assertLess(comp, free - 3)
        self.assertGreater(float(iso.group(2)), free + 2)


class EffectParametersAsCalibrationParameters(TempDirTest):
    """An effect's parameters (EFFECT.PARAM) are calibration parameters like the model's: by
    --set, in a calibrated block (its dot an underscore, whatever underscores the names have),
    in calibration.params; refused, by name, while their effect is off."""
    ARGS = ["--gravel", "linear", "--final", "0", "--json", "--set", "gravel.E_MPa=281.2",
            "--set", "gravel.Ev_ratio=1"]

    def twin(self, *args, check=0):
        return run(["twin", "--rig", self.rig] + self.ARGS + list(args), check=check)

    def test_relaxation_by_set_by_block_and_refused_while_off(self):
        elastic = json.loads(self.twin().stdout)
        by_set = json.loads(self.twin("--effects", "alpha_T,relaxation", "--set",
                                      "relaxation.g=0.9", "--set",
                                      "relaxation.log10_tau_s=2").stdout)
        # most of the asphalt's modulus relaxes: the gravel holds it back more
        self.assertGreater(by_set["R"], elastic["R"] + 0.05, (elastic["R"], by_set["R"]))
        self.edit("twin.conf", 'enabled = ["alpha_T"];', 'enabled = ["alpha_T", "relaxation"];')
        self.edit("twin.conf", "    gravel_Ev_ratio = 3.88694;",
                  "    gravel_Ev_ratio = 3.88694;\n"
                  "    relaxation_g = 0.9; relaxation_log10_tau_s = 2.0;")
        by_block = json.loads(self.twin().stdout)
        self.assertEqual(by_block["R"], by_set["R"])
        self.assertEqual(by_block["alpha"], by_set["alpha"])
        # an effect whose name has an underscore of its own
        self.edit("twin.conf", 'enabled = ["alpha_T", "relaxation"];',
                  'enabled = ["alpha_T", "relaxation", "gravel_contraction"];')
        self.edit("twin.conf", "relaxation_log10_tau_s = 2.0;",
                  "relaxation_log10_tau_s = 2.0; gravel_contraction_alpha = 20.0;")
        shrunk = json.loads(self.twin().stdout)
        self.assertEqual(shrunk["alpha"],
                         json.loads(self.twin("--set", "gravel_contraction.alpha=20").stdout)
                         ["alpha"])
        self.assertNotEqual(shrunk["alpha"], by_set["alpha"])
        # alpha_T's parameters are the mixture's (its material file): a calibrated block's
        # value of one is kept over it, as --set's is
        self.edit("twin.conf", "gravel_contraction_alpha = 20.0;",
                  "gravel_contraction_alpha = 20.0; alpha_T_Tg_C = -15.0;")
        glassy = json.loads(self.twin().stdout)
        self.assertNotEqual(glassy["alpha"]["free-1/5"], shrunk["alpha"]["free-1/5"])
        self.assertEqual(glassy["alpha"],
                         json.loads(self.twin("--set", "alpha_T.Tg_C=-15").stdout)["alpha"])
        # refused by name while the effect is off, and an unknown one with the known names
        p = self.twin("--effects", "alpha_T", "--set", "relaxation.g=0.5", check=2)
        self.assertIn("--set: relaxation.g: the effect relaxation is not enabled "
                      "(twin.effects.enabled, or --effects)", p.stderr)
        p = self.twin("--set", "relaxation.gee=0.5", check=2)
        self.assertIn('no calibration parameter "relaxation.gee" (known: dem.contact_modulus_MPa',
                      p.stderr)
        self.assertIn("or an effect's EFFECT.PARAM: tcrig twin --effects-list)", p.stderr)
        p = self.twin("--effects", "alpha_T,relaxation", "--set", "relaxation.g=1.5", check=2)
        self.assertIn("relaxation.g = 1.5: expected [0, 0.95]", p.stderr)


class FitAlphaWithTheTwinsAsphalt(TempDirTest):
    """`tcrig twin --fit-alpha` fits alpha_T so that the twin's own free beams, with the
    asphalt model the twin runs (relaxation on or off), meet the mixture's free rows: a
    relaxing asphalt moves the free beams off the closed form (4 % at 0 °C at g 0.9), and the
    fit takes that in."""

    def free_rows(self):
        out = {}
        for final in FINALS:
            j = json.loads(run(["twin", "--rig", self.rig, "--gravel", "none", "--final",
                                str(final), "--json"], check=0).stdout)
            out[final] = (j["alpha"]["free-1/5"], j["alpha"]["free-3/5"])
        return out

    def worst(self, rows):
        return max(abs(rows[f][g] / FREE["SMA13"][name][i] - 1)
                   for i, f in enumerate(FINALS)
                   for g, name in enumerate(("free-1/5", "free-3/5")))

    def test_the_fit_meets_the_free_rows_with_a_relaxing_asphalt(self):
        self.edit("twin.conf", 'enabled = ["alpha_T"];',
                  'enabled = ["alpha_T", "relaxation"]; relaxation = { g = 0.9; };')
        before = self.worst(self.free_rows())
        # the shipped alpha_T, fitted to an elastic asphalt, misses with this one
        self.assertGreater(before, 0.03)
        p = run(["twin", "--rig", self.rig, "--fit-alpha"], check=0)
        self.assertRegex(p.stdout, r"the twin's free beams' largest misfit to the free rows "
                                   r"0\.[0-2][0-9] %, after [2-6] fits of the closed form; "
                                   r"the form's own 0\.[0-2][0-9] %")
        self.assertIn("to -20.0 °C   1/5", p.stdout)
        with open(os.path.join(self.cfgdir, "materials", "SMA13.conf"), encoding="utf-8") as f:
            self.assertIn("alpha_T fitted by `tcrig twin --fit-alpha`", f.read())
        after = self.free_rows()
        self.assertLess(self.worst(after), 0.003, after)
        # what the fit printed is what the twin then reads
        m = re.search(r"to -20\.0 °C   1/5 +([0-9.]+)", p.stdout)
        self.assertAlmostEqual(float(m.group(1)), after[-20.0][0], delta=0.006)


class TwinCalibrate(TempDirTest):
    def test_calibrate_fits_the_gravel_and_meets_the_six_rows(self):
        """`tcrig twin --calibrate` on a coarse twin (12.5 mm zones, 120 s heat steps), from a
        calibrated block set back to RIG.md's isotropic 280 MPa gravel: GSL's fit finds the
        gravel's horizontal modulus and its cross-anisotropy again (805 MPa and E_v/E_h 3.76
        here, 805 and 3.89 at 5 mm), prints the six α and three R against RIG.md's SMA13 rows,
        all six α within 3 % and the three R within 0.02 (the isotropic gravel left two of six),
        and writes both values to twin.conf, which the next run reads."""
        self.edit("twin.conf", "  zone_mm = 5.0;", "  zone_mm = 12.5;")
        self.edit("twin.conf", "thermal_dt_s = 30.0;", "thermal_dt_s = 120.0;")
        conf = os.path.join(self.cfgdir, "twin.conf")
        with open(conf, encoding="utf-8") as f:
            text = f.read()
        text, n = re.subn(r"\n    gravel_E_MPa = [0-9.e+-]+;\n", "\n    gravel_E_MPa = 280;\n",
                          text)
        self.assertEqual(n, 1)
        text, n = re.subn(r"\n    gravel_Ev_ratio = [0-9.e+-]+;\n", "\n    gravel_Ev_ratio = 1;\n",
                          text)
        self.assertEqual(n, 1)
        with open(conf, "w", encoding="utf-8") as f:
            f.write(text)
        p = run(["twin", "--rig", self.rig, "--calibrate"], check=0)
        m = re.search(r"^  gravel\.E_MPa +([0-9.e+]+) +\[280, 2800\]$", p.stdout, re.M)
        self.assertIsNotNone(m, p.stdout)
        E = float(m.group(1))
        self.assertGreater(E, 700)
        self.assertLess(E, 900)
        m = re.search(r"^  gravel\.Ev_ratio +([0-9.e+]+) +\[1, 10\]$", p.stdout, re.M)
        self.assertIsNotNone(m, p.stdout)
        ratio = float(m.group(1))
        self.assertGreater(ratio, 3.0)
        self.assertLess(ratio, 4.6)
        rows = re.findall(r"^  10→(-?\d+) +(1/5|3/5) +([0-9.]+) +([0-9.]+) +([+-][0-9.]+) %",
                          p.stdout, re.M)
        self.assertEqual(len(rows), 6, p.stdout)
        self.assertEqual([(r[0], r[1], r[2]) for r in rows[:2]],
                         [("0", "1/5", "30.8"), ("0", "3/5", "29.3")])
        for r in rows:  # the error column is the two α's (each rounded), each within 3 %
            self.assertAlmostEqual(float(r[4]), 100 * (float(r[3]) / float(r[2]) - 1),
                                   delta=0.07)
            self.assertLessEqual(abs(float(r[4])), 3.0, r)
        self.assertRegex(p.stdout, r"α within 3 %: 6 of 6")
        self.assertRegex(p.stdout, r"R within 0\.02: 3 of 3")
        with open(conf, encoding="utf-8") as f:
            text = f.read()
        written = re.search(r"\n    gravel_E_MPa = ([0-9.e+-]+);\n", text)
        self.assertIsNotNone(written)
        self.assertAlmostEqual(float(written.group(1)), E, delta=0.5)
        written = re.search(r"\n    gravel_Ev_ratio = ([0-9.e+-]+);\n", text)
        self.assertIsNotNone(written)
        self.assertAlmostEqual(float(written.group(1)), ratio, delta=0.005)
        o = json.loads(run(["twin", "--rig", self.rig, "--gravel", "linear", "--final", "0",
                            "--json"], check=0).stdout)
        self.assertAlmostEqual(o["R"], 0.12, delta=0.02)
        self.assertAlmostEqual(o["alpha"]["composite-3/5"], 29.3, delta=0.03 * 29.3)

    def test_mc_refuses_an_anisotropic_gravel(self):
        """The mc gravel's Mohr–Coulomb return is isotropic: asking it for a cross-anisotropic
        gravel is an error that names the parameter, not a silent isotropic run."""
        p = run(["twin", "--rig", self.rig, "--gravel", "mc", "--final", "0", "--set",
                 "gravel.Ev_ratio=3"])
        self.assertNotEqual(p.returncode, 0)
        self.assertIn("gravel.Ev_ratio = 3: the mc gravel is isotropic", p.stderr)


class TwinAsTruth(TempDirTest):
    TRUTH = "twin"

    def test_simulated_rig_samples_the_twin(self):
        out, p = simulated_run_on_linear_gravel(self)
        self.assertIn("free", p.stdout)
        with h5py.File(out, "r") as f:
            v = f["acq/values"][:]
            t = f["acq/time"][:]
        # free beam at 10 -> 0 °C: the twin's α, as RIG.md's row
        end = t > t[-1] - 60
        base = (t > 10800 - 60) & (t <= 10800)
        a = (v[end, 0].mean() - v[base, 0].mean()) / (v[end, 5].mean() - v[base, 5].mean())
        self.assertAlmostEqual(a, 36.2, delta=0.02 * 36.2)
        # the gravel (under the composite's beam) lags the air during the ramp
        ramp_end = int(np.searchsorted(t, 10800 + 3600))
        self.assertGreater(v[ramp_end, 7], v[ramp_end, 8] + 0.5)

    def test_truth_by_path_to_a_twin_style_config(self):
        self.edit("twin.conf", 'gravel_model = "dem";', 'gravel_model = "mc";')
        alt = os.path.join(self.cfgdir, "twin-linear.conf")
        with open(os.path.join(self.cfgdir, "twin.conf"), encoding="utf-8") as f:
            text = f.read().replace('gravel_model = "mc";', 'gravel_model = "linear";')
        with open(alt, "w", encoding="utf-8") as f:
            f.write(text)
        self.edit("rig.conf", 'truth = "twin";', 'truth = "%s";' % alt)
        out = self.path("p.h5")
        run(["run", "--sim", "--speed", "max", "--final", "0", "--quiet", "-o", out, "-c",
             self.rig], check=0)
        with h5py.File(out, "r") as f:
            self.assertEqual(f["acq/values"].shape[0], 7 * 3600 + 1)
        self.edit("rig.conf", 'truth = "%s";' % alt, 'truth = "%s";' % self.path("none.conf"))
        p = run(["run", "--sim", "--speed", "max", "--final", "0", "--quiet", "-o", out, "-c",
                 self.rig], check=2)
        self.assertIn("none.conf: cannot read the twin's configuration", p.stderr)


class TwinTriaxial(TempDirTest):
    """One run of `tcrig twin --triaxial` on a coarse packing (13.2 mm cut, ~500 spheres a
    sample) for speed, read three ways: the JSON object, the HTML report, the refusals."""

    @classmethod
    def setUpClass(cls):
        cls.tmpc = tempfile.mkdtemp(prefix="tcrig-triax-")
        cls.report = os.path.join(cls.tmpc, "triax.html")
        cls.p = run(["twin", "--rig", os.path.join(CONFIG, "rig.conf"), "--triaxial",
                     "--size-cut", "13.2", "--json", "--report", cls.report], check=0)
        cls.o = json.loads(cls.p.stdout)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmpc, ignore_errors=True)

    def test_triaxial_reports_a_quasi_static_modulus_and_its_envelope(self):
        """Three tests at the study's confining stresses, their peaks on the Mohr-Coulomb line
        it reports, quasi-static by the inertial number, the cell's σ3 held by the servo."""
        o, p = self.o, self.p
        tests = o["tests"]
        self.assertEqual([t["confining_kPa"] for t in tests], [27.6, 68.9, 103.4])
        peaks = [t["peak_deviator_kPa"] for t in tests]
        self.assertLess(peaks[0], peaks[1])
        self.assertLess(peaks[1], peaks[2])
        # σ1 = N σ3 + 2 c √N with sin φ = (N - 1) / (N + 1): the reported φ and c give the
        # peaks back within the least-squares line's own residual
        sphi = np.sin(np.radians(o["friction_deg"]))
        N = (1 + sphi) / (1 - sphi)
        s3 = np.array([t["confining_kPa"] for t in tests])
        s1 = N * s3 + 2 * o["cohesion_kPa"] * np.sqrt(N)
        resid = s1 - s3 - np.array(peaks)
        self.assertAlmostEqual(np.sqrt(np.mean(resid ** 2)), o["envelope"]["rms_kPa"], delta=0.01)
        self.assertLess(o["envelope"]["rms_kPa"], 12.0)
        # the shipped, calibrated DEM: near the lab's 37.4° on this coarser cut too
        self.assertGreater(o["friction_deg"], 33.0)
        self.assertLess(o["friction_deg"], 42.0)
        # the lab's figures come from the gravel's material file
        self.assertEqual(o["lab"], {"E_MPa": 280.0, "friction_deg": 37.4, "cohesion_kPa": 69.1})
        for t in tests:
            # to at least 5 % axial strain, quasi-static, the servo within 2 % of σ3 (rms)
            self.assertGreaterEqual(t["max_strain"], 0.05)
            self.assertLess(t["inertial_max"], 1e-3)
            self.assertLess(t["servo_mean_rms"], 0.02)
            self.assertLess(t["servo_to_peak_mean_rms"], 0.01)
            self.assertLessEqual(t["servo_to_peak_max"], t["servo_max"])
            self.assertGreater(t["wall_s"], 0)
            # the bonded sample is brittle (docs/twin-triaxial.md: the shipped figures): its
            # curve nearly straight to the peak, E50 within 10 % of the elastic stage's slope
            self.assertLess(abs(t["E50_MPa"] / t["elastic_MPa"] - 1), 0.1, t)
            self.assertGreater(t["Eur_MPa"], 0.8 * t["E50_MPa"], t)
            self.assertGreater(t["bonds"], t["bonds_intact"], t)
            self.assertAlmostEqual(t["ur_amplitude"], 1e-4, delta=2e-5)
        self.assertTrue(o["quasi_static"]["ok"])
        self.assertIn("E50", p.stderr)
        self.assertIn("servo within", p.stderr)

    def test_unbonded_spheres_are_stiffer_on_reloading_than_on_first_loading(self):
        """The spheres without bonds or rolling resistance (the DEM before its calibration):
        a granular curve, the elastic stage stiffer than the secant to half the peak and the
        unload-reload cycle of 1e-4 strain stiffer than both, the peak at 1 % strain or more."""
        self.set_dem(rolling_friction="0.0", bond_tensile_kPa="0.0", bond_shear_kPa="0.0",
                     contact_modulus_MPa="300.0")
        o = json.loads(run(["twin", "--rig", self.rig, "--triaxial", "--size-cut", "13.2",
                            "--json", "--quiet"], check=0).stdout)
        for t in o["tests"]:
            self.assertEqual(t["bonds"], 0)
            self.assertGreater(t["elastic_MPa"], t["E50_MPa"], t)
            self.assertGreater(t["Eur_MPa"], t["E50_MPa"], t)
            self.assertGreater(t["peak_strain"], 0.01, t)
        self.assertLess(o["friction_deg"], 30.0)

    def test_json_curves_are_the_tests_stress_strain_curves(self):
        """Each test's curve: rising strain from 0 to the end, its largest deviator the
        reported peak (the peak is of the curve smoothed over a few records: within 10 %),
        E50 the secant to where the curve first reaches half the peak."""
        for t in self.o["tests"]:
            c = t["curve"]
            e, q = np.array(c["strain"]), np.array(c["deviator_kPa"])
            self.assertEqual(len(e), len(q))
            self.assertEqual(len(e), len(c["volumetric"]))
            self.assertGreater(len(e), 100)
            self.assertLessEqual(len(e), 400)
            self.assertTrue(np.all(np.diff(e) > 0), "strain not rising")
            self.assertLess(e[0], 1e-4)
            self.assertAlmostEqual(e[-1], t["max_strain"], delta=1e-3)
            self.assertAlmostEqual(q.max(), t["peak_deviator_kPa"], delta=0.1 * q.max())
            k = int(np.argmax(q >= t["peak_deviator_kPa"] / 2))
            self.assertAlmostEqual(q[k] / e[k] / 1e3, t["E50_MPa"], delta=0.3 * t["E50_MPa"])

    def test_report_plots_the_three_curves_beside_the_lab(self):
        with open(self.report, encoding="utf-8") as f:
            html = f.read()
        self.assertTrue('<div id="triax-plot"' in html)
        self.assertTrue("new Dygraph(" in html)
        # the plotting code itself, inlined: the page opens offline
        self.assertTrue("RangeSelector Plugin" in html and "<script src" not in html)
        m = re.search(r'<script type="application/json" id="tc-triax">(.*?)</script>', html,
                      re.S)
        self.assertIsNotNone(m)
        data = json.loads(m.group(1))
        self.assertEqual([t["curve"]["strain"] for t in data["tests"]],
                         [t["curve"]["strain"] for t in self.o["tests"]])
        table = re.search(r'<table id="triax-lab">(.*?)</table>', html, re.S).group(1)
        self.assertIn("<td>%.1f</td><td>37.4</td>" % self.o["friction_deg"], table)
        self.assertIn("<td>%.1f</td><td>69.1</td>" % self.o["cohesion_kPa"], table)
        # in a real browser: the plot drawn, its three curves named in the legend
        import chromium_cdp as cdp
        b = cdp.Browser(1280, 1400)
        try:
            b.open("file://" + self.report)
            b.wait_for("document.body.getAttribute('data-ready') === '1'", 30)
            self.assertGreater(b.eval("document.querySelectorAll('#triax-plot canvas').length"),
                               0)
            legend = b.eval("document.querySelector('#triax-plot .dygraph-legend').textContent")
            for s3 in ("27.6", "68.9", "103.4"):
                self.assertIn("σ3 %s kPa" % s3, legend)
            b.screenshot(artifact("twin-triaxial-report.png"))
        finally:
            b.close()

    def test_report_is_refused_before_the_tests_run(self):
        """An existing report file without --force, a --report without --triaxial: exit 2 at
        once, the message naming the file or the option, the file untouched."""
        path = self.path("kept.html")
        with open(path, "w", encoding="utf-8") as f:
            f.write("kept")
        p = run(["twin", "--triaxial", "--report", path], check=2, timeout=20)
        self.assertIn(path, p.stderr)
        self.assertIn("--force", p.stderr)
        with open(path, encoding="utf-8") as f:
            self.assertEqual(f.read(), "kept")
        p = run(["twin", "--report", path], check=2, timeout=20)
        self.assertIn("--report FILE.html goes with --triaxial", p.stderr)


class TwinAlongsideByDefault(TempDirTest):
    """The shipped rig.conf: the simulated gauges sample the twin and the twin alongside is the
    same twin, so a simulated test is coherent: no deviation flag, predictions on the gauges."""
    TRUTH = "twin"
    ALONGSIDE = "twin"

    def test_shipped_default_raises_no_flag_and_predicts_every_gauge(self):
        with open(self.rig, encoding="utf-8") as f:
            self.assertIn('twin = { model = "twin";', f.read())
        out, p = simulated_run_on_linear_gravel(self)
        self.assertIn('twin "twin":', p.stderr)
        with h5py.File(out, "r") as f:
            kinds = [k.decode() for k in f["events"]["kind"]]
            v = f["acq/values"][:, :5]
            tw = f["twin/strain"][:]
            self.assertEqual(f["twin/time"].shape[0], f["acq/time"].shape[0])
        self.assertNotIn("deviation", kinds)
        self.assertNotIn("alarm", kinds)
        d = v - tw
        # what parts them is the gauges' noise (0.5 µε), the chamber's reading of the air and
        # the values the two twins carry between their mechanics steps, taken at other times:
        # over a minute, within 3 µε on every gauge (5.7 µε on the composite's upper gauge at
        # the start of the ramp while a twin from rest carried its gauges' free strain whole)
        self.assertLess(np.sqrt(np.mean(d ** 2)), 1.0)
        self.assertLess(np.abs(d).max(), 6.0)
        minute = np.array([np.convolve(d[:, j], np.ones(60) / 60, "valid")
                           for j in range(d.shape[1])])
        self.assertLess(np.abs(minute).max(), 3.0)


class PacedRunTheMachineCannotKeep(TempDirTest):
    """--speed far beyond what the machine can do, with the twin alongside: the clock waits for
    the work (the twin's too) rather than running ahead of its data, and the run ends with
    coherent numbers."""
    ALONGSIDE = "twin"

    def test_the_clock_waits_for_the_work_and_the_run_ends(self):
        # before: the chamber's clock ran to 100632 s while the scans were at 8000 (α "—"),
        # the twin fell hours behind, dropped the air it could not queue, and the end waited
        # for it with a ring of 266 rows: it never ended
        out, p = simulated_run_on_linear_gravel(self, "1000000", quiet=False)
        self.assertIn("could not keep --speed 1e+06", p.stderr)
        rows, _ = summary_rows(p.stdout)
        # the free rows of RIG.md (36.2, 32.3) as a run at --speed max gives them
        self.assertAlmostEqual(rows[("free", "1/5")], 36.2, delta=0.15)
        self.assertAlmostEqual(rows[("free", "3/5")], 32.3, delta=0.15)
        with h5py.File(out, "r") as f:
            ev = f["events"][:]
            self.assertEqual(f["twin/time"].shape[0], f["acq/time"].shape[0])
            self.assertTrue(np.all(np.isfinite(f["twin/strain"][:])))
        self.assertLessEqual(ev["time"].max(), 7 * 3600 + 1)
        # a simulated run waits for its twin as for any work: no reading dropped, none late
        alarms = [e["text"].decode() for e in ev if e["kind"] == b"alarm"]
        self.assertEqual([a for a in alarms if "queue full" in a or "twin behind" in a], [])


def summary_rows(stdout):
    """{(specimen, gauge): α} from the run's summary table."""
    rows = {}
    for line in stdout.splitlines():
        m = re.match(r"^\s+(free|composite|reference)\s+(\S+)\s+(-?[\d.]+)\s*$", line)
        if m:
            rows[(m.group(1), m.group(2))] = float(m.group(3))
    return rows, None


class TwinDem(TempDirTest):
    def test_small_dem_composite_from_an_empty_cache(self):
        """A coarse DEM (size cut 13.2 mm): the packing is made, cached, and used again."""
        cache = self.path("cache")
        args = ["twin", "--rig", self.rig, "--cache", cache, "--gravel", "dem", "--size-cut",
                "13.2", "--final", "0", "--json", "--set", "interlayer.penetration_mm=10"]
        p = run(args, check=0)
        o = json.loads(p.stdout)
        self.assertGreater(o["particles"], 200)
        self.assertIn("making the gravel packing", p.stderr)
        # a crust binds the contacts in the layer's top
        m = re.search(r"(\d+) bonded pairs in the crust", p.stderr)
        self.assertIsNotNone(m, p.stderr)
        self.assertGreater(int(m.group(1)), 20)
        self.assertTrue(all(np.isfinite(list(o["alpha"].values()))))
        files = os.listdir(cache)
        self.assertEqual(len(files), 1)
        self.assertRegex(files[0], r"^packing-[0-9a-f]{16}\.bin$")
        p2 = run(args, check=0)
        self.assertNotIn("making the gravel packing", p2.stderr)
        self.assertEqual(json.loads(p2.stdout)["alpha"], o["alpha"])
        # the same packing in another order (as another code's would come): the coupled
        # solve's tables are built from it in spatial order, so the figures are the same
        shuffle_packing_file(os.path.join(cache, files[0]), seed=3)
        p3 = run(args, check=0)
        self.assertNotIn("making the gravel packing", p3.stderr)
        o3 = json.loads(p3.stdout)
        self.assertEqual(o3["alpha"], o["alpha"])
        self.assertEqual(o3["R"], o["R"])


def shuffle_packing_file(path, seed):
    """Rewrites a packing cache file (twin_dem_pack.c's cache_write) with its particles in a
    random order and its contacts shuffled, every other pair given as (j, i) with its
    tangential force (the force on j) negated: the same packing, in another order."""
    with open(path, "rb") as f:
        raw = f.read()
    klen = int(np.frombuffer(raw, "<u4", 1, 8)[0])
    at = 12 + klen
    n, nc = (int(v) for v in np.frombuffer(raw, "<i4", 2, at))
    head = raw[:at + 8 + 32]
    at += 8 + 32
    r = np.frombuffer(raw, "<f8", n, at).copy()
    x = np.frombuffer(raw, "<f8", 3 * n, at + 8 * n).reshape(n, 3).copy()
    ctype = np.dtype([("i", "<i4"), ("j", "<i4"), ("fn", "<f8"), ("gap", "<f8"),
                      ("ft", "<f8", 3)])
    c = np.frombuffer(raw, ctype, nc, at + 32 * n).copy()
    rng = np.random.default_rng(seed)
    perm = rng.permutation(n)          # new particle q is old perm[q]
    inv = np.empty(n, int)
    inv[perm] = np.arange(n)
    c = c[rng.permutation(nc)]
    c["i"] = inv[c["i"]]
    pair = c["j"] >= 0
    c["j"][pair] = inv[c["j"][pair]]
    flip = pair & (np.arange(nc) % 2 == 1)
    c["i"][flip], c["j"][flip] = c["j"][flip].copy(), c["i"][flip].copy()
    c["ft"][flip] = -c["ft"][flip]
    with open(path, "wb") as f:
        f.write(head + r[perm].tobytes() + x[perm].tobytes() + c.tobytes())


class DemSolveConvergence(TempDirTest):
    """The DEM composite's coupled solve says how far each mechanics step got: the count of
    steps, those left above the unbalanced-force ratio, the worst ratio and where, in
    `tcrig twin --json`, its text and the session's /twin attributes (docs/twin-dem.md)."""
    ALONGSIDE = "twin"
    COARSE = ["--size-cut", "13.2", "--final", "0"]

    @classmethod
    def setUpClass(cls):
        cls.cache = tempfile.mkdtemp(prefix="tcrig-dem-cache-")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.cache, ignore_errors=True)

    def twin(self, *args):
        return run(["twin", "--rig", self.rig, "--cache", self.cache, "--gravel", "dem"] +
                   self.COARSE + list(args), check=0)

    def test_a_step_that_cannot_converge_is_reported(self):
        self.edit("twin.conf", "dem_tolerance = 1.0e-5;", "dem_tolerance = 1.0e-9;")
        self.edit("twin.conf", "dem_max_iterations = 40;", "dem_max_iterations = 2;")
        s = json.loads(self.twin("--json").stdout)["solve"]
        self.assertEqual(s["ratio"], "mean unbalanced force / mean contact force")
        self.assertEqual(s["tolerance"], 1e-9)
        self.assertEqual(s["max_iterations"], 2)
        self.assertGreater(s["steps"], 5)
        # every step stopped at its two iterations, far above 10⁻⁹: each is counted
        self.assertEqual(s["unconverged"], s["steps"])
        self.assertEqual(s["mean_iterations"], 2.0)
        self.assertGreater(s["worst_ratio"], 1e-6)
        self.assertGreaterEqual(s["worst_step"], 0)
        self.assertLess(s["worst_step"], s["steps"])
        self.assertTrue(0 <= s["worst_t_s"] <= 7 * 3600, s)
        text = self.twin().stdout
        self.assertIn("DEM solve: %d mechanics steps, 2.0 iterations a step on average (at "
                      "most 2); %d steps ended above the unbalanced-force ratio 1e-09"
                      % (s["steps"], s["steps"]), text)
        self.assertIn("at t = %.0f s (step %d)" % (s["worst_t_s"], s["worst_step"]), text)

    def test_a_loose_tolerance_counts_no_step_unconverged(self):
        self.edit("twin.conf", "dem_tolerance = 1.0e-5;", "dem_tolerance = 0.5;")
        s = json.loads(self.twin("--json").stdout)["solve"]
        self.assertGreater(s["steps"], 5)
        self.assertEqual(s["unconverged"], 0)
        self.assertLess(s["worst_ratio"], 0.5)
        # one update at least, and no more at a ratio met at once
        self.assertEqual(s["mean_iterations"], 1.0)

    def test_the_mould_holding_the_layer_restrains_the_beam_and_the_solve_converges(self):
        # the calibrated DEM on its frictional mould: the beam drags the layer off its walls
        free = json.loads(self.twin("--json").stdout)
        self.edit("twin.conf", 'dem_walls = "friction";', 'dem_walls = "held";')
        held = json.loads(self.twin("--json").stdout)
        # held as the continuum gravel's walls hold it, the layer restrains the beam (0.024
        # on this coarse packing against 0.0005) and its solve meets the tolerance where
        # the frictional mould's leaves most steps above it
        self.assertLess(abs(free["R"]), 0.005, free)
        self.assertGreater(held["R"], 0.015, held)
        self.assertGreater(free["solve"]["unconverged"], free["solve"]["steps"] // 2, free)
        self.assertLessEqual(held["solve"]["unconverged"], 3, held)
        # the free beams do not touch the mould
        self.assertEqual(held["alpha"]["free-1/5"], free["alpha"]["free-1/5"])
        self.edit("twin.conf", 'dem_walls = "held";', 'dem_walls = "glued";')
        p = run(["twin", "--rig", self.rig, "--cache", self.cache, "--gravel", "dem"] +
                self.COARSE, check=2)
        self.assertIn('twin.mould.dem_walls: expected one of "friction", "floor", "held", '
                      'got "glued"', p.stderr)

    def test_on_the_held_mould_the_steps_in_which_bonds_break_converge(self):
        # to -20 °C the curling beam breaks contact bonds under its ends (13 of 868 on
        # this coarse packing); each break restarts the step's iteration on a matrix made
        # again for the contacts' states, and with updates enough every step meets 10⁻⁵
        self.edit("twin.conf", 'dem_walls = "friction";', 'dem_walls = "held";')
        args = ["twin", "--rig", self.rig, "--cache", self.cache, "--gravel", "dem",
                "--size-cut", "13.2", "--final", "-20", "--json"]
        self.edit("twin.conf", "dem_max_iterations = 40;", "dem_max_iterations = 20;")
        short = json.loads(run(args).stdout)
        self.edit("twin.conf", "dem_max_iterations = 20;", "dem_max_iterations = 200;")
        full = json.loads(run(args).stdout)
        self.assertGreater(full["gravel_bonds"]["broken"], 5, full)
        self.assertEqual(full["solve"]["unconverged"], 0, full)
        self.assertLess(full["solve"]["worst_ratio"], 1e-5, full)
        # 20 updates are too few for a step of breaks (12 of 36 above the tolerance here)
        self.assertGreater(short["solve"]["unconverged"], 3, short)
        self.assertGreater(full["R"], 0.01, full)

    def test_the_gravel_s_contact_bonds_are_counted(self):
        self.set_dem(bond_tensile_kPa=1.0, bond_shear_kPa=1.0)
        b = json.loads(self.twin("--json").stdout)["gravel_bonds"]
        # every pair touching in the packing at rest is bonded; 1 kPa over π r̄² is about
        # the contact forces' own size, so some break as the beam contracts
        self.assertGreater(b["made"], 500)
        self.assertGreater(b["broken"], 0)
        self.assertEqual(b["intact"] + b["broken"], b["made"])
        self.assertIn("DEM: %d gravel contact bonds, %d intact, %d broken"
                      % (b["made"], b["intact"], b["broken"]), self.twin().stdout)

    def test_the_session_s_twin_group_carries_the_solve(self):
        self.edit("twin.conf", "size_cut_mm = 9.5;", "size_cut_mm = 13.2;")
        self.edit("twin.conf", "dem_max_iterations = 40;", "dem_max_iterations = 3;")
        self.set_dem(bond_tensile_kPa=100.0, bond_shear_kPa=100.0)
        out = self.path("s.h5")
        p = run(["run", "--sim", "--speed", "max", "--final", "0", "-o", out, "-c", self.rig],
                check=0, timeout=300, env={"TCRIG_CACHE": self.cache})
        with h5py.File(out, "r") as f:
            a = dict(f["twin"].attrs)
        self.assertEqual(a["solve_tolerance"], 1e-5)
        self.assertEqual(a["solve_max_iterations"], 3)
        self.assertGreater(a["solve_steps"], 5)
        self.assertGreater(a["solve_unconverged_steps"], 0)
        self.assertLessEqual(a["solve_unconverged_steps"], a["solve_steps"])
        self.assertGreater(a["solve_worst_ratio"], 1e-5)
        self.assertLessEqual(a["solve_mean_iterations"], 3.0)
        self.assertTrue(0 <= a["solve_worst_ratio_t_s"] <= 7 * 3600 + 1, a)
        self.assertIn("above the unbalanced-force ratio 1e-05; worst", p.stderr)
        self.assertGreater(a["gravel_bonds"], 500)
        self.assertTrue(0 <= a["gravel_bonds_broken"] <= a["gravel_bonds"], a)
