"""The DM-YB1820 through the CAN bridge (issue 3): a real slcan peer (python-can) on a pseudo-
terminal pair into `tcrig run`; `tcrig bridge` end to end against the in-process simulator;
candump logs in can-utils' format replayed; a log written by the bridge read back; bad input of
every kind; SocketCAN where the kernel has it. Sessions are read back with h5py."""
import os
import random
import re
import select
import socket
import subprocess
import time
import unittest

import h5py
import numpy as np

import canbus
from canbus import CHANNELS, SHORT_SCANS
from tcrig_test import ROOT, TCRIG, TempDirTest, run

try:
    import can  # Debian's python3-can, for /usr/bin/python3
except ImportError:  # pragma: no cover - the Makefile runs /usr/bin/python3
    can = None


def counts_of(c):
    """The synthetic bus counts of scan c: strains in 0.01 µε, temperatures in 0.001 °C."""
    out = []
    for i, (_cid, kind) in enumerate(CHANNELS):
        if kind == "strain":
            out.append(-37 * c + 1000 * i + 7 - (c % 3))
        else:
            out.append(10000 - 5 * c + 111 * i)
    return out


class BusTest(TempDirTest):
    """A copy of config/ with the short program and the slcan source on a pty pair."""

    def setUp(self):
        super().setUp()
        with open(os.path.join(self.cfgdir, "program", "short.conf"), "w") as f:
            f.write(canbus.SHORT_PROGRAM)
        self.tty_peer = self.path("ttyPEER")
        self.tty_host = self.path("ttyHOST")
        self.edit("rig.conf", 'source = "sim";', 'source = "slcan";')
        self.edit("rig.conf", 'tty = "/dev/ttyACM0";', 'tty = "%s";' % self.tty_host)

    def short(self):
        self.edit("rig.conf", 'program = "final-m20";', 'program = "short";')

    def start_run(self, *extra, out="s.h5"):
        return subprocess.Popen([TCRIG, "run", "-c", self.rig, "--speed", "max", "-o",
                                 self.path(out)] + list(extra),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def summary(stdout):
    """{(specimen, gauge): α} and R from a run's summary table."""
    rows, R = {}, None
    for line in stdout.splitlines():
        m = re.match(r"\s+(free|composite|reference)\s+(\S+)\s+(-?[\d.]+|nan)", line)
        if m:
            rows[(m.group(1), m.group(2))] = float(m.group(3))
        m = re.match(r"\s+R\s+(-?[\d.]+)", line)
        if m:
            R = float(m.group(1))
    return rows, R


@unittest.skipIf(can is None, "python3-can is missing (scripts/install-deps installs it)")
class SlcanPeerTest(BusTest):
    """python-can's slcan interface sends the bridge's frames; tcrig run records them."""

    def test_python_can_peer_values_equal_what_was_sent(self):
        self.short()
        pair = canbus.PtyPair(self.tty_peer, self.tty_host)
        try:
            proc = self.start_run("--raw")
            bus = can.Bus(interface="slcan", channel=self.tty_peer, sleep_after_open=0)
            sent, expect = [], {}
            rnd = random.Random(3)

            def send(fr):
                ident, data = fr
                bus.send(can.Message(arbitration_id=ident, data=data, is_extended_id=False))
                sent.append((ident, bytes(data)))

            send(canbus.bootup())
            send(canbus.heartbeat())
            for c in range(SHORT_SCANS):
                if c in (100, 101, 102):  # three scans lost whole
                    continue
                counts = counts_of(c)
                status = {1: canbus.ST_OVERRANGE} if c == 60 else \
                    {2: canbus.ST_OPEN | canbus.ST_FAULT} if c == 61 else {}
                skip = (3,) if c == 50 else ()
                for fr in canbus.scan_frames(c, counts, status, skip):
                    send(fr)
                expect[c] = (counts, status, skip)
                if c == 70:  # another node, an extended id, garbage on the line
                    send(canbus.scan_frame(5, node=2))
                    bus.send(can.Message(arbitration_id=0x18FEF100, data=b"\x01\x02",
                                         is_extended_id=True))
                    sent.append((0x18FEF100 | 0x80000000, b"\x01\x02"))
                    bus.serialPortOrig.write(b"\x00\xff garbage t12\rT99999999\rt1239\r")
                    bus.serialPortOrig.write(bytes(rnd.randrange(32, 127) for _ in range(3000)))
                    bus.serialPortOrig.write(b"\r")
            out, err = proc.communicate(timeout=120)
            bus.shutdown()
        finally:
            pair.close()
        self.assertEqual(proc.returncode, 0, err)

        with h5py.File(self.path("s.h5"), "r") as f:
            t = f["acq/time"][()]
            seq = f["acq/seq"][()]
            v = f["acq/values"][()]
            st = f["acq/status"][()]
            off = f["acq/offsets"][()]
            events = [(e["kind"].decode(), e["text"].decode()) for e in f["events"][()]]
            raw = [(int(i), bytes(d[:n])) for i, n, d in
                   zip(f["raw/id"][()], f["raw/len"][()], f["raw/data"][()])]
        # every scan of the program, dated by its counter; the lost ones as missing rows
        np.testing.assert_array_equal(t, np.arange(SHORT_SCANS, dtype=float))
        np.testing.assert_array_equal(seq, np.arange(SHORT_SCANS))
        for c in range(SHORT_SCANS):
            if c not in expect:
                self.assertTrue(np.all(np.isnan(v[c])), c)
                self.assertTrue(np.all(st[c] == 1), c)
                continue
            counts, status, skip = expect[c]
            for i, (cid, _kind) in enumerate(CHANNELS):
                if cid in skip:
                    self.assertTrue(np.isnan(v[c, i]))
                    self.assertEqual(st[c, i], 1)
                elif i in status:
                    self.assertTrue(np.isnan(v[c, i]))
                    self.assertEqual(st[c, i], status[i])
                else:
                    # the session holds the balanced value; with its offset it is the sent one
                    self.assertAlmostEqual(v[c, i] + off[i], canbus.engineering(i, counts[i]),
                                           delta=1e-9, msg=(c, i))
                    self.assertEqual(st[c, i], 0)
        # the raw frames are the frames sent, in order (garbage lines are not frames)
        self.assertEqual(raw, sent)
        texts = " | ".join(t for _k, t in events)
        self.assertIn("3 scans lost (3 s): the scan counter jumped from 99 to 103", texts)
        self.assertIn("frames of node 2 on the bus", texts)
        self.assertIn("scan 50 at 50 s: no frame for composite-3/5", texts)
        self.assertIn("bad line", texts)
        self.assertRegex(err, r"source: 193 scans, \d+ values missing, \d+ frames lost, "
                              r"[1-9]\d* bad, 2 unknown ids")


class LawicelAdapterTest(BusTest):
    """A Lawicel adapter played in Python: replies to every command (refusing one), frames with
    its millisecond timestamps (Z1), CR LF line ends, the zs of transmitted frames."""

    def test_commands_replies_and_timestamps(self):
        self.short()
        self.edit("rig.conf", "timestamps = false;", "timestamps = true;")
        pair = canbus.PtyPair(self.tty_peer, self.tty_host)
        got = []
        try:
            proc = self.start_run()
            buf = b""
            deadline = time.monotonic() + 10
            # everything up to the node-guarding request that follows the open: under load the
            # host's commands arrive in several reads
            while b"r7010\r" not in buf and time.monotonic() < deadline:
                r, _, _ = select.select([pair.sa], [], [], 0.1)
                if r:
                    buf += os.read(pair.sa, 4096)
            for cmd in buf.split(b"\r"):
                if not cmd:
                    continue
                got.append(cmd.decode())
                reply = {b"C": b"\a", b"S8": b"\a"}.get(cmd, b"\r")  # refuses S8
                if cmd[:1] in (b"t", b"r"):
                    reply = b"z\r"
                os.write(pair.sa, reply)
            for c in range(SHORT_SCANS):
                for ident, data in canbus.scan_frames(c, counts_of(c)):
                    ts = (c * 1000 + 7) % 60000
                    os.write(pair.sa, ("t%03X%d%s%04X\r\n" % (ident, len(data),
                                                            data.hex().upper(), ts)).encode())
            out, err = proc.communicate(timeout=60)
        finally:
            pair.close()
        self.assertEqual(proc.returncode, 0, err)
        # close, bit rate (S8: 1 Mbit/s), timestamps on, open, NMT start node 1, guarding
        self.assertEqual(got[:6], ["C", "S8", "Z1", "O", "t00020101", "r7010"])
        self.assertRegex(err, r'alarm: slcan: .*ttyHOST: the adapter refused "S8"')
        self.assertNotIn('refused "C"', err)  # closing a closed channel is not an error
        self.assertNotIn("bad line", err)
        with h5py.File(self.path("s.h5"), "r") as f:
            v = f["acq/values"][()]
            off = f["acq/offsets"][()]
        for c in range(SHORT_SCANS):
            counts = counts_of(c)
            for i in range(len(CHANNELS)):
                self.assertAlmostEqual(v[c, i] + off[i], canbus.engineering(i, counts[i]),
                                       delta=1e-9)


class ReconnectTest(BusTest):
    """A USB adapter unplugged and plugged in again during a real-time (scaled) run."""

    def test_the_tty_comes_back_and_the_run_goes_on(self):
        self.short()
        pair = canbus.PtyPair(self.tty_peer, self.tty_host)
        try:
            proc = subprocess.Popen([TCRIG, "run", "-c", self.rig, "--speed", "20", "-o",
                                     self.path("re.h5")], stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True)
            time.sleep(0.3)

            def line(ident, data):
                return ("t%03X%d%s\r" % (ident, len(data), data.hex().upper())).encode()

            c = 0
            t0 = time.monotonic()
            while proc.poll() is None and c < 400:
                if c == 60:
                    pair.unplug_b()
                    time.sleep(0.6)
                    pair.replug_b()
                    c = int((time.monotonic() - t0) * 20) + 1  # the scans meanwhile are lost
                for fr in canbus.scan_frames(c, counts_of(c)):
                    try:
                        os.write(pair.sa, line(*fr))
                    except OSError:
                        pass
                c += 1
                time.sleep(max(0.0, t0 + c / 20.0 - time.monotonic()))
            out, err = proc.communicate(timeout=60)
        finally:
            pair.close()
        self.assertEqual(proc.returncode, 0, err)
        self.assertIn("reopening it for up to 30 s", err)
        self.assertRegex(err, r"slcan: .*ttyHOST: back after \d\.\d s")
        self.assertIn("phase done", err)
        with h5py.File(self.path("re.h5"), "r") as f:
            seq = f["acq/seq"][()]
            st = f["acq/status"][()]
            events = " | ".join(e["text"].decode() for e in f["events"][()])
        self.assertIn("scans lost", events)
        self.assertIn("no frame from the bridge for", events)
        self.assertIn("frames from the bridge again, after", events)
        self.assertGreater(seq[-1], 150)  # scans after the outage were recorded
        good = seq[np.all(st == 0, axis=1)]
        self.assertTrue(np.any(good > 70) and np.any(good < 60))


class BridgeTest(BusTest):
    """tcrig bridge on a pseudo-terminal it makes itself, tcrig run on the other end."""

    def run_bridge(self, *extra, log="bus.log"):
        bridge = subprocess.Popen(
            [TCRIG, "bridge", "-c", self.rig, "--sim", "--speed", "max", "--slcan",
             self.tty_host, "--pty", "--log", self.path(log), "--linger", "5"] + list(extra),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for _ in range(200):
            if os.path.lexists(self.tty_host):
                break
            time.sleep(0.01)
        return bridge

    def test_bridge_end_to_end_matches_the_in_process_simulator(self):
        bridge = self.run_bridge()
        live = self.start_run("--raw", out="live.h5")
        out, err = live.communicate(timeout=300)
        self.assertEqual(live.returncode, 0, err)
        bout, berr = bridge.communicate(timeout=60)
        self.assertEqual(bridge.returncode, 0, berr)
        self.assertIn("32401 scans, 32401 sent whole", berr)
        sim = run(["run", "--sim", "--speed", "max", "-c", self.rig, "-o", self.path("sim.h5")],
                  check=0)
        a_live, r_live = summary(out)
        a_sim, r_sim = summary(sim.stdout)
        self.assertEqual(len(a_live), 7)
        for k in a_sim:
            self.assertAlmostEqual(a_live[k], a_sim[k], delta=0.05, msg=k)
        self.assertAlmostEqual(r_live, r_sim, delta=0.002)
        with h5py.File(self.path("live.h5"), "r") as fl, h5py.File(self.path("sim.h5"), "r") as fs:
            np.testing.assert_array_equal(fl["acq/time"][()], fs["acq/time"][()])
            # the same samples: the bus carries 0.01 µε and 0.001 °C, finer than the
            # simulator's 0.1 µε and 0.01 °C
            np.testing.assert_allclose(fl["acq/values"][()], fs["acq/values"][()], atol=1e-9)
            np.testing.assert_allclose(fl["metrics/R"][()], fs["metrics/R"][()], atol=1e-9,
                                       equal_nan=True)
            raw = list(zip(fl["raw/id"][()], fl["raw/len"][()], fl["raw/data"][()]))

        # the bridge's log, read back: the frames the run received, identical and in order
        log = canbus.parse_candump(self.path("bus.log"))
        bridge_frames = [(i, d) for _t, i, d in log if i != 0x000 and d is not None]
        self.assertGreaterEqual(len(bridge_frames), len(raw))
        self.assertLessEqual(len(bridge_frames) - len(raw), 3)  # heartbeats after the end
        for (i, n, d), (li, ld) in zip(raw, bridge_frames):
            self.assertEqual((int(i), bytes(d[:n])), (li, ld))
        # the host's own frames are on the bus too: NMT start and node guarding
        self.assertIn((0x000, b"\x01\x01"), [(i, d) for _t, i, d in log])
        self.assertIn((0x701, None), [(i, d) for _t, i, d in log])

        # can-utils reads the log: every frame line
        lines = open(self.path("bus.log")).read().splitlines()
        p = subprocess.run(["log2long"], input="\n".join(lines[:2000]) + "\n",
                           capture_output=True, text=True)
        long_lines = p.stdout.splitlines()
        self.assertEqual(len(long_lines), 2000)
        # the first scan's first PDO (where it falls among the host's own NMT and guarding
        # frames depends on their timing: the fourth line in most runs, the third in some)
        first_181 = next(l for l in long_lines if re.search(r"slcan0\s+181\s", l))
        self.assertRegex(first_181, r"slcan0\s+181\s+\[8\]\s+00 00 00 00 40 42 0F 00")

        # and replayed, the log gives the live session again
        rep = run(["replay", self.path("bus.log"), "--fast", "-c", self.rig, "-o",
                   self.path("replay.h5"), "--quiet"], check=0)
        self.assertEqual(summary(rep.stdout), (a_live, r_live))
        with h5py.File(self.path("live.h5"), "r") as fl, \
                h5py.File(self.path("replay.h5"), "r") as fr:
            for k in ("acq/time", "acq/values", "acq/status", "metrics/alpha", "metrics/R"):
                np.testing.assert_array_equal(fl[k][()], fr[k][()], err_msg=k)
            self.assertEqual(len(fr["raw/id"]), len(fl["raw/id"]) + 2)  # + NMT and guarding

    def test_frames_lost_on_the_wire_are_missing_never_stale(self):
        self.edit("rig.conf", 'program = "final-m20";', 'program = "final-0";')
        bridge = self.run_bridge("--drop", "0.003")
        live = self.start_run(out="lossy.h5")
        out, err = live.communicate(timeout=300)
        self.assertEqual(live.returncode, 0, err)
        bridge.communicate(timeout=60)
        # what reached the bus, from the bridge's log: (counter, channel) -> value
        present, scans = {}, set()
        for _t, i, d in canbus.parse_candump(self.path("bus.log")):
            if i == 0x281:
                c16, ch, b3 = d[0] | d[1] << 8, d[2], d[3]
                present[(c16, ch)] = (b3 & 0x0F, int.from_bytes(d[4:], "little", signed=True))
            elif i == 0x181:
                scans.add(int.from_bytes(d[:4], "little"))
        with h5py.File(self.path("lossy.h5"), "r") as f:
            seq = f["acq/seq"][()]
            v = f["acq/values"][()]
            st = f["acq/status"][()]
            off = f["acq/offsets"][()]
        lost = 0
        for k, c in enumerate(seq):
            for i, (cid, _kind) in enumerate(CHANNELS):
                got = present.get((int(c) & 0xFFFF, cid))
                if got is None:
                    lost += 1
                    self.assertTrue(np.isnan(v[k, i]), (c, i))
                    self.assertEqual(st[k, i], 1, (c, i))
                elif got[0] == 0:
                    self.assertAlmostEqual(v[k, i] + off[i], canbus.engineering(i, got[1]),
                                           delta=1e-9, msg=(c, i))
        self.assertGreater(lost, 30)  # about 0.3 % of 25 000 x 9 channel frames
        self.assertRegex(err, r"source: \d+ scans, %d values missing, [1-9]\d* frames lost" %
                         lost)

    def test_bridge_on_an_existing_tty(self):
        """--slcan TTY without --pty: the bridge opens a terminal someone else made (one end of
        a pty pair here, a USB serial line on a bench)."""
        self.short()
        pair = canbus.PtyPair(self.tty_peer, self.tty_host)
        try:
            bridge = subprocess.Popen(
                [TCRIG, "bridge", "-c", self.rig, "--sim", "--speed", "max", "--slcan",
                 self.tty_peer, "--baud", "921600"], stdout=subprocess.PIPE,
                stderr=subprocess.PIPE, text=True)
            p = run(["run", "-c", self.rig, "--speed", "max", "-o", self.path("tty.h5")],
                    check=0)
            _out, berr = bridge.communicate(timeout=60)
        finally:
            pair.close()
        self.assertEqual(bridge.returncode, 0, berr)
        self.assertIn("193 scans, 193 sent whole", berr)
        self.assertIn("phase done", p.stderr)
        with h5py.File(self.path("tty.h5"), "r") as f:
            self.assertEqual(len(f["acq/time"]), SHORT_SCANS)
            self.assertEqual(int(np.sum(f["acq/status"][()] != 0)), 0)

    def test_the_run_follows_a_bridge_at_a_scaled_speed(self):
        self.short()
        bridge = subprocess.Popen(
            [TCRIG, "bridge", "-c", self.rig, "--sim", "--speed", "40", "--slcan", self.tty_host,
             "--pty", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for _ in range(200):
            if os.path.lexists(self.tty_host):
                break
            time.sleep(0.01)
        t0 = time.monotonic()
        p = run(["run", "-c", self.rig, "--speed", "40", "-o", self.path("scaled.h5")], check=0)
        wall = time.monotonic() - t0
        bridge.communicate(timeout=60)
        self.assertGreater(wall, 192 / 40 * 0.8)  # it took the scaled time, not less
        with h5py.File(self.path("scaled.h5"), "r") as f:
            t = f["acq/time"][()]
            # the first scan is dated when it arrived, on the 1 s grid: 0 or 1 s
            self.assertIn(len(t), (SHORT_SCANS - 1, SHORT_SCANS))
            self.assertLessEqual(t[0], 1.0)
            np.testing.assert_allclose(np.diff(t), 1.0)
            self.assertEqual(int(np.sum(f["acq/status"][()] != 0)), 0)
        self.assertIn("phase done", p.stderr)


class CandumpReplayTest(BusTest):
    """Logs as can-utils' candump -l writes them, replayed to the expected session."""

    def write_log(self, name, digits=6, extras=True):
        t = 1436509052.25
        lines = []
        expect = {}
        lines.append(canbus.candump_line(t - 0.5, "can0", 0x701, b"\x00", digits=digits))
        for c in range(SHORT_SCANS):
            tc = t + c
            counts = counts_of(c)
            skip = (6,) if c == 20 else ()
            for k, (ident, data) in enumerate(canbus.scan_frames(c, counts, skip=skip)):
                lines.append(canbus.candump_line(tc + k * 1.3e-4, "can0", ident, data,
                                                 digits=digits))
            expect[c] = (counts, skip)
            if extras and c == 30:
                lines.append("DROPCOUNT: dropped 2 CAN frames on 'can0' socket (total drops 2)\n")
                lines.append(canbus.candump_line(tc + 0.3, "can0", 0x18FEF100, b"\x11\x22",
                                                 ext=True, digits=digits))
                lines.append(canbus.candump_line(tc + 0.31, "can0", 0x701, b"", rtr=True,
                                                 digits=digits))
                lines.append(canbus.candump_line(tc + 0.32, "can0", 0x123, b"\0" * 5, rtr=True,
                                                 digits=digits))
                lines.append("(%010d.%06d) can0 123##1112233\n" % (int(tc), 400000))
                lines.append("(%010d.%06d) can0 20000004#0010000000000000\n" % (int(tc), 450000))
                lines.append("\n")
                lines.append("a line that is no frame\n")
            if c % 10 == 0:
                lines.append(canbus.candump_line(tc + 0.5, "can0", *canbus.heartbeat(),
                                                 digits=digits))
        with open(self.path(name), "w") as f:
            f.writelines(lines)
        return expect, lines

    def check_session(self, path, expect):
        with h5py.File(path, "r") as f:
            t = f["acq/time"][()]
            v = f["acq/values"][()]
            st = f["acq/status"][()]
            off = f["acq/offsets"][()]
            events = " | ".join(e["text"].decode() for e in f["events"][()])
        np.testing.assert_array_equal(t, np.arange(SHORT_SCANS, dtype=float))
        for c, (counts, skip) in expect.items():
            for i, (cid, _k) in enumerate(CHANNELS):
                if cid in skip:
                    self.assertTrue(np.isnan(v[c, i]))
                    self.assertEqual(st[c, i], 1)
                else:
                    self.assertAlmostEqual(v[c, i] + off[i], canbus.engineering(i, counts[i]),
                                           delta=1e-9)
        return events

    def test_candump_log_replays_to_the_expected_session(self):
        self.short()
        expect, lines = self.write_log("bus.log")
        # can-utils itself reads every frame line of it
        frames = [l for l in lines if l.startswith("(")]
        p = subprocess.run(["log2long"], input="".join(frames), capture_output=True, text=True)
        self.assertEqual(len(p.stdout.splitlines()), len(frames))
        self.assertIn("18FEF100   [2]  11 22", p.stdout)
        self.assertIn("701   [0]  remote request", p.stdout)
        self.assertIn("123   [5]  remote request", p.stdout)
        r = run(["replay", self.path("bus.log"), "--fast", "-c", self.rig], check=0)
        self.assertTrue(os.path.exists(self.path("bus.h5")))  # the log's name with .h5
        events = self.check_session(self.path("bus.h5"), expect)
        self.assertIn("CAN FD frames in the log; skipped and counted", events)
        self.assertIn("CAN error frame: receive passive", events)
        self.assertIn("frames with an id the bridge does not use (first: 18FEF100#1122)", events)
        self.assertIn("scan 20 at 20 s: no frame for T-composite", events)
        self.assertRegex(r.stderr, r"1 CAN FD frames skipped, 1 DROPCOUNT lines \(2 frames\), "
                                   r"2 lines ignored, 0 bad")
        self.assertIn("bus.log:314: candump dropped 2 frames on 'can0' (total drops 2)", events)
        with h5py.File(self.path("bus.h5"), "r") as f:
            # no chamber in a bus log; the air is the T-air channel's
            self.assertEqual(len(f["chamber/time"]), 0)
            self.assertEqual(len(f["raw/id"]), len(frames) - 1)  # the FD frame is not kept

    def test_nanosecond_timestamps_and_recorded_pace(self):
        self.short()
        expect, _ = self.write_log("ns.log", digits=9, extras=False)
        t0 = time.monotonic()
        run(["replay", self.path("ns.log"), "--speed", "100", "-c", self.rig, "-o",
             self.path("ns.h5"), "--quiet"], check=0)
        wall = time.monotonic() - t0
        self.assertGreater(wall, 192 / 100 * 0.8)  # at the recorded pace, times 100
        self.check_session(self.path("ns.h5"), expect)


class BadInputTest(BusTest):
    """Truncated lines, wrong lengths, bad hex, other nodes, floods of garbage: counted,
    reported, and the good data around them kept."""

    def test_a_log_full_of_bad_lines(self):
        self.short()
        rnd = random.Random(9)
        good = {}
        lines = []
        for c in range(SHORT_SCANS):
            counts = counts_of(c)
            good[c] = counts
            for ident, data in canbus.scan_frames(c, counts):
                lines.append(canbus.candump_line(1000 + c + 0.001, "can0", ident, data))
            full = lines[-1]
            lines += [full[:rnd.randrange(1, len(full) - 1)] + "\n",       # truncated
                      "(%d.00000) can0 181#00\n" % (1000 + c),             # 5 fractional digits
                      "(%d.000000) can0 181#0000000040\n" % (1000 + c),    # SCAN of 5 bytes
                      "(%d.000000) can0 281#ZZ\n" % (1000 + c),            # bad hex
                      "(%d.000000) can0 382#0102\n" % (1000 + c),          # another node's id
                      "(%d.000000) can0 182#0100000040420F00\n" % (1000 + c)]
            if c % 20 == 0:  # a flood of garbage
                lines += ["(" + "".join(chr(rnd.randrange(32, 127)) for _ in range(60)) + "\n"
                          for _ in range(500)]
        with open(self.path("bad.log"), "w") as f:
            f.writelines(lines)
        r = run(["replay", self.path("bad.log"), "--fast", "-c", self.rig, "-o",
                 self.path("bad.h5"), "--quiet"], check=0)
        with h5py.File(self.path("bad.h5"), "r") as f:
            v = f["acq/values"][()]
            off = f["acq/offsets"][()]
            self.assertEqual(len(v), SHORT_SCANS)
            for c, counts in good.items():
                for i in range(len(CHANNELS)):
                    self.assertAlmostEqual(v[c, i] + off[i], canbus.engineering(i, counts[i]),
                                           delta=1e-9)
            events = " | ".join(e["text"].decode() for e in f["events"][()])
            self.assertLess(len(f["events"]), 100)  # counted and summed up, not one per line
        bad = int(re.search(r"lines ignored, (\d+) bad", r.stderr).group(1))
        self.assertGreaterEqual(bad, SHORT_SCANS * 2 + 10 * 500 * 0.9)
        self.assertRegex(events, r"bad\.log:11: bad line: ")  # the first, with its line
        self.assertRegex(events, r"\d+ more bad lines since")
        self.assertIn("bad SCAN frame 181#0000000040: wrong length", events)
        self.assertIn("frames of node 2 on the bus", events)
        self.assertIn("frames with an id the bridge does not use (first: 382#0102)", events)

    def test_files_that_are_not_logs_are_refused_clearly(self):
        p = run(["replay", self.path("nope.log")], check=2)
        self.assertIn("nope.log: No such file or directory", p.stderr)
        open(self.path("empty.log"), "w").close()
        p = run(["replay", self.path("empty.log")], check=2)
        self.assertIn("empty.log: empty file", p.stderr)
        with open(self.path("junk.bin"), "wb") as f:
            f.write(bytes(random.Random(1).randrange(256) for _ in range(5000)))
        p = run(["replay", self.path("junk.bin")], check=2)
        self.assertIn("neither a tcrig session (HDF5) nor a candump log", p.stderr)
        run(["run", "--sim", "--speed", "max", "--final", "0", "-c", self.rig, "-o",
             self.path("s.h5"), "--quiet"], check=0)
        # a session replays (issue 8); its --check needs the expected results beside it
        p = run(["replay", self.path("s.h5"), "--check"], check=2)
        self.assertIn("s.h5.expected.json: no expected results for this session", p.stderr)
        with open(self.path("ok.log"), "w") as f:
            f.write(canbus.candump_line(1.0, "can0", *canbus.heartbeat()))
        p = run(["replay", self.path("ok.log"), "--check"], check=2)
        self.assertIn("--check, --update and --json compare a session replay", p.stderr)
        p = run(["replay", self.path("ok.log"), "--fast", "--speed", "3"], check=2)
        self.assertIn("--speed and --fast exclude each other", p.stderr)

    def test_bad_driver_configuration_names_file_and_line(self):
        self.edit("rig.conf", "reconnect_s = 30.0;", "reconnect_s = 30.0; ttyy = 1;")
        p = run(["run", "-c", self.rig, "--speed", "max", "-o", self.path("x.h5")], check=2)
        line = self.line_of("rig.conf", "ttyy")
        self.assertIn("rig.conf:%d: rig.slcan.ttyy: unknown setting" % line, p.stderr)
        self.edit("rig.conf", " ttyy = 1;", "")
        self.edit("rig.conf", "bitrate = 1000000;", "bitrate = 123456;")
        p = run(["run", "-c", self.rig, "--speed", "max", "-o", self.path("x.h5")], check=2)
        self.assertRegex(p.stderr, r"rig.conf:\d+: rig.slcan.bitrate: expected one of slcan's "
                                   r"bit rates .* got 123456")
        self.edit("rig.conf", "bitrate = 123456;", "bitrate = 1000000;")
        self.edit("rig.conf", "node_id = 1;", "node_id = 200;")
        p = run(["run", "-c", self.rig, "--speed", "max", "-o", self.path("x.h5")], check=2)
        self.assertRegex(p.stderr, r"rig.conf:\d+: rig.bridge.node_id: expected a number in "
                                   r"\[1, 127\]")
        self.edit("rig.conf", "node_id = 200;", "node_id = 1;")
        p = run(["run", "-c", self.rig, "--speed", "max", "-o", self.path("x.h5")], check=2)
        self.assertIn("slcan: %s: No such file or directory" % self.tty_host, p.stderr)
        self.assertFalse(os.path.exists(self.path("x.h5")))
        p = run(["bridge", "-c", self.rig, "--slcan", self.tty_host], check=2)
        self.assertIn("the host build has no link to a real DM-YB1820", p.stderr)
        p = run(["bridge", "-c", self.rig, "--sim", "--slcan", "a", "--can", "b"], check=2)
        self.assertIn("give one of --slcan TTY or --can IFACE", p.stderr)


def have_af_can():
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
        return True
    except (OSError, AttributeError):
        return False


class SocketCanTest(BusTest):
    @unittest.skipIf(have_af_can(), "this kernel has AF_CAN: the refusal is not what happens")
    def test_without_af_can_the_run_says_why(self):
        self.edit("rig.conf", 'source = "slcan";', 'source = "socketcan";')
        p = run(["run", "-c", self.rig, "--speed", "max", "-o", self.path("x.h5")], check=2)
        self.assertIn("socketcan: this kernel has no SocketCAN (AF_CAN)", p.stderr)
        print("\nSocketCAN: no AF_CAN in this kernel; the run refuses clearly; the vcan0 test "
              "is skipped", flush=True)

    @unittest.skipUnless(have_af_can() and os.path.exists("/sys/class/net/vcan0"),
                         "no AF_CAN in this kernel, or no vcan0 interface: SocketCAN runs are "
                         "tested where they exist (modprobe vcan; ip link add dev vcan0 type "
                         "vcan; ip link set up vcan0)")
    def test_bridge_on_vcan0_into_a_socketcan_run(self):  # pragma: no cover - needs AF_CAN
        self.short()
        self.edit("rig.conf", 'source = "slcan";', 'source = "socketcan";')
        self.edit("rig.conf", 'iface = "can0";', 'iface = "vcan0";')
        live = self.start_run(out="vcan.h5")
        time.sleep(0.3)
        run(["bridge", "-c", self.rig, "--sim", "--speed", "max", "--can", "vcan0",
             "--linger", "0", "--quiet"], check=0)
        out, err = live.communicate(timeout=120)
        self.assertEqual(live.returncode, 0, err)
        with h5py.File(self.path("vcan.h5"), "r") as f:
            self.assertEqual(len(f["acq/time"]), SHORT_SCANS)


class FirmwareTest(unittest.TestCase):
    def test_the_firmware_objects_use_no_heap_and_no_stdio(self):
        """fw_bridge.c and fw_bus.c are the board's code: nothing but memset/memcpy from libc."""
        for obj in ("fw_bridge.o", "fw_bus.o"):
            path = os.path.join(ROOT, "build", "rel", "firmware-io", obj)
            p = subprocess.run(["nm", "-u", path], capture_output=True, text=True, check=True)
            undefined = {l.split()[-1] for l in p.stdout.splitlines() if l.strip()}
            self.assertLessEqual(undefined - {"fwbus_decode", "fwbus_encode_scan",
                                              "fwbus_encode_chan", "fwbus_encode_bootup",
                                              "fwbus_encode_heartbeat", "fwbus_encode_emcy"},
                                 {"memset", "memcpy", "memmove"}, obj)


if __name__ == "__main__":
    unittest.main()
