"""The twin alongside's air input, watched as the gauges are: when its air source is lost (T-air
open, the chamber's controller silent, both) the run says so in an event naming the source and
why, the twin falls back along its chain (docs/twin-alongside.md), its predictions are marked
degraded in /twin/input and shown so by the monitor and the report, no deviation flag comes
from them, and the twin goes back to its own source when that reads again."""
import json
import os
import re
import signal
import subprocess
import time
import urllib.request

import h5py
import numpy as np

from tcrig_test import TCRIG, TempDirTest, run
from test_chamber import ChamberConfig
from test_monitor import MonitorCase

# 900 s hold at 10 °C, -10 °C/h to 0 °C (1 h), 900 s hold: 5400 s
SHORT = """program = { name = "short"; initial_C = 10.0; initial_hold_h = 0.25;
  ramp_C_per_h = -10.0; final_C = 0.0; final_hold_h = 0.25; };
"""
TRUTH_LINE = '    truth = "simple";'
# the loss: 900 s during the ramp
LOST_FROM, LOST_TO = 1500.0, 2400.0
TAIR_OPEN = ('\n    faults = ( { channel = "T-air"; kind = "open"; start_s = %.1f; '
             'duration_s = %.1f; } );' % (LOST_FROM, LOST_TO - LOST_FROM))
CHAMBER_SILENT = '\n    faults = { silent = [%.1f, %.1f]; };' % (LOST_FROM, LOST_TO)


def events(path):
    with h5py.File(path, "r") as f:
        return [(float(e["time"]), e["kind"].decode(), e["channel"].decode(),
                 e["text"].decode()) for e in f["/events"][:]]


def twin_input(path):
    with h5py.File(path, "r") as f:
        return f["/twin/time"][:], f["/twin/input"][:], f["/acq/time"][:]


class TwinInputs(TempDirTest):
    def setUp(self):
        super().setUp()
        with open(os.path.join(self.cfgdir, "program", "short.conf"), "w") as f:
            f.write(SHORT)
        self.edit("rig.conf", 'program = "final-m20"', 'program = "short"')

    def run_sim(self, out):
        return run(["run", "-c", self.rig, "--sim", "--speed", "max", "--quiet", "-o", out],
                   check=0)

    def input_events(self, ev):
        return [e for e in ev if e[3].startswith("twin input")]

    def assert_degraded_window(self, out, level, start, end):
        """/twin/input is `level` from within 10 s after start to within 10 s after end, 0
        elsewhere; one row per scan."""
        t, q, acq_t = twin_input(out)
        np.testing.assert_array_equal(t, acq_t)
        bad = t[q != 0]
        self.assertGreater(len(bad), 0, "no prediction marked degraded")
        self.assertEqual(set(q[q != 0].tolist()), {level})
        self.assertGreaterEqual(bad.min(), start)
        self.assertLess(bad.min(), start + 10)
        self.assertGreaterEqual(bad.max(), end)
        self.assertLess(bad.max(), end + 10)
        self.assertEqual(len(bad), bad.max() - bad.min() + 1)  # one unbroken window

    def test_tair_open_the_twin_on_tair_falls_back_to_the_chamber(self):
        self.edit("rig.conf", 'air = "auto";', 'air = "T-air";')
        self.edit("rig.conf", TRUTH_LINE, TRUTH_LINE + TAIR_OPEN)
        out = self.path("tair.h5")
        p = self.run_sim(out)
        # no deviation flag from a degraded prediction (five, peak -71 µε, when it held T-air)
        self.assertEqual([e for e in events(out) if e[1] == "deviation"], [])
        ev = self.input_events(events(out))
        self.assertEqual(len(ev), 2, ev)
        (t0, kind0, ch0, lost), (t1, _, _, back) = ev
        self.assertEqual((kind0, ch0), ("alarm", "twin"))
        self.assertRegex(lost, r"^twin input degraded: T-air lost, no valid reading since "
                               r"1499\.0 s \(gauge open\); the twin now uses the chamber's air")
        self.assertRegex(back, r"^twin input restored: T-air reads again since 2400\.0 s")
        self.assertGreater(t0, LOST_FROM)
        self.assertLess(t0, LOST_FROM + 10)
        self.assertGreaterEqual(t1, LOST_TO)
        self.assertLess(t1, LOST_TO + 10)
        self.assert_degraded_window(out, 1, LOST_FROM, LOST_TO)
        self.assertRegex(p.stderr, r"its air input was degraded 90\d s in 1 spells")

    def test_chamber_silent_the_twin_falls_back_to_tair_and_a_replay_agrees(self):
        self.edit("rig.conf", "seed = 7;", "seed = 7;" + CHAMBER_SILENT)
        out = self.path("silent.h5")
        self.run_sim(out)
        self.assertEqual([e for e in events(out) if e[1] == "deviation"], [])
        ev = self.input_events(events(out))
        self.assertEqual(len(ev), 2, ev)
        self.assertRegex(ev[0][3], r"^twin input degraded: chamber air lost, no valid reading "
                                   r"since 1498\.0 s \(controller lost\); the twin now uses "
                                   r"T-air, deviation flags paused")
        self.assertRegex(ev[1][3], r"^twin input restored: chamber air reads again since "
                                   r"240\d\.0 s; the twin uses it again")
        self.assert_degraded_window(out, 1, LOST_FROM, LOST_TO)
        # the replay makes the same choices from the recording
        rep = self.path("replayed.h5")
        run(["replay", out, "--fast", "-o", rep], check=0)
        self.assertEqual(self.input_events(events(rep)), ev)
        np.testing.assert_array_equal(twin_input(rep)[1], twin_input(out)[1])
        # and the report says the input was degraded, with the events
        html = self.path("report.html")
        run(["report", out, "-o", html], check=0)
        with open(html, encoding="utf-8") as f:
            text = f.read()
        self.assertIn('id="twin-input-degraded"', text)
        self.assertIn("twin input degraded: chamber air lost", text)

    def test_chamber_silent_and_tair_open_the_twin_falls_back_to_the_set_point(self):
        # T-air open from 100 s before the controller goes silent to 100 s before it answers
        self.edit("rig.conf", "seed = 7;", "seed = 7;" + CHAMBER_SILENT)
        self.edit("rig.conf", TRUTH_LINE, TRUTH_LINE + TAIR_OPEN.replace(
            "start_s = %.1f" % LOST_FROM, "start_s = %.1f" % (LOST_FROM - 100)))
        out = self.path("both.h5")
        self.run_sim(out)
        self.assertEqual([e for e in events(out) if e[1] == "deviation"], [])
        ev = self.input_events(events(out))
        self.assertEqual(len(ev), 3, ev)
        self.assertRegex(ev[0][3], r"chamber air lost.*\(controller lost\); the twin now uses "
                                   r"the set point")
        self.assertRegex(ev[1][3], r"^twin input: T-air reads again since 2300\.0 s; the twin "
                                   r"uses it \(still degraded: chamber air lost\)")
        self.assertRegex(ev[2][3], r"^twin input restored: chamber air reads again")
        t, q, _ = twin_input(out)
        on_setpoint, on_tair = t[q == 2], t[q == 1]
        self.assertEqual((on_setpoint.min(), on_setpoint.max()), (ev[0][0], ev[1][0] - 1))
        self.assertEqual((on_tair.min(), on_tair.max()), (ev[1][0], ev[2][0] - 1))
        self.assertEqual(len(t[q != 0]), ev[2][0] - ev[0][0])


class TwinInputModbus(ChamberConfig):
    """A real controller (the pymodbus peer) that stops answering mid-ramp for 900 s: the twin,
    live here (the run follows the controller's clock), takes T-air and comes back."""

    def test_a_silent_modbus_controller_is_said_and_the_twin_runs_on_tair(self):
        speed = 500
        _, words, _ = self.peer(["--preset", "watlow-f4t", "--tcp", "127.0.0.1:0", "--speed",
                                 str(speed), "--tau", "120", "--silent-below", "5.0",
                                 "--silent-for", "900"])
        self.use_modbus('preset = "watlow-f4t"; transport = "tcp"; host = "127.0.0.1"; '
                        'port = %s; timeout_s = 0.05; retries = 1;' % words[1])
        out = self.path("m.h5")
        run(["run", "--speed", str(speed), "-c", self.rig, "-o", out, "--quiet"], check=0,
            timeout=120)
        ev = events(out)
        lost = [e for e in ev if e[3].startswith("controller lost")][0]
        back = [e for e in ev if e[3].startswith("controller answering again")][0]
        tw = [e for e in ev if e[3].startswith("twin input")]
        self.assertEqual(len(tw), 2, tw)
        self.assertRegex(tw[0][3], r"^twin input degraded: chamber air lost, no valid reading "
                                   r"since [0-9.]+ s \(controller lost\); the twin now uses "
                                   r"T-air")
        self.assertRegex(tw[1][3], r"^twin input restored: chamber air reads again")
        # found within the stale time: in a live run at least one second on the wall, 500 s
        # here (a loaded machine may hold the loop up for tens of milliseconds)
        # (from the last reading before the loss, a tick of 5 s earlier; the alarms' times
        # are when their transactions ended)
        self.assertGreaterEqual(tw[0][0], lost[0] + 500 - 5 - 1)
        self.assertLessEqual(tw[0][0], lost[0] + 500 + 5 + 1)
        # (the controller's return is dated when its transaction ended, which a loaded machine
        # may hold up by a few milliseconds: a second of the run at 500 times)
        self.assertGreaterEqual(tw[1][0], back[0] + 500 - 5 - 1)
        self.assertGreater(tw[1][0], back[0])
        # no deviation flag from the outage (the simulated gauges of a live run on a loaded
        # machine may part from the twin elsewhere: their air is the controller's reading when
        # a scan is made, the twin's the one at the scan's time)
        self.assertEqual([e for e in ev if e[1] == "deviation" and
                          lost[0] - 60 <= e[0] <= tw[1][0]], [])
        t, q, acq_t = twin_input(out)
        np.testing.assert_array_equal(t, acq_t)
        self.assertEqual(set(q[(t >= tw[0][0]) & (t < tw[1][0])].tolist()), {1})
        self.assertEqual(set(q[(t < tw[0][0]) | (t >= tw[1][0] + 1)].tolist()), {0})


class TwinInputLive(MonitorCase):
    def test_the_monitor_shows_the_twin_input_degraded(self):
        # the controller goes silent 60 s into the test and stays so
        self.edit("rig.conf", "seed = 7;", "seed = 7;\n    faults = { silent = [60.0, 1e6]; };")
        out = self.path("live.h5")
        p, base = self.run_monitored(40, out)
        seen = []
        end = time.time() + 60
        while time.time() < end:
            with urllib.request.urlopen(base + "/api/status", timeout=5) as r:
                st = json.loads(r.read())
            seen.append((st["t_s"], st["twin_input"], st["twin_degraded"]))
            if st["twin_degraded"]:
                break
            time.sleep(0.2)
        before = [s for s in seen if s[0] is not None and 5 < s[0] < 60]
        self.assertTrue(before and all(s[1:] == ("chamber", 0) for s in before), seen)
        self.assertEqual(seen[-1][1:], ("T-air", 1), seen)
        self.assertLess(seen[-1][0], 60 + 20)
        p.terminate()
        self.assertEqual(p.wait(timeout=30), 1)
        log = "".join(self.stderr_lines)
        self.assertTrue(re.search(r"alarm twin: twin input degraded: chamber air lost", log), log)


class TwinInputOfASessionFile(MonitorCase):
    """`tcrig monitor SESSION.h5` shows the twin's input as the live run's monitor did: its
    source now and the quality of its last prediction (/twin/input); a session from before
    /twin/input reads as its own source, not degraded."""

    def status_of(self, path):
        mon, base = self.start(["monitor", path, "--monitor", "127.0.0.1:0"])
        with urllib.request.urlopen(base + "/api/status", timeout=5) as r:
            st = json.loads(r.read())
        mon.terminate()
        mon.wait(timeout=30)
        return st

    def test_a_finished_session_s_degraded_twin_input_is_shown(self):
        # the twin on T-air, T-air open from 600 s to the end: it ends on the chamber's air
        self.edit("rig.conf", 'air = "auto";', 'air = "T-air";')
        self.edit("rig.conf", TRUTH_LINE, TRUTH_LINE + '\n    faults = ( { channel = "T-air"; '
                  'kind = "open"; start_s = 600.0; duration_s = 1e6; } );')
        out = self.path("s.h5")
        run(["run", "-c", self.rig, "--sim", "--speed", "max", "--quiet", "--control", "none",
             "-o", out])
        _, q, _ = twin_input(out)
        self.assertEqual(int(q[-1]), 1)
        st = self.status_of(out)
        self.assertTrue(st["finished"])
        self.assertEqual((st["twin_input"], st["twin_degraded"]), ("chamber", 1), st)
        # the same session without /twin/input (as written before tcrig kept it): 0
        old = self.path("old.h5")
        with h5py.File(out, "r") as src, h5py.File(old, "w") as dst:
            for k, v in src.attrs.items():
                dst.attrs[k] = v
            for name in src:
                src.copy(name, dst)
            del dst["twin/input"]
        st = self.status_of(old)
        self.assertEqual(st["twin_degraded"], 0, st)
        self.assertEqual(st["twin_input"], "chamber", st)  # its events say where it went

    def test_a_whole_session_on_its_own_air_is_not_degraded(self):
        out = self.path("w.h5")
        run(["run", "-c", self.rig, "--sim", "--speed", "max", "--quiet", "--control", "none",
             "-o", out])
        st = self.status_of(out)
        self.assertEqual((st["twin_input"], st["twin_degraded"]), ("chamber", 0), st)


class ClockStartsWithTheLoop(TempDirTest):
    """Session time 0 is when the loop starts, not when the run was created: the twin
    alongside's build (seconds) before it is not session time. At --speed 1 the scans of the
    build's seconds came in a burst when the loop started and the first set point was dated
    at the build's end."""
    ALONGSIDE = "twin"

    def setUp(self):
        super().setUp()
        with open(os.path.join(self.cfgdir, "program", "short.conf"), "w") as f:
            f.write(SHORT)
        self.edit("rig.conf", 'program = "final-m20"', 'program = "short"')

    def test_the_first_set_point_and_scans_are_dated_from_the_loop_start(self):
        out = self.path("clock.h5")
        t0 = time.monotonic()
        p = subprocess.Popen([TCRIG, "run", "-c", self.rig, "--sim", "--speed", "1",
                              "--control", "none", "--quiet", "-o", out],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        while not os.path.exists(out) and p.poll() is None and time.monotonic() < t0 + 120:
            time.sleep(0.02)
        setup = time.monotonic() - t0
        time.sleep(2.0)
        p.send_signal(signal.SIGINT)
        err = p.communicate(timeout=60)[1]
        self.assertEqual(p.returncode, 1, err)
        if setup < 1.0:
            self.skipTest("the twin's build took only %.1f s: nothing to tell apart" % setup)
        with h5py.File(out, "r") as f:
            acq_t = f["/acq/time"][:]
            ch_t = f["/chamber/time"][:]
        # the first set point is written as the loop starts: at session time 0
        self.assertLess(ch_t[0], 0.5, "setup took %.1f s; chamber times %s" % (setup, ch_t))
        np.testing.assert_array_equal(acq_t, np.arange(len(acq_t), dtype=float))
        # about 2 s of scans, not 2 s plus the build's seconds in a burst
        self.assertLessEqual(len(acq_t), 2 + 2, "setup took %.1f s; scans %s" % (setup, acq_t))


if __name__ == "__main__":
    import unittest
    unittest.main()
