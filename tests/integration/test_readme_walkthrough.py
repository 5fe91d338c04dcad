"""The diagnosis walk-through of docs/diagnose.md, run as a test: every command of the block between
<!-- walkthrough:begin --> and <!-- walkthrough:end --> is run in order in a fresh folder (with
config/ and build/tcrig of this tree), and the lines that carry the result — the α summary's R,
the strain RMSE, the first candidate, what is missing, the history's RMSE — must match the page
(numbers within 3 %, so the text cannot drift from what the program does)."""
import os
import re
import subprocess
import tempfile
import shutil
import unittest

from tcrig_test import ROOT, TCRIG

README = os.path.join(ROOT, "docs", "diagnose.md")
KEY = re.compile(r"^(\s+R\s|\s+strain RMSE|\s+1\s+\w|missing:|\s+enable it:|\s+\d+\s+\d{4}-\d\d-\d\dT)")
NUM = re.compile(r"-?\d+(?:\.\d+)?(?:e-?\d+)?")


def walkthrough():
    """[(command, [expected output lines])] from the README block."""
    with open(README, encoding="utf-8") as f:
        text = f.read()
    m = re.search(r"<!-- walkthrough:begin -->\n```\n(.*?)```\n<!-- walkthrough:end -->", text,
                  re.S)
    assert m, "README has no walk-through block"
    steps = []
    for line in m.group(1).splitlines():
        if line.startswith("$ "):
            steps.append((line[2:], []))
        else:
            steps[-1][1].append(line)
    return steps


STAMP = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ")


def same_numbers(expected, actual):
    """The words equal and the numbers within 3 % (0.02 absolute for small ones); the
    history's timestamps are the run's own."""
    expected, actual = STAMP.sub("T", expected), STAMP.sub("T", actual)
    if NUM.sub("#", expected).split() != NUM.sub("#", actual).split():
        return False
    for a, b in zip(NUM.findall(expected), NUM.findall(actual)):
        a, b = float(a), float(b)
        if abs(a - b) > max(0.03 * abs(a), 0.02):
            return False
    return True


class Walkthrough(unittest.TestCase):
    def test_the_readme_walkthrough_runs_and_says_what_the_readme_says(self):
        tmp = tempfile.mkdtemp(prefix="tcrig-walk-")
        try:
            os.symlink(os.path.join(ROOT, "config"), os.path.join(tmp, "config"))
            os.mkdir(os.path.join(tmp, "build"))
            os.symlink(TCRIG, os.path.join(tmp, "build", "tcrig"))
            steps = walkthrough()
            self.assertGreaterEqual(len(steps), 5)
            checked = 0
            for cmd, expected in steps:
                p = subprocess.run(cmd, shell=True, cwd=tmp, capture_output=True, text=True,
                                   timeout=600)
                self.assertEqual(p.returncode, 0, "%s\n%s" % (cmd, p.stderr))
                actual = (p.stdout + p.stderr).splitlines()
                for line in expected:
                    if not KEY.match(line):
                        continue
                    ok = any(same_numbers(line, a) for a in actual)
                    self.assertTrue(ok, "README says\n  %s\nafter `%s`, the program said:\n%s" %
                                    (line, cmd, "\n".join(actual)))
                    checked += 1
            self.assertGreaterEqual(checked, 10)
            self.assertTrue(os.path.getsize(os.path.join(tmp, "walk.html")) > 10000)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    unittest.main()
