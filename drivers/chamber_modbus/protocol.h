/*
 * protocol.h - the byte level of the Modbus chamber driver: how a temperature controller keeps a
 * set point, a process value and an output in its registers (register maps, one table row per
 * controller), and the codecs between engineering units and 16-bit register words. Nothing
 * here talks to a device; api.c does that with libmodbus.
 *
 * A value occupies one register (int16/uint16, scaled) or two (int32/float32, in one of four
 * word/byte orders). Worked examples, value -> registers as sent on the wire:
 *
 *   float32  -12.5 °C   order "ABCD" (high word first)   -> 0xC148 0x0000
 *   float32  -12.5 °C   order "CDAB" (low word first)    -> 0x0000 0xC148
 *   float32  -12.5 °C   order "BADC" (bytes swapped)     -> 0x48C1 0x0000
 *   float32  -12.5 °C   order "DCBA"                     -> 0x0000 0x48C1
 *   int16    -12.5 °C   scale 0.1 (one decimal)          -> 0xFF83 (-125)
 *   int16     23.45 %   scale 0.01                       -> 0x0929 (2345)
 *   int32    -12.5 °C   scale 0.001, order "ABCD"        -> 0xFFFF 0xCF2C (-12500)
 *
 * Decoding refuses what is not a number (a float NaN or infinity); encoding refuses a value the
 * register cannot hold (an int16 overflow) rather than wrapping it.
 */
#ifndef TC_DRV_CHAMBER_MODBUS_PROTOCOL_H
#define TC_DRV_CHAMBER_MODBUS_PROTOCOL_H

#include <stdint.h>

enum tc_mb_type { TC_MB_INT16, TC_MB_UINT16, TC_MB_INT32, TC_MB_FLOAT32 };

/* Order of the four bytes A B C D (A most significant) of a two-register value on the wire. */
enum tc_mb_order { TC_MB_ABCD, TC_MB_CDAB, TC_MB_BADC, TC_MB_DCBA };

/* One value in the controller's registers. */
struct tc_mb_reg {
	int addr;	     /* zero-based register address (the "relative" address); -1: none */
	enum tc_mb_type type;
	double scale;	     /* engineering value = raw x scale (1 for floats) */
	int input;	     /* 1: an input register (function 04), 0: a holding register (03) */
};

/* A register written once when the driver connects (enable comms writes, select the remote
 * set point, ...). */
struct tc_mb_init {
	int addr;
	uint16_t value;
	const char *why;
};

#define TC_MB_MAX_INIT 4

/* What the driver needs of a controller. */
struct tc_mb_map {
	const char *name;	 /* preset name, as in rig.chamber.modbus.preset */
	const char *description;
	struct tc_mb_reg setpoint; /* where set points are written */
	struct tc_mb_reg readback; /* the controller's own value of the set point it holds */
	struct tc_mb_reg pv;	 /* process value: the chamber's air temperature */
	struct tc_mb_reg output; /* control output, %, -100 (full cooling) .. 100 (full heat) */
	struct tc_mb_reg output_cool; /* a separate cooling output, % (subtracted); addr -1: none */
	struct tc_mb_reg sp_lo, sp_hi; /* the controller's own set point limits; addr -1: none */
	enum tc_mb_order order;	 /* of two-register values */
	struct tc_mb_init init[TC_MB_MAX_INIT];
	int ninit;
};

/* Registers a value of this type occupies (1 or 2). */
int tc_mb_words(enum tc_mb_type t);
/* Raw registers -> engineering value. 0, or -ERANGE when the value is not a number. */
int tc_mb_decode(const struct tc_mb_reg *r, enum tc_mb_order o, const uint16_t *regs,
		 double *out);
/* Engineering value -> raw registers (rounded to the register's resolution). 0, or -ERANGE when
 * the register cannot hold it. */
int tc_mb_encode(const struct tc_mb_reg *r, enum tc_mb_order o, double v, uint16_t *regs);
/* The smallest step the register can express, in engineering units (0 for floats). */
double tc_mb_resolution(const struct tc_mb_reg *r);

/* The presets: NULL-terminated by count. */
int tc_mb_preset_count(void);
const struct tc_mb_map *tc_mb_preset(int i);
const struct tc_mb_map *tc_mb_preset_find(const char *name);

const char *tc_mb_type_name(enum tc_mb_type t);
int tc_mb_type_parse(const char *s, enum tc_mb_type *t);
const char *tc_mb_order_name(enum tc_mb_order o);
int tc_mb_order_parse(const char *s, enum tc_mb_order *o);

#endif
