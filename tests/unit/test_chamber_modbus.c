/*
 * test_chamber_modbus.c - the Modbus chamber driver's register codecs (word orders, scaling,
 * refusals) and its presets' tables.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include <errno.h>
#include <math.h>
#include <string.h>

#include "../../drivers/chamber_modbus/protocol.h"

static const struct tc_mb_reg f32 = {.addr = 0, .type = TC_MB_FLOAT32, .scale = 1.0};

/* The worked examples of protocol.h, both ways. */
static void float_word_orders_match_the_documented_examples(void **state)
{
	static const struct {
		enum tc_mb_order o;
		uint16_t w[2];
	} ex[] = {{TC_MB_ABCD, {0xC148, 0x0000}},
		  {TC_MB_CDAB, {0x0000, 0xC148}},
		  {TC_MB_BADC, {0x48C1, 0x0000}},
		  {TC_MB_DCBA, {0x0000, 0x48C1}}};
	(void)state;
	for (size_t i = 0; i < sizeof(ex) / sizeof(ex[0]); i++) {
		uint16_t w[2];
		double v;

		assert_int_equal(tc_mb_encode(&f32, ex[i].o, -12.5, w), 0);
		assert_int_equal(w[0], ex[i].w[0]);
		assert_int_equal(w[1], ex[i].w[1]);
		assert_int_equal(tc_mb_decode(&f32, ex[i].o, ex[i].w, &v), 0);
		assert_float_equal(v, -12.5, 0);
	}
}

static void float_round_trips_in_every_order(void **state)
{
	const double vals[] = {10.0, -9.99722, 0.0, -30.0, 39.999, 1e-3};

	(void)state;
	for (int o = 0; o < 4; o++) {
		for (size_t i = 0; i < sizeof(vals) / sizeof(vals[0]); i++) {
			uint16_t w[2];
			double v;

			assert_int_equal(tc_mb_encode(&f32, (enum tc_mb_order)o, vals[i], w), 0);
			assert_int_equal(tc_mb_decode(&f32, (enum tc_mb_order)o, w, &v), 0);
			assert_float_equal(v, vals[i], 1e-6 * (1 + fabs(vals[i])));
		}
	}
}

static void a_wrong_word_order_reads_a_different_number(void **state)
{
	uint16_t w[2];
	double v = 0;

	(void)state;
	assert_int_equal(tc_mb_encode(&f32, TC_MB_CDAB, 7.25, w), 0);
	int rc = tc_mb_decode(&f32, TC_MB_ABCD, w, &v);
	assert_true(rc < 0 || fabs(v - 7.25) > 1);
}

static void float_nan_and_infinity_are_refused(void **state)
{
	const uint16_t nan_w[2] = {0x7FC0, 0x0000}, inf_w[2] = {0xFF80, 0x0000};
	uint16_t w[2];
	double v = 1.0;

	(void)state;
	assert_int_equal(tc_mb_decode(&f32, TC_MB_ABCD, nan_w, &v), -ERANGE);
	assert_int_equal(tc_mb_decode(&f32, TC_MB_ABCD, inf_w, &v), -ERANGE);
	assert_float_equal(v, 1.0, 0); /* untouched */
	assert_int_equal(tc_mb_encode(&f32, TC_MB_ABCD, NAN, w), -ERANGE);
}

static void scaled_integers_round_and_sign_extend(void **state)
{
	const struct tc_mb_reg t = {.addr = 300, .type = TC_MB_INT16, .scale = 0.1};
	const struct tc_mb_reg pct = {.addr = 103, .type = TC_MB_INT16, .scale = 0.01};
	const struct tc_mb_reg l = {.addr = 0, .type = TC_MB_INT32, .scale = 0.001};
	uint16_t w[2];
	double v;

	(void)state;
	assert_int_equal(tc_mb_encode(&t, TC_MB_ABCD, -12.5, w), 0);
	assert_int_equal(w[0], 0xFF83);
	assert_int_equal(tc_mb_decode(&t, TC_MB_ABCD, w, &v), 0);
	assert_float_equal(v, -12.5, 1e-12);
	/* rounded to the register's resolution, not truncated */
	assert_int_equal(tc_mb_encode(&t, TC_MB_ABCD, 9.96, w), 0);
	assert_int_equal((int16_t)w[0], 100);
	assert_int_equal(tc_mb_encode(&t, TC_MB_ABCD, -9.96, w), 0);
	assert_int_equal((int16_t)w[0], -100);
	assert_float_equal(tc_mb_resolution(&t), 0.1, 1e-15);
	assert_int_equal(tc_mb_encode(&pct, TC_MB_ABCD, 23.45, w), 0);
	assert_int_equal(w[0], 0x0929);
	assert_int_equal(tc_mb_encode(&l, TC_MB_ABCD, -12.5, w), 0);
	assert_int_equal(w[0], 0xFFFF);
	assert_int_equal(w[1], 0xCF2C);
	assert_int_equal(tc_mb_decode(&l, TC_MB_ABCD, w, &v), 0);
	assert_float_equal(v, -12.5, 1e-12);
	assert_int_equal(tc_mb_encode(&l, TC_MB_CDAB, -12.5, w), 0);
	assert_int_equal(w[0], 0xCF2C);
	assert_int_equal(w[1], 0xFFFF);
}

static void integer_overflow_is_refused_not_wrapped(void **state)
{
	const struct tc_mb_reg t = {.addr = 1, .type = TC_MB_INT16, .scale = 0.1};
	const struct tc_mb_reg u = {.addr = 1, .type = TC_MB_UINT16, .scale = 1};
	uint16_t w[2] = {0x1234, 0};

	(void)state;
	assert_int_equal(tc_mb_encode(&t, TC_MB_ABCD, 3276.8, w), -ERANGE); /* raw 32768 */
	assert_int_equal(tc_mb_encode(&t, TC_MB_ABCD, -3276.9, w), -ERANGE);
	assert_int_equal(w[0], 0x1234);
	assert_int_equal(tc_mb_encode(&t, TC_MB_ABCD, 3276.7, w), 0);
	assert_int_equal(tc_mb_encode(&u, TC_MB_ABCD, -1, w), -ERANGE);
}

static void presets_name_the_four_controllers_with_usable_maps(void **state)
{
	const char *const names[] = {"watlow-f4t", "watlow-f4", "eurotherm-3000", "omron-e5cc"};

	(void)state;
	assert_int_equal(tc_mb_preset_count(), 4);
	for (size_t i = 0; i < 4; i++) {
		const struct tc_mb_map *m = tc_mb_preset_find(names[i]);

		assert_non_null(m);
		assert_string_equal(m->name, names[i]);
		assert_true(m->setpoint.addr >= 0 && m->readback.addr >= 0 && m->pv.addr >= 0);
		assert_true(m->ninit >= 0 && m->ninit <= TC_MB_MAX_INIT);
	}
	assert_null(tc_mb_preset_find("watlow"));
	/* the F4T keeps floats (low word first by default), the others scaled integers */
	const struct tc_mb_map *f4t = tc_mb_preset_find("watlow-f4t");
	assert_int_equal(f4t->setpoint.type, TC_MB_FLOAT32);
	assert_int_equal(f4t->order, TC_MB_CDAB);
	assert_int_equal(f4t->setpoint.addr, 2782);
	assert_int_equal(f4t->pv.addr, 2820);
	const struct tc_mb_map *f4 = tc_mb_preset_find("watlow-f4");
	assert_int_equal(f4->setpoint.addr, 300);
	assert_int_equal(f4->pv.addr, 100);
	assert_float_equal(f4->pv.scale, 0.1, 1e-15);
	/* Eurotherm: the remote set point, not the EEPROM-backed target set point 2 */
	const struct tc_mb_map *eu = tc_mb_preset_find("eurotherm-3000");
	assert_int_equal(eu->setpoint.addr, 26);
	assert_int_equal(eu->pv.addr, 1);
	/* E5CC: comms writing on, RAM write mode, before any set point */
	const struct tc_mb_map *e5 = tc_mb_preset_find("omron-e5cc");
	assert_int_equal(e5->setpoint.addr, 0x2103);
	assert_int_equal(e5->pv.addr, 0x2000);
	assert_int_equal(e5->ninit, 2);
	assert_int_equal(e5->init[0].value, 0x0001);
	assert_int_equal(e5->init[1].value, 0x0401);
}

static void word_order_names_parse(void **state)
{
	enum tc_mb_order o;
	enum tc_mb_type t;

	(void)state;
	assert_int_equal(tc_mb_order_parse("low-high", &o), 0);
	assert_int_equal(o, TC_MB_CDAB);
	assert_int_equal(tc_mb_order_parse("high-low", &o), 0);
	assert_int_equal(o, TC_MB_ABCD);
	assert_int_equal(tc_mb_order_parse("DCBA", &o), 0);
	assert_int_equal(o, TC_MB_DCBA);
	assert_int_equal(tc_mb_order_parse("big", &o), -EINVAL);
	assert_int_equal(tc_mb_type_parse("float32", &t), 0);
	assert_int_equal(t, TC_MB_FLOAT32);
	assert_string_equal(tc_mb_order_name(TC_MB_BADC), "BADC");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(float_word_orders_match_the_documented_examples),
		cmocka_unit_test(float_round_trips_in_every_order),
		cmocka_unit_test(a_wrong_word_order_reads_a_different_number),
		cmocka_unit_test(float_nan_and_infinity_are_refused),
		cmocka_unit_test(scaled_integers_round_and_sign_extend),
		cmocka_unit_test(integer_overflow_is_refused_not_wrapped),
		cmocka_unit_test(presets_name_the_four_controllers_with_usable_maps),
		cmocka_unit_test(word_order_names_parse),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
