"""Adding an effect is adding a file (docs/adding-an-effect.md): in a copy of this tree, the
the page's example twin/effects/hardening.c is written, nothing else is edited, and after `make`
the effect is in `tcrig twin --effects-list`, in --effects and in a twin.conf, among the
diagnosis's candidates and in the report's chart; a session with it hidden has it named and,
enabled, fitted to the truth with the error down to the noise; the build without the file names
nothing that explains the session and says the physics is outside the library."""
import json
import os
import re
import shutil
import subprocess
import tempfile
import unittest

from tcrig_test import ROOT, TCRIG
from test_diagnose import quick_twin, with_effects

README = os.path.join(ROOT, "docs", "adding-an-effect.md")


def example_effect():
    with open(README, encoding="utf-8") as f:
        text = f.read()
    m = re.search(r"<!-- effect-example:begin -->\n```c\n(.*?)```\n<!-- effect-example:end -->",
                  text, re.S)
    assert m, "README has no example effect"
    return m.group(1)


class AddingAnEffect(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="tcrig-effect-")
        self.tree = os.path.join(self.tmp, "tree")
        files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                               check=True).stdout.split()
        self.files = []
        for rel in files:
            src = os.path.join(ROOT, rel)
            if not os.path.isfile(src):
                continue
            self.files.append(rel)
            dst = os.path.join(self.tree, rel)
            os.makedirs(os.path.dirname(dst), exist_ok=True)
            shutil.copy2(src, dst)
        # the release objects of this tree, so that make compiles only what the new file
        # changes (their times are kept: the copies of the sources are not newer)
        for sub in ("build/rel", "build/gen"):
            if os.path.isdir(os.path.join(ROOT, sub)):
                shutil.copytree(os.path.join(ROOT, sub), os.path.join(self.tree, sub),
                                symlinks=True)

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def tcrig(self, binary, *args, cwd=None):
        p = subprocess.run([binary] + list(args), capture_output=True, text=True, timeout=600,
                           cwd=cwd or self.tmp)
        self.assertEqual(p.returncode, 0, "%s %s\n%s" % (binary, " ".join(args), p.stderr))
        return p.stdout

    def test_a_new_effect_file_is_everywhere_after_make(self):
        path = os.path.join(self.tree, "twin", "effects", "hardening.c")
        with open(path, "w", encoding="utf-8") as f:
            f.write(example_effect())
        p = subprocess.run(["make", "-j2", "build/tcrig"], cwd=self.tree, capture_output=True,
                           text=True, timeout=900)
        self.assertEqual(p.returncode, 0, p.stdout[-3000:] + p.stderr[-3000:])
        new = os.path.join(self.tree, "build", "tcrig")
        # 1. listed, with its parameters
        listing = self.tcrig(new, "twin", "--effects-list")
        self.assertRegex(listing, r"(?m)^hardening\s+physical hardening")
        self.assertRegex(listing, r"A_ue\s+default 10\s+in \[0, 200\] µε")
        # 2. in a twin.conf, and in --effects of tcrig twin
        with open(os.path.join(ROOT, "config", "twin.conf"), encoding="utf-8") as f:
            quick = quick_twin(f.read())
        qpath = os.path.join(self.tmp, "quick.conf")
        with open(qpath, "w", encoding="utf-8") as f:
            f.write(quick)
        hidden = {"hardening": {"A_ue": 15.0, "tau_s": 1800.0, "Th_C": -15.0}}
        tpath = os.path.join(self.tmp, "truth.conf")
        with open(tpath, "w", encoding="utf-8") as f:
            f.write(with_effects(quick, ["alpha_T", "hardening"], hidden))
        rig = os.path.join(ROOT, "config", "rig.conf")
        o = json.loads(self.tcrig(new, "twin", "-c", tpath, "--rig", rig, "--json"))
        self.assertEqual(o["effects"], ["alpha_T", "hardening"])
        o2 = json.loads(self.tcrig(new, "twin", "-c", qpath, "--rig", rig, "--json",
                                   "--effects", "alpha_T,hardening"))
        self.assertEqual(o2["effects"], ["alpha_T", "hardening"])
        self.assertLess(o2["alpha"]["free-1/5"], o["alpha"]["free-1/5"] + 1e-9)
        # 3. a session with it hidden: named by the new build, fitted, explained
        h5 = os.path.join(self.tmp, "hard.h5")
        self.tcrig(new, "run", "--sim", "--speed", "max", "--truth", tpath, "--no-twin",
                   "--quiet", "-o", h5, "-c", rig)
        d = json.loads(self.tcrig(new, "diagnose", h5, "-c", qpath, "--json", "--quiet"))
        self.assertEqual(d["candidates"][0]["effect"], "hardening")
        self.assertEqual(d["missing"][:1], ["hardening"])
        rep = os.path.join(self.tmp, "hard.html")
        d2 = json.loads(self.tcrig(new, "diagnose", h5, "-c", qpath, "--json", "--quiet",
                                   "--effects", "hardening", "--report", rep))
        fit = d2["twin"]["calibrated"]["hardening"]
        self.assertLess(abs(fit["A_ue"] - 15.0), 3.0)
        self.assertLess(abs(fit["tau_s"] - 1800.0), 360.0)
        self.assertLessEqual(d2["rmse_ue"], 1.5 * d2["noise_ue"])
        with open(rep, encoding="utf-8") as f:
            html = f.read()
        self.assertTrue("effects alpha_T,hardening" in html, "the report names the twin's effects")
        rep1 = os.path.join(self.tmp, "hard1.html")
        os.remove(h5 + ".diagnosis.json")
        self.tcrig(new, "diagnose", h5, "-c", qpath, "--quiet", "--report", rep1)
        with open(rep1, encoding="utf-8") as f:
            self.assertTrue('data-effect="hardening" data-rank="1"' in f.read(),
                            "hardening first in the report's chart of candidates")
        # 4. this tree's build, without the file, has nothing that explains it
        os.remove(h5 + ".diagnosis.json")
        d0 = json.loads(self.tcrig(TCRIG, "diagnose", h5, "-c", qpath, "--json", "--quiet"))
        self.assertNotIn("hardening", [c["effect"] for c in d0["candidates"]])
        self.assertTrue(d0["outside_library"])
        self.assertEqual(d0["signatures"]["shapes"][0]["shape"], "hold_growth")
        # nothing else was edited: every file of the tree is as it is here
        for rel in self.files:
            with open(os.path.join(ROOT, rel), "rb") as a, \
                    open(os.path.join(self.tree, rel), "rb") as b:
                self.assertEqual(a.read(), b.read(), rel)


if __name__ == "__main__":
    unittest.main()
