"""Shared helpers for tcrig's integration tests: where the binary and the shipped configuration
are, running commands, and making modified copies of the configuration."""
import os
import re
import shutil
import subprocess
import tempfile
import unittest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
TCRIG = os.environ.get("TCRIG", os.path.join(ROOT, "build", "tcrig"))
TCRIG_SAN = os.environ.get("TCRIG_SAN", os.path.join(ROOT, "build", "tcrig-san"))
CONFIG = os.path.join(ROOT, "config")
LSAN_SUPP = os.path.join(os.path.dirname(os.path.abspath(__file__)), "lsan-hdf5.supp")
ARTIFACTS = os.environ.get("TCRIG_ARTIFACTS", os.path.join(ROOT, "build", "test-artifacts"))


def run(args, timeout=600, check=None, env=None, binary=None):
    """Runs tcrig with args; returns the CompletedProcess (text mode)."""
    e = dict(os.environ)
    if env:
        e.update(env)
    if binary == TCRIG_SAN:
        # a known leak of HDF5's on a damaged file, and only that (lsan-hdf5.supp says why)
        e.setdefault("LSAN_OPTIONS", "suppressions=%s:fast_unwind_on_malloc=0" % LSAN_SUPP)
    p = subprocess.run([binary or TCRIG] + list(args), capture_output=True, text=True,
                       timeout=timeout, env=e)
    if check is not None and p.returncode != check:
        raise AssertionError("tcrig %s: exit %d, expected %d\nstdout:\n%s\nstderr:\n%s" %
                             (" ".join(args), p.returncode, check, p.stdout, p.stderr))
    return p


class TempDirTest(unittest.TestCase):
    """A test case with a fresh temporary folder and a copy of config/ in it."""

    # The simulated gauges' truth model in the copied rig.conf: the shipped default is the
    # FDM-DEM twin; tests that are not about the twin use the fast 1-D "simple" model.
    TRUTH = "simple"
    # The twin alongside (rig.twin.model): the shipped default is the twin itself; tests run
    # the 1-D predictor unless they are about the twin alongside.
    ALONGSIDE = "simple"

    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="tcrig-test-")
        self.cfgdir = os.path.join(self.tmp, "config")
        shutil.copytree(CONFIG, self.cfgdir)
        self.rig = os.path.join(self.cfgdir, "rig.conf")
        if self.TRUTH != "twin":
            self.edit("rig.conf", 'truth = "twin";', 'truth = "%s";' % self.TRUTH)
        if self.ALONGSIDE != "twin":
            self.edit("rig.conf", 'model = "twin";', 'model = "%s";' % self.ALONGSIDE)

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def path(self, name):
        return os.path.join(self.tmp, name)

    def edit(self, rel, old, new, count=1):
        """Replaces old by new in the copied config file rel (must be present)."""
        p = os.path.join(self.cfgdir, rel)
        with open(p, encoding="utf-8") as f:
            text = f.read()
        if old not in text:
            raise AssertionError("%r not in %s" % (old, rel))
        with open(p, "w", encoding="utf-8") as f:
            f.write(text.replace(old, new, count))
        return p

    def set_dem(self, **values):
        """twin.conf's DEM micro-parameters as given (dem block keys, e.g. bond_shear_kPa=1.0),
        whatever the shipped file says, with its dem calibrated block emptied: the test's
        DEM is the one it names, not the shipped calibration."""
        p = os.path.join(self.cfgdir, "twin.conf")
        with open(p, encoding="utf-8") as f:
            text = f.read()
        text, n = re.subn(r"(# --- dem calibrated \(written by[^\n]*\n).*?(\s*# --- end dem "
                          r"calibrated ---)", r"\1\2", text, flags=re.S)
        if n != 1:
            raise AssertionError("no dem calibrated block in twin.conf")
        for key, value in values.items():
            text, n = re.subn(r"(\n\s*%s = )[^;]*;" % re.escape(key), r"\g<1>%s;" % value,
                              text, count=1)
            if n != 1:
                raise AssertionError("%s not in twin.conf" % key)
        with open(p, "w", encoding="utf-8") as f:
            f.write(text)
        return p

    def line_of(self, rel, needle):
        """1-based line number of the first line of config file rel containing needle."""
        with open(os.path.join(self.cfgdir, rel), encoding="utf-8") as f:
            for i, line in enumerate(f, 1):
                if needle in line:
                    return i
        raise AssertionError("%r not in %s" % (needle, rel))


def artifact(name):
    os.makedirs(ARTIFACTS, exist_ok=True)
    return os.path.join(ARTIFACTS, name)
