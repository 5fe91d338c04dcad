"""The DEM gravel's packing as the layer was built (docs/twin-dem.md, "The packing"): the
shipped layer's porosity in its interior is the lab's 0.24 ± 0.01 once the fines phase fills
the skeleton's voids, the figures `tcrig twin --json` gives are those of the cached packing
read back (its spheres' volume in the interior, its closed contacts), and a packing parameter
makes another cache file."""
import json
import math
import os
import re
import shutil
import tempfile
import unittest

import h5py
import numpy as np
from scipy.spatial import cKDTree

from tcrig_test import CONFIG, TempDirTest, run

CTYPE = np.dtype([("i", "<i4"), ("j", "<i4"), ("fn", "<f8"), ("gap", "<f8"), ("ft", "<f8", 3)])


def read_packing(path):
    """A packing cache file (twin_dem_pack.c's cache_write): mould L, W, top H, radii,
    centres, contacts."""
    with open(path, "rb") as f:
        raw = f.read()
    assert raw[:8] == b"TCRIGPK3", raw[:8]
    klen = int(np.frombuffer(raw, "<u4", 1, 8)[0])
    at = 12 + klen
    n, nc = (int(v) for v in np.frombuffer(raw, "<i4", 2, at))
    L, W, H, _ = np.frombuffer(raw, "<f8", 4, at + 8)
    at += 8 + 32
    r = np.frombuffer(raw, "<f8", n, at)
    x = np.frombuffer(raw, "<f8", 3 * n, at + 8 * n).reshape(n, 3)
    c = np.frombuffer(raw, CTYPE, nc, at + 32 * n)
    return L, W, H, r, x, c


def solid_fraction(x, r, lo, hi, points, seed):
    """The fraction of random points in the box lo..hi that fall in a sphere (Monte Carlo)."""
    rng = np.random.default_rng(seed)
    p = lo + (hi - lo) * rng.random((points, 3))
    tree = cKDTree(x)
    inside = np.zeros(points, bool)
    for k, near in enumerate(tree.query_ball_point(p, r.max())):
        if near:
            d = np.linalg.norm(x[near] - p[k], axis=1)
            inside[k] = np.any(d < r[near])
    return inside.mean()


def passing(d_mm):
    """The shipped gradation's fraction passing d (log-linear between its sieves)."""
    sieves = [26.5, 19.0, 13.2, 9.5, 4.75, 2.36, 1.18, 0.6, 0.075]
    pct = [100, 86, 73, 62, 45, 31, 22, 15, 5]
    for k in range(len(sieves) - 1):
        if sieves[k + 1] <= d_mm <= sieves[k]:
            f = math.log(d_mm / sieves[k + 1]) / math.log(sieves[k] / sieves[k + 1])
            return (pct[k + 1] + f * (pct[k] - pct[k + 1])) / 100
    raise ValueError(d_mm)


class ShippedPacking(unittest.TestCase):
    """One run of the shipped DEM twin (9.5 mm cut) from an empty cache."""

    @classmethod
    def setUpClass(cls):
        cls.cache = tempfile.mkdtemp(prefix="tcrig-pack-")
        args = ["twin", "--rig", os.path.join(CONFIG, "rig.conf"), "--cache", cls.cache,
                "--gravel", "dem", "--final", "0"]
        cls.o = json.loads(run(args + ["--json"], check=0).stdout)
        cls.text = run(args, check=0).stdout
        files = os.listdir(cls.cache)
        assert len(files) == 1, files
        cls.file = os.path.join(cls.cache, files[0])

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.cache, ignore_errors=True)

    def test_the_layer_is_at_the_lab_s_porosity_in_its_interior(self):
        pk = self.o["packing"]
        self.assertAlmostEqual(pk["porosity_interior"], 0.24, delta=0.01, msg=pk)
        # the fines below 0.425 mm (their mass fraction from the gradation) fill the voids
        self.assertEqual(pk["fines_mm"], 0.425)
        self.assertAlmostEqual(pk["fines_fraction"], passing(0.425), delta=1e-6)
        for where in ("interior", "whole"):
            n_s = pk["skeleton_porosity_" + where]
            self.assertAlmostEqual(pk["porosity_" + where],
                                   1 - (1 - n_s) / (1 - pk["fines_fraction"]), delta=1e-6)
        # the walls loosen the packing: the whole mould is looser than its interior
        self.assertGreater(pk["skeleton_porosity_whole"], pk["skeleton_porosity_interior"] + 0.03)
        self.assertIn("DEM packing: porosity %.3f in the interior (%.3f in the whole mould)"
                      % (pk["porosity_interior"], pk["porosity_whole"]), self.text)
        self.assertIn("coordination %.2f, %.2f without its %d rattlers"
                      % (pk["coordination"], pk["coordination_mechanical"], pk["rattlers"]),
                      self.text)
        self.assertIn("porosity %.3f)" % pk["porosity_interior"], self.text.splitlines()[0])

    def test_the_porosity_is_the_cached_spheres_volume_in_the_interior(self):
        """Random points in the interior (one mean diameter in from the walls and the top)
        and in the whole mould, in a sphere of the cache file or not."""
        pk = self.o["packing"]
        L, W, H, r, x, _ = read_packing(self.file)
        self.assertEqual(len(r), self.o["particles"])
        band = 2 * r.mean()
        self.assertAlmostEqual(pk["wall_band_mm"], band * 1e3, delta=1e-6)
        lo, hi = np.array([band] * 3), np.array([L - band, W - band, H - band])
        n_in = 1 - solid_fraction(x, r, lo, hi, 400000, 1)
        n_all = 1 - solid_fraction(x, r, np.zeros(3), np.array([L, W, H]), 400000, 2)
        # 400 000 points: a standard error of 0.0008
        self.assertAlmostEqual(pk["skeleton_porosity_interior"], n_in, delta=0.004)
        self.assertAlmostEqual(pk["skeleton_porosity_whole"], n_all, delta=0.004)

    def test_the_coordination_counts_the_cached_closed_contacts(self):
        pk = self.o["packing"]
        _, _, _, r, _, c = read_packing(self.file)
        n = len(r)
        closed = c[c["gap"] < 0]
        cnt = np.bincount(closed["i"], minlength=n)
        pairs = closed[closed["j"] >= 0]
        cnt += np.bincount(pairs["j"], minlength=n)
        self.assertAlmostEqual(pk["coordination"], cnt.sum() / n, delta=1e-6)
        self.assertEqual(pk["rattlers"], int(np.sum(cnt < 2)))
        keep = cnt >= 2
        walls = closed[(closed["j"] < 0) & keep[closed["i"]]]
        both = pairs[keep[pairs["i"]] & keep[pairs["j"]]]
        self.assertAlmostEqual(pk["coordination_mechanical"],
                               (len(walls) + 2 * len(both)) / keep.sum(), delta=1e-6)
        # a compacted frictional packing: above the frictional rigidity threshold of 4
        self.assertGreater(pk["coordination_mechanical"], 4.0)


class PackingCache(TempDirTest):
    COARSE = ["--size-cut", "13.2", "--final", "0", "--json"]

    def twin(self, cache):
        return run(["twin", "--rig", self.rig, "--cache", cache, "--gravel", "dem"] +
                   self.COARSE, check=0)

    def test_a_packing_parameter_makes_another_cache_file(self):
        """The fines size and the damping the packing is cycled with shape it: each change
        is another file; the same parameters again read the file made before."""
        cache = self.path("cache")
        first = self.twin(cache)
        self.assertIn("making the gravel packing", first.stderr)
        files = set(os.listdir(cache))
        self.assertEqual(len(files), 1)
        again = self.twin(cache)
        self.assertNotIn("making the gravel packing", again.stderr)
        self.assertEqual(json.loads(again.stdout)["packing"], json.loads(first.stdout)["packing"])
        self.edit("twin.conf", "fines_mm = 0.425;", "fines_mm = 0.6;")
        p = self.twin(cache)
        self.assertIn("fines below 0.6 mm: 15 % of the mass", p.stderr)
        self.assertAlmostEqual(json.loads(p.stdout)["packing"]["fines_fraction"], 0.15,
                               delta=1e-12)
        files2 = set(os.listdir(cache))
        self.assertEqual(len(files2), 2)
        self.edit("twin.conf", "damping = 0.7;", "damping = 0.6;")
        self.assertIn("making the gravel packing", self.twin(cache).stderr)
        self.assertEqual(len(set(os.listdir(cache))), 3)
        for f in os.listdir(cache):
            self.assertRegex(f, r"^packing-[0-9a-f]{16}\.bin$")

    def test_a_fines_size_out_of_range_is_refused(self):
        self.edit("twin.conf", "fines_mm = 0.425;", "fines_mm = -1;")
        p = run(["twin", "--rig", self.rig, "--gravel", "dem"] + self.COARSE, check=2)
        self.assertTrue(re.search(r"fines_mm", p.stderr), p.stderr)


class SessionPacking(TempDirTest):
    """A session with the DEM twin alongside records its packing's figures in /twin."""
    ALONGSIDE = "twin"

    def test_the_session_s_twin_group_carries_the_packing(self):
        self.edit("twin.conf", "size_cut_mm = 9.5;", "size_cut_mm = 13.2;")
        self.edit("twin.conf", "dem_max_iterations = 40;", "dem_max_iterations = 3;")
        cache, out = self.path("cache"), self.path("s.h5")
        run(["run", "--sim", "--speed", "max", "--final", "0", "-o", out, "-c", self.rig],
            check=0, timeout=300, env={"TCRIG_CACHE": cache})
        pk = json.loads(run(["twin", "--rig", self.rig, "--cache", cache, "--final", "0",
                             "--json"], check=0).stdout)["packing"]
        with h5py.File(out, "r") as f:
            a = dict(f["twin"].attrs)
        for attr, key in (("packing_porosity_interior", "porosity_interior"),
                          ("packing_skeleton_porosity_interior", "skeleton_porosity_interior"),
                          ("packing_coordination", "coordination"),
                          ("packing_coordination_mechanical", "coordination_mechanical")):
            self.assertAlmostEqual(a[attr], pk[key], delta=1e-6, msg=attr)
        self.assertTrue(0.1 < a["packing_porosity_interior"] < 0.4, a)


if __name__ == "__main__":
    unittest.main()
