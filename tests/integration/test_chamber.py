"""Driving the chamber: tcrig run against a real Modbus controller peer nobody in this project
wrote (pymodbus, over TCP on 127.0.0.1 and over RTU on a pseudo-terminal pair made by socat),
faults on that link, refused configurations, the ramp held by a chamber too weak to follow it,
chamber_sim's faults, and operator control from another shell."""
import json
import os
import re
import shutil
import subprocess
import tempfile
import time
import unittest

import h5py
import numpy as np

from tcrig_test import ROOT, TCRIG, TempDirTest, run

PEER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "modbus_peer.py")
PY = "/usr/bin/python3"

# A short program: 0.25 h at +10 °C, -10 °C/h to 0 °C, 0.25 h at 0 °C (1.5 h in all).
SHORT = """program = { name = "short"; initial_C = 10.0; initial_hold_h = 0.25;
  ramp_C_per_h = -10.0; final_C = 0.0; final_hold_h = 0.25; };
"""
T_RAMP, T_FINAL, T_DONE = 900.0, 4500.0, 5400.0


def start_peer(args, log):
    """Starts the pymodbus peer; returns (process, first line it printed)."""
    err = open(log + ".stderr", "w")  # pymodbus logs every request it ignores: not a pipe
    p = subprocess.Popen([PY, PEER, "--log", log] + args, stdout=subprocess.PIPE, stderr=err,
                         text=True)
    err.close()
    line = p.stdout.readline()
    if not line.startswith("ready"):
        p.kill()
        p.wait()
        p.stdout.close()
        with open(log + ".stderr") as f:
            raise AssertionError("modbus peer did not start: %r %s" % (line, f.read()))
    return p, line.split()


def stop(p):
    if p and p.poll() is None:
        p.terminate()
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    for f in (p.stdout, p.stderr):
        if f:
            f.close()


def peer_log(path):
    with open(path, encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]


def events(session):
    with h5py.File(session, "r") as f:
        return [(float(e["time"]), e["kind"].decode(), e["channel"].decode(),
                 e["text"].decode("utf-8")) for e in f["events"][:]]


def chamber(session):
    with h5py.File(session, "r") as f:
        return {k: f["chamber/" + k][:] for k in
                ("time", "setpoint_C", "air_C", "output", "setpoint_readback_C")}


def phase_times(ev):
    return {text: t for t, kind, _, text in ev if kind == "phase"}


class ChamberConfig(TempDirTest):
    """A copy of config/ with the short program and the chamber group set as a test wants."""

    def setUp(self):
        super().setUp()
        with open(os.path.join(self.cfgdir, "program", "short.conf"), "w") as f:
            f.write(SHORT)
        self.edit("rig.conf", 'program = "final-m20";', 'program = "short";')
        self.edit("rig.conf", "period_s = 2.0;", "period_s = 5.0;")
        self.procs = []

    def tearDown(self):
        for p in self.procs:
            stop(p)
        super().tearDown()

    def use_modbus(self, modbus):
        """driver = "modbus", with the shipped modbus group replaced by this one."""
        self.edit("rig.conf", 'driver = "sim";            # sim | modbus', 'driver = "modbus";')
        with open(self.rig, encoding="utf-8") as f:
            text = f.read()
        text, n = re.subn(r"\n    modbus = \{.*?\n    \};", "\n    modbus = { %s };" % modbus,
                          text, count=1, flags=re.S)
        self.assertEqual(n, 1)
        with open(self.rig, "w", encoding="utf-8") as f:
            f.write(text)

    def peer(self, args):
        log = self.path("peer.jsonl")
        p, words = start_peer(args, log)
        self.procs.append(p)
        return p, words, log


def assert_line(test, t, sp, slope_C_per_h, tol_C, what):
    """sp(t) on the ramp (strictly between its ends) is a straight line of that slope."""
    m = (sp < 9.999) & (sp > 0.001)
    test.assertGreater(m.sum(), 100, what)
    c = np.polyfit(t[m], sp[m], 1)
    test.assertAlmostEqual(c[0] * 3600, slope_C_per_h, delta=0.02, msg=what)
    resid = np.abs(sp[m] - np.polyval(c, t[m]))
    # t is the receiver's own clock: a write that a loaded machine delays by 0.1 s of wall
    # time arrives 100 s of session time late at 1000x (0.28 °C off the line). The line must
    # hold for 99 % of them and no write be far off it.
    test.assertLess(np.percentile(resid, 99), tol_C, what)
    test.assertLess(resid.max(), 5 * tol_C, what)
    return resid.max()


class ModbusTcpWholeProgram(ChamberConfig):
    """A Watlow F4T preset (floats, low word first) on Modbus TCP: the whole program."""

    def test_the_controller_receives_the_programmed_line_and_the_air_follows_it(self):
        speed = 1000
        p, words, log = self.peer(["--preset", "watlow-f4t", "--tcp", "127.0.0.1:0",
                                   "--speed", str(speed), "--tau", "120"])
        self.use_modbus('preset = "watlow-f4t"; transport = "tcp"; host = "127.0.0.1"; '
                        'port = %s; timeout_s = 0.3; retries = 2;' % words[1])
        out = self.path("s.h5")
        r = run(["run", "--speed", str(speed), "-c", self.rig, "-o", out], check=0,
                timeout=120)
        self.assertIn("connected, air 10.00 °C, set point 10.00 °C", r.stderr)
        ev = events(out)
        self.assertEqual(phase_times(ev), {"initial_hold": 0.0, "ramp": T_RAMP,
                                           "final_hold": T_FINAL, "done": T_DONE})
        self.assertEqual([e for e in ev if e[1] == "alarm"], [])
        # what the controller received, on its own clock: the programmed line within 0.1 °C
        got = [(d["t"], d["value"]) for d in peer_log(log) if d["kind"] == "sp"]
        gt, gsp = np.array(got).T
        worst = assert_line(self, gt, gsp, -10.0, 0.1, "set points the peer received")
        print("\n  modbus tcp: %d set points received, worst distance from the line %.4f °C"
              % (len(gsp), worst))
        # ... and every one of them is a set point tcrig recorded writing (float32 precision)
        ch = chamber(out)
        self.assertEqual(len(gsp), len(ch["setpoint_C"]))
        np.testing.assert_allclose(gsp, ch["setpoint_C"], atol=1e-5)
        # the recorded set point is the program's at its session time
        prog = np.clip(10.0 - (ch["time"] - T_RAMP) * 10 / 3600.0, 0.0, 10.0)
        self.assertLess(np.abs(ch["setpoint_C"] - prog).max(), 1e-6)
        # the controller's own readback of every set point is recorded too
        np.testing.assert_allclose(ch["setpoint_readback_C"], ch["setpoint_C"], atol=1e-5)
        # the recorded air follows -10 °C/h over the ramp (after its lag has settled, 3 tau)
        m = (ch["time"] > T_RAMP + 360) & (ch["time"] <= T_FINAL)
        slope = np.polyfit(ch["time"][m], ch["air_C"][m], 1)[0] * 3600
        print("  modbus tcp: recorded air over the ramp %.3f °C/h" % slope)
        self.assertAlmostEqual(slope, -10.0, delta=0.5)
        self.assertTrue(np.all(np.isfinite(ch["air_C"])))
        # the chamber holds the final temperature at the end
        self.assertEqual(ch["setpoint_C"][-1], 0.0)
        self.assertIn("left holding 0.00 °C", r.stderr)


class ModbusRtuOnAPty(ChamberConfig):
    """An Omron E5CC preset (scaled integers, operation commands first) on Modbus RTU over a
    pseudo-terminal pair linked by socat."""

    def test_rtu_controller_gets_the_ramp(self):
        if not shutil.which("socat"):
            self.skipTest("socat is not installed (scripts/install-deps installs it)")
        a, b = self.path("ttyA"), self.path("ttyB")
        s = subprocess.Popen(["socat", "pty,raw,echo=0,link=" + a, "pty,raw,echo=0,link=" + b],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.procs.append(s)
        for _ in range(100):
            if os.path.exists(a) and os.path.exists(b):
                break
            time.sleep(0.05)
        speed = 500
        p, _, log = self.peer(["--preset", "omron-e5cc", "--rtu", b, "--speed", str(speed),
                               "--tau", "120"])
        self.use_modbus('preset = "omron-e5cc"; transport = "rtu"; device = "%s"; '
                        'baud = 19200; unit = 1; timeout_s = 0.3; retries = 2;' % a)
        # the ramp half-way only: 10 -> 5 °C
        self.edit("program/short.conf", "final_C = 0.0", "final_C = 5.0")
        out = self.path("r.h5")
        run(["run", "--speed", str(speed), "-c", self.rig, "-o", out], check=0, timeout=120)
        ev = events(out)
        self.assertEqual([e for e in ev if e[1] == "alarm"], [])
        got = [(d["t"], d["value"]) for d in peer_log(log) if d["kind"] == "sp"]
        gt, gsp = np.array(got).T
        # tenths of a degree on the wire: the line within the 0.05 °C rounding
        m = (gsp < 9.95) & (gsp > 5.05)
        c = np.polyfit(gt[m], gsp[m], 1)
        self.assertAlmostEqual(c[0] * 3600, -10.0, delta=0.05)
        self.assertLess(np.abs(gsp[m] - np.polyval(c, gt[m])).max(), 0.1)
        ch = chamber(out)
        np.testing.assert_allclose(ch["setpoint_readback_C"], np.round(ch["setpoint_C"], 1),
                                   atol=1e-9)
        self.assertEqual(gsp[-1], 5.0)


class ModbusFaults(ChamberConfig):
    """The peer stops answering mid-ramp for 900 s and comes back; later three replies carry
    an impossible process value. One run, several checks."""

    @classmethod
    def setUpClass(cls):
        cls.case = ChamberConfig("setUp")
        c = cls.case
        c.setUp()
        speed = 500
        p, words, cls.log = c.peer(["--preset", "watlow-f4t", "--tcp", "127.0.0.1:0",
                                    "--speed", str(speed), "--tau", "120",
                                    "--silent-below", "5.0", "--silent-for", "900",
                                    "--bad-pv-below", "2.0", "--bad-pv-count", "3"])
        c.use_modbus('preset = "watlow-f4t"; transport = "tcp"; host = "127.0.0.1"; '
                     'port = %s; timeout_s = 0.05; retries = 1;' % words[1])
        cls.out = c.path("f.h5")
        cls.proc = run(["run", "--speed", str(speed), "-c", c.rig, "-o", cls.out], check=0,
                       timeout=120)
        cls.ev = events(cls.out)
        cls.ch = chamber(cls.out)
        cls.peer_log = peer_log(cls.log)

    @classmethod
    def tearDownClass(cls):
        cls.case.tearDown()

    def alarms(self, pattern):
        return [e for e in self.ev if e[1] == "alarm" and re.search(pattern, e[3])]

    def test_losing_the_controller_is_an_alarm_and_its_return_too(self):
        lost = self.alarms(r"^controller lost; .*retrying: modbus tcp .*no valid answer")
        back = self.alarms(r"^controller answering again after \d+ s")
        self.assertEqual(len(lost), 1, self.ev)
        self.assertEqual(len(back), 1, self.ev)
        self.assertRegex(lost[0][3], r"chamber left at its last set point 5\.0\d °C")
        self.assertEqual(lost[0][2], "chamber")
        outage = back[0][0] - lost[0][0]
        self.assertGreater(outage, 850)
        self.assertLess(outage, 900 + 300)  # back-off: found again within a few minutes
        # the test is marked at its end
        self.assertEqual(len(self.alarms(r"^test marked: \d+ s without its controller in 1 "
                                         r"outage, 3 replies rejected")), 1)

    def test_no_set_point_jump_and_the_ramp_resumes_where_it_stopped(self):
        sp = [(d["t"], d["value"]) for d in self.peer_log if d["kind"] == "sp"]
        t, v = np.array(sp).T
        silent = [d["t"] for d in self.peer_log if d["kind"] == "silent_start"][0]
        i = np.searchsorted(t, silent + 1e-9)  # the first set point received after silence
        self.assertAlmostEqual(v[i], v[i - 1], delta=0.02)
        # every set point tcrig wrote continues the one before at the programmed rate at
        # most, in session time, through the outage too
        ch = self.ch
        steps = np.abs(np.diff(ch["setpoint_C"])) / np.diff(ch["time"]) * 3600
        self.assertLessEqual(steps.max(), 10.0 * 1.05)
        # and the controller got nothing tcrig did not record sending (to float precision)
        sent = np.sort(ch["setpoint_C"])
        k = np.clip(np.searchsorted(sent, v), 1, len(sent) - 1)
        near = np.minimum(np.abs(sent[k] - v), np.abs(sent[k - 1] - v))
        self.assertLess(near.max(), 0.01)
        # the program was held for the outage: the ramp ends that much later
        ph = phase_times(self.ev)
        lost = self.alarms(r"^controller lost")[0][0]
        back = self.alarms(r"^controller answering again")[0][0]
        self.assertAlmostEqual(ph["final_hold"] - T_FINAL, back - lost, delta=15)
        self.assertAlmostEqual(ph["done"] - ph["final_hold"], T_DONE - T_FINAL, delta=1e-6)

    def test_recording_goes_on_through_the_outage(self):
        with h5py.File(self.out, "r") as f:
            t = f["acq/time"][:]
            v = f["acq/values"][:]
        np.testing.assert_array_equal(np.diff(t), 1.0)
        self.assertTrue(np.all(np.isfinite(v)))
        ch = self.ch
        lost = self.alarms(r"^controller lost")[0][0]
        back = self.alarms(r"^controller answering again")[0][0]
        # a row every tick, without air (the tick that found it back may have it)
        during = (ch["time"] >= lost) & (ch["time"] < back)
        self.assertGreater(np.isnan(ch["air_C"][during]).sum(), 0.5 * (back - lost) / 5)
        self.assertLessEqual(np.isfinite(ch["air_C"][during]).sum(), 1)
        # the chamber is recorded holding its last set point all along (the tick that found
        # it back wrote the program's next one)
        held = ch["setpoint_C"][during][:-1]
        self.assertTrue(np.all(held == held[0]))
        # a row every tick (5 s, later when a tick waited for a timeout)
        self.assertTrue(np.all(np.diff(ch["time"]) > 0))
        self.assertLess(np.median(np.diff(ch["time"])), 5.01)

    def test_an_out_of_range_reply_is_rejected_and_logged(self):
        rej = self.alarms(r"^reply rejected: air reading 3000 °C outside the plausible "
                          r"\[-60, 70\] °C")
        self.assertEqual(len(rej), 3, self.ev)
        bad_t = [e[0] for e in rej]
        ch = self.ch
        for t in bad_t:
            k = np.searchsorted(ch["time"], t)
            self.assertTrue(np.isnan(ch["air_C"][k]))
        self.assertLess(np.nanmax(ch["air_C"]), 10.5)
        # a bad reply is not a lost controller: no second outage, no hold for it
        self.assertEqual(len(self.alarms(r"^controller lost")), 1)
        self.assertEqual(len(self.alarms(r"^ramp held")), 0)


class RefusedConfigurations(ChamberConfig):
    """A configuration whose limits would let the program leave the safe range is refused
    before anything is written, naming the file and the limit."""

    def test_a_program_colder_than_min_C_is_refused(self):
        self.edit("program/short.conf", "final_C = 0.0", "final_C = -35.0")
        out = self.path("x.h5")
        r = run(["run", "--sim", "--speed", "max", "-c", self.rig, "-o", out], check=2)
        self.assertRegex(r.stderr, r"rig\.conf:\d+: rig: the program \(10 to -35 °C\) leaves "
                         r"the chamber's safe range \[-30, 40\] °C")
        self.assertFalse(os.path.exists(out))

    def test_final_override_past_the_limit_is_refused(self):
        r = run(["run", "--sim", "--speed", "max", "--final", "-31", "-c", self.rig, "-o",
                 self.path("x.h5")], check=2)
        self.assertIn("--final -31: below the chamber's safe limit min_C = -30 °C", r.stderr)

    def test_a_ramp_faster_than_the_safe_rate_is_refused(self):
        self.edit("rig.conf", "max_rate_C_per_h = 30.0;", "max_rate_C_per_h = 5.0;")
        r = run(["run", "--sim", "--speed", "max", "-c", self.rig, "-o", self.path("x.h5")],
                check=2)
        self.assertRegex(r.stderr, r"the program's ramp \(-10 °C/h\) is faster than the "
                         r"chamber's limit max_rate_C_per_h = 5")

    def test_a_controller_whose_own_limits_do_not_hold_the_program_is_refused(self):
        p, words, log = self.peer(["--preset", "watlow-f4t", "--tcp", "127.0.0.1:0",
                                   "--sp-lo", "5.0", "--sp-hi", "60.0"])
        self.use_modbus('preset = "watlow-f4t"; port = %s; timeout_s = 0.3;' % words[1])
        r = run(["run", "--speed", "1000", "-c", self.rig, "-o", self.path("x.h5")], check=2)
        self.assertRegex(r.stderr, r"modbus tcp 127\.0\.0\.1:\d+ unit 1 \(watlow-f4t\): the "
                         r"controller's own set point limits \[5, 60\] °C \(registers 2774, "
                         r"2776\) do not hold the program's 10 to 0 °C")
        self.assertEqual([d for d in peer_log(log) if d["kind"] == "sp"], [])

    def test_no_controller_there_is_refused_at_start(self):
        self.use_modbus('preset = "watlow-f4t"; port = 9; timeout_s = 0.1;')
        r = run(["run", "--speed", "1000", "-c", self.rig, "-o", self.path("x.h5")], check=2)
        self.assertRegex(r.stderr, r"chamber \"modbus\": modbus tcp 127\.0\.0\.1:9 unit 1 "
                         r"\(watlow-f4t\): cannot connect: Connection refused")

    def test_bad_modbus_settings_name_file_and_line(self):
        self.use_modbus('preset = "watlow-f5";')
        r = run(["run", "-c", self.rig, "-o", self.path("x.h5")], check=2)
        line = self.line_of("rig.conf", "watlow-f5")
        self.assertIn("rig.conf:%d: rig.chamber.modbus.preset: unknown controller preset "
                      "\"watlow-f5\" (expected one of \"watlow-f4t\", \"watlow-f4\", "
                      "\"eurotherm-3000\", \"omron-e5cc\")" % line, r.stderr)
        self.edit("rig.conf", 'preset = "watlow-f5";',
                  'preset = "watlow-f4"; word_order = "ABDC";')
        r = run(["run", "-c", self.rig, "-o", self.path("x.h5")], check=2)
        self.assertRegex(r.stderr, r"rig\.conf:%d: rig\.chamber\.modbus\.word_order: expected "
                         r"one of \"ABCD\", \"CDAB\"" % line)


def cooling_rate(t, T, window_s=600.0):
    """Cooling rate °C/h of T over sliding windows (least squares over window_s)."""
    n = int(window_s / (t[1] - t[0]))
    rates = []
    for i in range(0, len(t) - n, n // 4):
        rates.append(-np.polyfit(t[i:i + n], T[i:i + n], 1)[0] * 3600)
    return np.array(rates)


class HeldRamp(ChamberConfig):
    """A chamber too weak for -10 °C/h (a PI-controlled plant whose cooling, 12 °C/h at
    +20 °C, falls to 40 % of it at -30 °C, against the room's heat leaking in): the program
    slows, events say so, and the specimens never cool faster than the programmed rate."""

    def test_a_weak_chamber_slows_the_program(self):
        self.edit("rig.conf", "max_cool_C_per_h = 30.0;",
                  'max_cool_C_per_h = 12.0;\n    plant = { model = "pid"; '
                  'cool_fraction_at_min = 0.4; leak_per_h = 0.1; };')
        self.edit("rig.conf", "ramp_hold_band_C = 2.0;", "ramp_hold_band_C = 1.0;")
        self.edit("rig.conf", "period_s = 5.0;", "period_s = 2.0;")
        self.edit("program/short.conf", "final_C = 0.0", "final_C = -10.0")
        self.edit("program/short.conf", "final_hold_h = 0.25", "final_hold_h = 1.0")
        out = self.path("h.h5")
        run(["run", "--sim", "--speed", "max", "-c", self.rig, "-o", out], check=0)
        ev = events(out)
        held = [e for e in ev if e[1] == "alarm" and e[3].startswith("ramp held: air")]
        resumed = [e for e in ev if e[1] == "alarm" and e[3].startswith("ramp resumed")]
        self.assertGreaterEqual(len(held), 2, ev)
        self.assertGreaterEqual(len(resumed), len(held) - 1)
        ph = phase_times(ev)
        ramp_h = (ph["final_hold"] - ph["ramp"]) / 3600.0
        print("\n  held ramp: 20 °C programmed at -10 °C/h took %.2f h, held %d times"
              % (ramp_h, len(held)))
        self.assertGreater(ramp_h, 2.5)  # the program slowed (2 h as programmed)
        with h5py.File(out, "r") as f:
            t = f["acq/time"][:]
            v = f["acq/values"][:]
            names = [c["name"].decode() for c in f["acq/channels"][:]]
        for name in ("T-free", "T-composite", "T-air"):
            T = v[:, names.index(name)]
            rates = cooling_rate(t, T)
            print("  held ramp: %s fastest cooling %.2f °C/h" % (name, rates.max()))
            self.assertLessEqual(rates.max(), 10.0 * 1.02, name)
        # the chamber's set point never moved faster than the program either
        ch = chamber(out)
        self.assertLessEqual(np.abs(np.diff(ch["setpoint_C"])).max() / 2.0 * 3600, 10.0 + 1e-6)


class SimulatedChamberFaults(ChamberConfig):
    """chamber_sim's faults on demand exercise the same paths without a network."""

    def test_silent_garbage_and_drift(self):
        self.edit("rig.conf", "seed = 7;",
                  'seed = 7;\n    faults = { silent = [1500.0, 2100.0]; '
                  'garbage = [3000.0, 3030.0]; drift_C_per_h = 6.0; drift_from_s = 4600.0; };')
        out = self.path("sf.h5")
        run(["run", "--sim", "--speed", "max", "-c", self.rig, "-o", out], check=0)
        ev = events(out)
        texts = [e[3] for e in ev if e[1] == "alarm"]
        lost = [x for x in texts if re.match(r"controller lost; .*: chamber_sim: no answer", x)]
        self.assertEqual(len(lost), 1, texts)
        self.assertTrue(any(x.startswith("reply rejected: air reading") for x in texts), texts)
        self.assertTrue(any(re.match(r"controller lost; .*: its set point reads back "
                                     r"(3276\.700|-3276\.800|6553\.500|-999\.900) °C", x)
                            for x in texts), texts)
        drift = [e for e in ev if e[1] == "alarm" and "sensor drifting" in e[3]]
        self.assertEqual(len(drift), 1, texts)
        self.assertGreater(drift[0][0], 4600 + 900)  # 2 °C at 6 °C/h is 1200 s, less noise
        ch = chamber(out)
        ok = np.isfinite(ch["air_C"])
        self.assertLess(np.abs(ch["air_C"][ok]).max(), 20)  # no garbage recorded as air


class OperatorControl(ChamberConfig):
    """tcrig control SESSION hold|resume|note|abort on a running test."""

    def test_hold_note_resume_abort_from_another_shell(self):
        out = self.path("c.h5")
        self.edit("program/short.conf", "initial_hold_h = 0.25", "initial_hold_h = 0.05")
        p = subprocess.Popen([TCRIG, "run", "--sim", "--speed", "1000", "-c", self.rig, "-o",
                              out], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.procs.append(p)
        ctl = out + ".ctl"
        for _ in range(200):
            if os.path.exists(ctl):
                break
            time.sleep(0.02)
        time.sleep(0.8)  # into the ramp
        self.assertEqual(run(["control", out, "hold"], check=0).stdout, "ok: hold\n")
        time.sleep(0.5)
        r = run(["control", out, "note", "door", "opened", "at", "5 °C"], check=0)
        self.assertEqual(r.stdout, "ok: note\n")
        r = run(["control", out, "jump"], check=2)
        self.assertIn('unknown control action "jump"', r.stderr)
        run(["control", ctl, "resume"], check=0)  # the socket itself works too
        time.sleep(0.3)
        run(["control", out, "abort"], check=0)
        stdout, stderr = p.communicate(timeout=30)
        self.assertEqual(p.returncode, 1, stderr)
        self.assertFalse(os.path.exists(ctl))
        r = run(["control", out, "hold"], check=2)
        self.assertIn("no running test listens on %s" % ctl, r.stderr)
        ev = events(out)
        ops = [(t, x) for t, kind, _, x in ev if kind == "operator"]
        self.assertEqual([x for _, x in ops], ["hold", "note: door opened at 5 °C", "resume",
                                               "abort"])
        # while held, the set point stood still; the ramp moved before and after
        ch = chamber(out)
        t_hold, t_resume = ops[0][0], ops[2][0]
        self.assertGreater(t_resume - t_hold, 300)
        held = (ch["time"] > t_hold + 5) & (ch["time"] < t_resume)
        self.assertEqual(np.ptp(ch["setpoint_C"][held]), 0.0)
        self.assertLess(ch["setpoint_C"][-1], ch["setpoint_C"][held][0])


if __name__ == "__main__":
    unittest.main()
