"""Runs the integration test modules (tests/integration/test_*.py) on several worker processes
at once, one module per process, the longest first, and prints each module's whole verbose
output as it ends. Exits 1 if any module failed, with their names on the last line.

    /usr/bin/python3 tests/integration/run_parallel.py [-j N] [module ...]

Why: the modules are independent (each test works in its own temporary folder, servers listen
on port 0, the packing cache is written by rename), and most of their time is one tcrig process
on one core; on the 2-core machine two at a time took the suite from 11-12 minutes to 350 s.
Every module found is run: LONGEST only orders them (measured wall times; a module not in it
runs after those that are)."""
import argparse
import glob
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))

# seconds each took on the 2-core machine, two at a time: the order to start them in
LONGEST = {
    "test_diagnose": 223, "test_twin": 220, "test_monitor": 96, "test_regress": 57,
    "test_adding_an_effect": 33, "test_spine": 32, "test_chamber": 30, "test_can": 29,
    "test_soak_short": 35, "test_survive_clients": 35, "test_readme_walkthrough": 17,
    "test_watch": 15, "test_inputs_honest": 27, "test_twin_inputs": 24, "test_data_safety": 12,
    "test_config_errors": 1, "test_twin_dem_effects": 75, "test_liggghts_crosscheck": 30,
    "test_interlayer_patch": 80, "test_twin_dem_pack": 160,
    "test_twin_calibrate_dem": 60, "test_diagnose_independent": 105,
}


def modules(names):
    """The modules to run, longest first; every name must be a test module here."""
    found = sorted(os.path.splitext(os.path.basename(p))[0]
                   for p in glob.glob(os.path.join(HERE, "test_*.py")))
    if names:
        unknown = [n for n in names if n not in found]
        if unknown:
            sys.exit("run_parallel.py: no test module %s in %s" % (", ".join(unknown), HERE))
        found = names
    return sorted(found, key=lambda m: -LONGEST.get(m, 0))


def start(module):
    """Starts one module under unittest, its output (stdout and stderr) to a temporary file
    (a pipe read only at the end would fill and stop a module that prints much)."""
    cmd = [sys.executable, "-m", "unittest", "-v", module]
    log = tempfile.TemporaryFile()
    p = subprocess.Popen(cmd, cwd=HERE, stdout=log, stderr=subprocess.STDOUT)
    return p, log, time.monotonic()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-j", type=int, default=os.cpu_count() or 1, help="modules at once")
    ap.add_argument("module", nargs="*", help="run only these (default: every test_*.py)")
    a = ap.parse_args()
    todo = modules(a.module)
    running, failed, t0 = {}, [], time.monotonic()
    try:
        return run_all(todo, a.j, running, failed, t0)
    finally:
        for p, log, _ in running.values():  # interrupted: no module left running on its own
            p.kill()
            log.close()


def run_all(todo, jobs, running, failed, t0):
    """Keeps up to jobs modules running until every one has ended; returns the exit status."""
    while todo or running:
        while todo and len(running) < max(1, jobs):
            m = todo.pop(0)
            running[m] = start(m)
        # the first to end is reported first
        time.sleep(0.2)
        for m, (p, log, t) in list(running.items()):
            if p.poll() is None:
                continue
            log.seek(0)
            out = log.read().decode("utf-8", "replace")
            log.close()
            del running[m]
            status = "ok" if p.returncode == 0 else "FAILED (exit %d)" % p.returncode
            if p.returncode != 0:
                failed.append(m)
            sys.stdout.write("==== %s: %s in %.0f s\n%s\n" % (m, status, time.monotonic() - t, out))
            sys.stdout.flush()
    print("==== integration: %d module(s) failed: %s (%.0f s in all)"
          % (len(failed), " ".join(failed), time.monotonic() - t0) if failed else
          "==== integration: every module passed (%.0f s in all)" % (time.monotonic() - t0))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
