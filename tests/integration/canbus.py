"""Helpers for the bus tests: the bridge protocol of firmware-io/PROTOCOL.md written again here in
Python from the spec (so that the tests check the C code against the document, not against
itself), candump's log format as can-utils writes it, a linked pair of pseudo-terminals (what
socat's `pty,link=` gives), and a short test program."""
import os
import select
import struct
import threading
import tty

NODE = 1
FN_EMCY, FN_SCAN, FN_CHAN, FN_HB = 0x080, 0x180, 0x280, 0x700
NO_VALUE = -2 ** 31
ST_NOVALUE, ST_OVERRANGE, ST_OPEN, ST_FAULT = 1, 2, 4, 8
UNIT_STRAIN, UNIT_TEMP = 0, 1

# the default channels of config/rig.conf: (id, kind); ids are the bus channel numbers
CHANNELS = [(0, "strain"), (1, "strain"), (2, "strain"), (3, "strain"), (4, "strain"),
            (5, "temperature"), (6, "temperature"), (7, "temperature"), (8, "temperature")]


def scan_frame(counter, period_us=1000000, node=NODE):
    return (FN_SCAN + node, struct.pack("<II", counter, period_us))


def chan_frame(counter, channel, value, status=0, unit=UNIT_STRAIN, last=False, node=NODE):
    b3 = status | unit << 4 | (0x40 if last else 0)
    return (FN_CHAN + node, struct.pack("<HBBi", counter & 0xFFFF, channel, b3,
                                        NO_VALUE if status else value))


def heartbeat(state=5, nch=9, flags=0, tec=0, rec=0, dropped=0, node=NODE):
    return (FN_HB + node, struct.pack("<BBBBBBH", state, 1, nch, flags, tec, rec, dropped))


def bootup(node=NODE):
    return (FN_HB + node, b"\x00")


def scan_frames(counter, counts, status=None, skip=()):
    """SCAN + CHAN frames of one scan; counts[i]: channel i's value in bus counts (0.01 µε or
    0.001 °C); status[i]: its status bits; skip: channel ids whose frame is lost."""
    out = [scan_frame(counter)]
    for i, (cid, kind) in enumerate(CHANNELS):
        if cid in skip:
            continue
        out.append(chan_frame(counter, cid, counts[i], (status or {}).get(i, 0),
                              UNIT_STRAIN if kind == "strain" else UNIT_TEMP,
                              last=i == len(CHANNELS) - 1))
    return out


def engineering(i, count):
    """A channel's value in µε or °C from bus counts."""
    return count / (100.0 if CHANNELS[i][1] == "strain" else 1000.0)


# ---- candump -l -------------------------------------------------------------------------------

def candump_line(t, iface, can_id, data, ext=False, rtr=False, digits=6):
    """One line exactly as candump -l writes it (lib.c's compact notation)."""
    sec = int(t)
    frac = int(round((t - sec) * 10 ** digits))
    ident = "%08X" % can_id if ext else "%03X" % can_id
    body = ("R%d" % len(data) if data else "R") if rtr else data.hex().upper()
    return "(%010d.%0*d) %s %s#%s\n" % (sec, digits, frac, iface, ident, body)


def parse_candump(path):
    """[(t, id, data)] of the frame lines of a candump log (standard ids only here; RTR frames
    get data None)."""
    out = []
    with open(path) as f:
        for line in f:
            if not line.startswith("("):
                continue
            ts, _iface, frame = line.split()[:3]
            ident, _, body = frame.partition("#")
            if body.startswith("#"):
                continue
            data = None if body.startswith("R") else bytes.fromhex(body)
            out.append((float(ts.strip("()")), int(ident, 16), data))
    return out


# ---- a linked pair of pseudo-terminals --------------------------------------------------------

class PtyPair:
    """Two pseudo-terminals whose masters are joined by a thread: what is written on one slave
    is read on the other. Each end is reached by a symlink (a and b), like socat's
    `pty,raw,echo=0,link=PATH`; `replug_b` replaces b's pty by a new one (a USB adapter
    unplugged and plugged in again)."""

    def __init__(self, a, b):
        self.a, self.b = a, b
        self.stop = False
        self.ma, self.sa = self._pty(a)
        self.mb, self.sb = self._pty(b)
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    @staticmethod
    def _pty(link):
        m, s = os.openpty()
        tty.setraw(s)  # no echo, no line discipline, before anyone opens it
        os.set_blocking(m, False)
        if os.path.lexists(link):
            os.unlink(link)
        os.symlink(os.ttyname(s), link)
        return m, s

    def _run(self):
        while not self.stop:
            with self.lock:
                ma, mb = self.ma, self.mb
            fds = [fd for fd in (ma, mb) if fd is not None]
            try:
                r, _, _ = select.select(fds, [], [], 0.05)
            except (OSError, ValueError):
                continue
            for src in r:
                dst = mb if src == ma else ma
                try:
                    data = os.read(src, 65536)
                except OSError:
                    continue
                if dst is None:
                    continue
                buf = data
                while buf:
                    try:
                        n = os.write(dst, buf)
                        buf = buf[n:]
                    except BlockingIOError:
                        select.select([], [dst], [], 0.05)
                    except OSError:
                        break

    def unplug_b(self):
        with self.lock:
            mb, sb = self.mb, self.sb
            self.mb = self.sb = None
        os.close(mb)
        os.close(sb)
        os.unlink(self.b)

    def replug_b(self):
        m, s = self._pty(self.b)
        with self.lock:
            self.mb, self.sb = m, s

    def close(self):
        self.stop = True
        self.thread.join()
        for fd in (self.ma, self.sa, self.mb, self.sb):
            if fd is not None:
                os.close(fd)
        for p in (self.a, self.b):
            if os.path.lexists(p):
                os.unlink(p)


SHORT_PROGRAM = """program = {
  name = "short";
  initial_C = 10.0;
  initial_hold_h = 0.01;   # 36 s
  ramp_C_per_h = -30.0;    # 10 -> 9 °C in 120 s
  final_C = 9.0;
  final_hold_h = 0.01;     # 36 s: 192 s in all
};
"""
SHORT_SCANS = 193  # 0 .. 192 s at 1 Hz
