/*
 * protocol.c - register codecs and the presets of the controllers tcrig knows: where each keeps
 * its set point, process value and output, in which type and scale. Register addresses are the
 * zero-based ("relative") addresses that go into the Modbus frame; each row says where its
 * values come from, and where we are not sure.
 */
#include "protocol.h"

#include <errno.h>
#include <math.h>
#include <string.h>

#define NONE {.addr = -1, .type = TC_MB_INT16, .scale = 1.0}
#define FLOAT(a) {.addr = (a), .type = TC_MB_FLOAT32, .scale = 1.0}
#define INT16(a, s) {.addr = (a), .type = TC_MB_INT16, .scale = (s)}

static const struct tc_mb_map presets[] = {
	/*
	 * Watlow F4T, control loop 1 (loop n: + (n-1) x 160). IEEE floats in two registers; the
	 * F4T's "Modbus Word Order" setting is Low-High by default (CDAB here) and can be set to
	 * High-Low (ABCD): rig.chamber.modbus.word_order follows it. Addresses from Watlow's F4T
	 * Setup and Operations User's Guide, chapter 6 (Modbus relative addresses, control loop
	 * class), as Espec's ChamberConnectLibrary also uses them: closed-loop set point 2782,
	 * working set point 2810, process value 2820, loop power 2808 (-100..100 %), set point
	 * low/high limits 2774/2776.
	 */
	{
		.name = "watlow-f4t",
		.description = "Watlow F4T, loop 1: float set point and process value",
		.setpoint = FLOAT(2782),
		.readback = FLOAT(2782),
		.pv = FLOAT(2820),
		.output = FLOAT(2808),
		.output_cool = NONE,
		.sp_lo = FLOAT(2774),
		.sp_hi = FLOAT(2776),
		.order = TC_MB_CDAB,
	},
	/*
	 * Watlow Series F4 (ramping controller), channel 1. Signed 16-bit integers with the input's
	 * implied decimals (register 606, "decimal 1": 0 whole, 1 tenths, 2 hundredths; tenths
	 * assumed here, rig.chamber.modbus.decimals overrides). From the F4 User's Manual Modbus
	 * register list, as Espec's ChamberConnectLibrary reads them: input 1 value 100, static
	 * set point 1 300, output 1A power 103 and 1B power 107 in hundredths of a percent, input 1
	 * range low/high 602/603. Not sure: that 1B is the cooling output on every chamber (it is
	 * on the usual heat/cool chamber wiring); the driver reports 1A - 1B.
	 */
	{
		.name = "watlow-f4",
		.description = "Watlow Series F4, channel 1: scaled 16-bit integers",
		.setpoint = INT16(300, 0.1),
		.readback = INT16(300, 0.1),
		.pv = INT16(100, 0.1),
		.output = INT16(103, 0.01),
		.output_cool = INT16(107, 0.01),
		.sp_lo = INT16(602, 0.1),
		.sp_hi = INT16(603, 0.1),
		.order = TC_MB_ABCD,
	},
	/*
	 * Eurotherm 3200 series (3216, 3208, 3204). Scaled 16-bit integers at the display's
	 * resolution (one decimal assumed; rig.chamber.modbus.decimals overrides). From the
	 * 3200 Series manual HA028651, 15.5 "Parameter Modbus Addresses": PV.IN 1, WRK.OP 4,
	 * WKG.SP 5, Rm.SP 26. The manual warns not to stream changing values to TG.SP (2) or SP1
	 * (24): they live in memory rated for 100 000 writes. A streamed ramp at one set point every
	 * 2 s is 16 000 writes a test, so the preset writes the remote (comms) set point Rm.SP, which
	 * is selected by address 276. Not sure: the value 1 for "remote" at 276 (the manual's
	 * wording is "remote setpoint selection"), and the scale of WRK.OP (one decimal assumed).
	 */
	{
		.name = "eurotherm-3000",
		.description = "Eurotherm 3200 series: remote (comms) set point, scaled integers",
		.setpoint = INT16(26, 0.1),
		.readback = INT16(26, 0.1),
		.pv = INT16(1, 0.1),
		.output = INT16(4, 0.1),
		.output_cool = NONE,
		.sp_lo = NONE,
		.sp_hi = NONE,
		.order = TC_MB_ABCD,
		.init = {{276, 1, "select the remote (comms) set point"}},
		.ninit = 1,
	},
	/*
	 * Omron E5CC, two-byte mode (16-bit signed values at the sensor's resolution; a Pt100 or a
	 * thermocouple set to 0.1 °C gives tenths). From the E5@C Communications Manual (H175),
	 * 5-1 "Variable Area": PV 0x2000, internal set point 0x2002, MV heating 0x2004 and MV
	 * cooling 0x2005 (0.1 %), set point 0x2103; and 4-4-3 "Operation Command" (function 06 to
	 * address 0x0000, command code in the high byte): 0x0001 communications writing ON, 0x0401
	 * write mode RAM, so that streamed set points do not wear the EEPROM. Not sure: the SP
	 * limit addresses, so the preset does not read them.
	 */
	{
		.name = "omron-e5cc",
		.description = "Omron E5CC, two-byte mode: scaled 16-bit integers",
		.setpoint = INT16(0x2103, 0.1),
		.readback = INT16(0x2103, 0.1),
		.pv = INT16(0x2000, 0.1),
		.output = INT16(0x2004, 0.1),
		.output_cool = INT16(0x2005, 0.1),
		.sp_lo = NONE,
		.sp_hi = NONE,
		.order = TC_MB_ABCD,
		.init = {{0x0000, 0x0001, "communications writing on"},
			 {0x0000, 0x0401, "write mode RAM (no EEPROM wear)"}},
		.ninit = 2,
	},
};

int tc_mb_preset_count(void)
{
	return (int)(sizeof(presets) / sizeof(presets[0]));
}

const struct tc_mb_map *tc_mb_preset(int i)
{
	return i >= 0 && i < tc_mb_preset_count() ? &presets[i] : NULL;
}

const struct tc_mb_map *tc_mb_preset_find(const char *name)
{
	for (int i = 0; i < tc_mb_preset_count(); i++)
		if (strcmp(presets[i].name, name) == 0)
			return &presets[i];
	return NULL;
}

static const char *const type_names[] = {"int16", "uint16", "int32", "float32"};
static const char *const order_names[] = {"ABCD", "CDAB", "BADC", "DCBA"};

const char *tc_mb_type_name(enum tc_mb_type t)
{
	return (unsigned)t < 4 ? type_names[t] : "?";
}

int tc_mb_type_parse(const char *s, enum tc_mb_type *t)
{
	for (int i = 0; i < 4; i++)
		if (strcmp(s, type_names[i]) == 0)
			return (*t = (enum tc_mb_type)i), 0;
	return -EINVAL;
}

const char *tc_mb_order_name(enum tc_mb_order o)
{
	return (unsigned)o < 4 ? order_names[o] : "?";
}

int tc_mb_order_parse(const char *s, enum tc_mb_order *o)
{
	for (int i = 0; i < 4; i++)
		if (strcmp(s, order_names[i]) == 0)
			return (*o = (enum tc_mb_order)i), 0;
	/* Watlow's own names for its word order setting */
	if (strcmp(s, "high-low") == 0)
		return (*o = TC_MB_ABCD), 0;
	if (strcmp(s, "low-high") == 0)
		return (*o = TC_MB_CDAB), 0;
	return -EINVAL;
}

int tc_mb_words(enum tc_mb_type t)
{
	return t == TC_MB_INT32 || t == TC_MB_FLOAT32 ? 2 : 1;
}

static uint16_t swap_bytes(uint16_t w)
{
	return (uint16_t)((w << 8) | (w >> 8));
}

/* Two wire registers -> the 32-bit value ABCD. */
static uint32_t join32(enum tc_mb_order o, const uint16_t *r)
{
	uint16_t hi, lo;

	switch (o) {
	case TC_MB_CDAB:
		hi = r[1], lo = r[0];
		break;
	case TC_MB_BADC:
		hi = swap_bytes(r[0]), lo = swap_bytes(r[1]);
		break;
	case TC_MB_DCBA:
		hi = swap_bytes(r[1]), lo = swap_bytes(r[0]);
		break;
	default:
		hi = r[0], lo = r[1];
	}
	return (uint32_t)hi << 16 | lo;
}

static void split32(enum tc_mb_order o, uint32_t v, uint16_t *r)
{
	uint16_t hi = (uint16_t)(v >> 16), lo = (uint16_t)v;

	switch (o) {
	case TC_MB_CDAB:
		r[0] = lo, r[1] = hi;
		break;
	case TC_MB_BADC:
		r[0] = swap_bytes(hi), r[1] = swap_bytes(lo);
		break;
	case TC_MB_DCBA:
		r[0] = swap_bytes(lo), r[1] = swap_bytes(hi);
		break;
	default:
		r[0] = hi, r[1] = lo;
	}
}

int tc_mb_decode(const struct tc_mb_reg *r, enum tc_mb_order o, const uint16_t *regs,
		 double *out)
{
	uint32_t u;
	float f;

	switch (r->type) {
	case TC_MB_INT16:
		*out = (int16_t)regs[0] * r->scale;
		return 0;
	case TC_MB_UINT16:
		*out = regs[0] * r->scale;
		return 0;
	case TC_MB_INT32:
		*out = (int32_t)join32(o, regs) * r->scale;
		return 0;
	case TC_MB_FLOAT32:
		u = join32(o, regs);
		memcpy(&f, &u, sizeof(f));
		if (!isfinite(f))
			return -ERANGE;
		*out = (double)f * r->scale;
		return 0;
	}
	return -EINVAL;
}

int tc_mb_encode(const struct tc_mb_reg *r, enum tc_mb_order o, double v, uint16_t *regs)
{
	double raw;
	uint32_t u;
	float f;

	if (!isfinite(v) || r->scale == 0)
		return -ERANGE;
	raw = v / r->scale;
	switch (r->type) {
	case TC_MB_INT16:
		raw = nearbyint(raw);
		if (raw < INT16_MIN || raw > INT16_MAX)
			return -ERANGE;
		regs[0] = (uint16_t)(int16_t)raw;
		return 0;
	case TC_MB_UINT16:
		raw = nearbyint(raw);
		if (raw < 0 || raw > UINT16_MAX)
			return -ERANGE;
		regs[0] = (uint16_t)raw;
		return 0;
	case TC_MB_INT32:
		raw = nearbyint(raw);
		if (raw < INT32_MIN || raw > INT32_MAX)
			return -ERANGE;
		split32(o, (uint32_t)(int32_t)raw, regs);
		return 0;
	case TC_MB_FLOAT32:
		if (fabs(raw) > 3.4e38)
			return -ERANGE;
		f = (float)raw;
		memcpy(&u, &f, sizeof(u));
		split32(o, u, regs);
		return 0;
	}
	return -EINVAL;
}

double tc_mb_resolution(const struct tc_mb_reg *r)
{
	return r->type == TC_MB_FLOAT32 ? 0.0 : fabs(r->scale);
}
