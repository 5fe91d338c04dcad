"""A temperature controller on Modbus, for the tests: pymodbus (Debian's python3-pymodbus 3.0)
serves the registers of one controller preset over TCP on 127.0.0.1 or RTU on a serial line
(a pseudo-terminal), in front of a simulated chamber whose air follows the set point with a
first-order lag and a cooling power limit. Its clock is wall time x --speed, the speed tcrig
runs at, so the plant moves as fast as the test's session time.

Faults, triggered by the set points it receives (so that they fall at the same point of the
program whatever the start-up delay):
  --silent-below X --silent-for S   once a set point <= X arrives, answer nothing for S s
  --bad-pv-below Y --bad-pv-count N once a set point <= Y arrives, the next N process value
                                    replies carry an impossible value (3000 °C)

Every set point written, every read of the process value and every fault goes to --log as one
JSON object a line: {"t": peer time s, "kind": "sp"|"pv"|"silent_start"|..., "value": ...}.
Prints "ready PORT" (TCP) or "ready" (RTU) on stdout once it serves.

The register maps below are written from the controllers' manuals (the same sources as
drivers/chamber_modbus/protocol.c cites), not from tcrig's tables.
"""
import argparse
import asyncio
import json
import math
import struct
import sys
import time

from pymodbus.datastore import ModbusServerContext, ModbusSlaveContext
from pymodbus.exceptions import NoSuchSlaveException
from pymodbus.framer.rtu_framer import ModbusRtuFramer
from pymodbus.server.async_io import ModbusSerialServer, ModbusTcpServer

# name: (setpoint, pv, output, output_cool, sp_lo, sp_hi, kind, scale, default word order)
PRESETS = {
    "watlow-f4t": dict(sp=2782, pv=2820, out=2808, out_cool=None, lo=2774, hi=2776,
                       kind="float", scale=1.0, order="CDAB"),
    "watlow-f4": dict(sp=300, pv=100, out=103, out_cool=107, lo=602, hi=603,
                      kind="int16", scale=0.1, out_scale=0.01),
    "eurotherm-3000": dict(sp=26, pv=1, out=4, out_cool=None, lo=None, hi=None,
                           kind="int16", scale=0.1, out_scale=0.1, need={276: 1}),
    "omron-e5cc": dict(sp=0x2103, pv=0x2000, out=0x2004, out_cool=0x2005, lo=None, hi=None,
                       kind="int16", scale=0.1, out_scale=0.1, need={0x0000: 0x0001}),
}


def float_words(v, order):
    b = struct.pack(">f", v)
    hi, lo = struct.unpack(">HH", b)
    swap = lambda w: ((w & 0xFF) << 8) | (w >> 8)
    return {"ABCD": [hi, lo], "CDAB": [lo, hi], "BADC": [swap(hi), swap(lo)],
            "DCBA": [swap(lo), swap(hi)]}[order]


def words_float(w, order):
    swap = lambda x: ((x & 0xFF) << 8) | (x >> 8)
    hi, lo = {"ABCD": (w[0], w[1]), "CDAB": (w[1], w[0]), "BADC": (swap(w[0]), swap(w[1])),
              "DCBA": (swap(w[1]), swap(w[0]))}[order]
    return struct.unpack(">f", struct.pack(">HH", hi, lo))[0]


class Plant:
    """Chamber air: first-order lag tau toward the set point, rate limited by the power."""

    def __init__(self, speed, initial, tau, max_cool, max_heat):
        self.speed, self.tau = speed, tau
        self.cool, self.heat = max_cool / 3600.0, max_heat / 3600.0
        self.air = self.sp = initial
        self.t0 = time.monotonic()
        self.t = 0.0

    def now(self):
        return (time.monotonic() - self.t0) * self.speed

    def advance(self):
        t = self.now()
        while self.t < t:
            dt = min(1.0, t - self.t)
            target = self.sp + (self.air - self.sp) * math.exp(-dt / self.tau)
            r = max(-self.cool, min(self.heat, (target - self.air) / dt))
            self.air += r * dt
            self.last_rate = r
            self.t += dt
        return self.air

    def output(self):
        r = getattr(self, "last_rate", 0.0)
        return 100.0 * (r / self.cool if r < 0 else r / self.heat)


class Controller(ModbusSlaveContext):
    """The controller's registers: holding registers read and written through the plant."""

    def __init__(self, args, plant, log):
        super().__init__(zero_mode=True)
        self.p = PRESETS[args.preset]
        self.order = args.word_order or self.p.get("order", "ABCD")
        self.plant, self.log, self.args = plant, log, args
        self.regs = {}
        self.seen = set()  # (address, value) ever written: the operation commands received
        self.silent_until = None
        self.silent_done = False
        self.bad_left = None
        self.put(self.p["sp"], plant.sp)
        if self.p["lo"] is not None:
            self.put(self.p["lo"], args.sp_lo)
            self.put(self.p["hi"], args.sp_hi)

    def words(self):
        return 2 if self.p["kind"] == "float" else 1

    def enc(self, v, scale=None):
        if self.p["kind"] == "float":
            return float_words(v, self.order)
        raw = int(round(v / (scale or self.p["scale"])))
        return [raw & 0xFFFF]

    def dec(self, w):
        if self.p["kind"] == "float":
            return words_float(w, self.order)
        raw = w[0] - 0x10000 if w[0] & 0x8000 else w[0]
        return raw * self.p["scale"]

    def put(self, addr, v, scale=None):
        for i, w in enumerate(self.enc(v, scale)):
            self.regs[addr + i] = w

    def record(self, kind, value=None):
        self.log.write(json.dumps({"t": self.plant.now(), "kind": kind, "value": value}) + "\n")
        self.log.flush()

    def silent(self):
        if self.silent_until is None:
            return False
        if self.plant.now() < self.silent_until:
            return True
        self.silent_until = None
        self.record("silent_end")
        return False

    def validate(self, fc_as_hex, address, count=1):
        return 0 <= address and address + count <= 0x10000

    def getValues(self, fc_as_hex, address, count=1):
        p = self.p
        air = self.plant.advance()
        if address == p["pv"]:
            if self.bad_left:
                self.bad_left -= 1
                self.record("bad_pv", 3000.0)
                self.put(p["pv"], 3000.0)
            else:
                self.put(p["pv"], air)
                self.record("pv", air)
        if p["out"] is not None and address == p["out"]:
            out = self.plant.output()
            if p["out_cool"] is None:
                self.put(p["out"], out, p.get("out_scale"))
            else:
                self.put(p["out"], max(out, 0), p.get("out_scale"))
                self.put(p["out_cool"], max(-out, 0), p.get("out_scale"))
        return [self.regs.get(address + i, 0) for i in range(count)]

    def setValues(self, fc_as_hex, address, values):
        p = self.p
        self.plant.advance()
        if address == p["sp"]:
            for a, v in p.get("need", {}).items():
                if (a, v) not in self.seen:
                    raise ValueError("set point written before register %d = %d" % (a, v))
        for i, v in enumerate(values):
            self.regs[address + i] = v
            self.seen.add((address + i, v))
        if address == p["sp"] and len(values) >= self.words():
            sp = self.dec(values)
            self.plant.sp = sp
            self.record("sp", sp)
            a = self.args
            if a.silent_below is not None and not self.silent_done and sp <= a.silent_below:
                self.silent_done = True
                self.silent_until = self.plant.now() + a.silent_for
                self.record("silent_start", sp)
            if a.bad_pv_below is not None and self.bad_left is None and sp <= a.bad_pv_below:
                self.bad_left = a.bad_pv_count


class Server(ModbusServerContext):
    """One controller; while it is silent, it is not there at all (no reply)."""

    def __init__(self, ctl):
        super().__init__(slaves=ctl, single=True)
        self.ctl = ctl

    def __getitem__(self, slave):
        if self.ctl.silent():
            raise NoSuchSlaveException("silent")
        return self.ctl


async def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", required=True, choices=sorted(PRESETS))
    ap.add_argument("--tcp")
    ap.add_argument("--rtu")
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--initial", type=float, default=10.0)
    ap.add_argument("--tau", type=float, default=300.0)
    ap.add_argument("--max-cool", type=float, default=30.0)
    ap.add_argument("--max-heat", type=float, default=60.0)
    ap.add_argument("--sp-lo", type=float, default=-40.0)
    ap.add_argument("--sp-hi", type=float, default=60.0)
    ap.add_argument("--word-order")
    ap.add_argument("--silent-below", type=float)
    ap.add_argument("--silent-for", type=float, default=600.0)
    ap.add_argument("--bad-pv-below", type=float)
    ap.add_argument("--bad-pv-count", type=int, default=3)
    ap.add_argument("--log", required=True)
    a = ap.parse_args()
    log = open(a.log, "w", encoding="utf-8")
    plant = Plant(a.speed, a.initial, a.tau, a.max_cool, a.max_heat)
    ctx = Server(Controller(a, plant, log))
    if a.tcp:
        host, port = a.tcp.rsplit(":", 1)
        server = ModbusTcpServer(ctx, address=(host, int(port)), ignore_missing_slaves=True,
                                 allow_reuse_address=True)
        task = asyncio.create_task(server.serve_forever())
        await server.serving
        port = server.server.sockets[0].getsockname()[1]
        print("ready %d" % port, flush=True)
        await task
    else:
        server = ModbusSerialServer(ctx, framer=ModbusRtuFramer, port=a.rtu, baudrate=19200,
                                    ignore_missing_slaves=True)
        await server.start()
        print("ready", flush=True)
        await server.serve_forever()


if __name__ == "__main__":
    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        sys.exit(0)
