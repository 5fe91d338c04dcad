/*
 * test_twin_determinism.c - a blocking twin (a replay, a --speed max run) gives the same
 * predictions bit for bit however its thread is scheduled, with its horizon as configured:
 * each grid row is stepped with the air readings the loop had given when the row was first
 * needed (never with a reading held over a horizon, which would depend on when the thread ran),
 * and between grid rows the two rows around are interpolated; the loop's pauses, which let the
 * thread run ahead (or not), change nothing. Its queue grows rather than dropping a reading.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"
#include <string.h>
#include <unistd.h>

#include "../../app/app_watch.h"
#include "../../drivers/drivers.h"

#define NSTEP 400

static double air_at(double t)
{
	return t < 50 ? 10.0 : 10.0 - (t - 50) * 0.02;
}

/* The loop's side: air every 3 s (before the scans of that time), scans every 2 s and off the
 * grid; pause_us > 0 sleeps at some steps, so that the thread runs ahead or falls behind. */
static void drive(const struct tc_config *cfg, int pause_us, double *out)
{
	struct tc_twin_cfg tc;
	struct tc_twin *tw;
	double v[TC_MAX_CH];
	int k = 0;

	assert_int_equal(tc_twin_cfg_load(&tc, cfg), 0);
	/* the 1-D predictor (the shipped default is the FDM-DEM twin): this is about the thread */
	tc_strlcpy(tc.model, "simple", sizeof(tc.model));
	assert_true(tc.horizon_s > 0); /* the configured horizon: a blocking twin ignores it */
	assert_int_equal(tc_twin_start(&tw, &tc, cfg, 1.0, 1), 0);
	for (int s = 0; s < NSTEP; s++) {
		double t = s;

		if (s % 3 == 0)
			tc_twin_push_air(tw, t, air_at(t));
		if (pause_us && (s * 7) % 11 == 0)
			usleep((useconds_t)pause_us);
		if (s % 2 == 0) {
			assert_int_equal(tc_twin_predict(tw, t + 0.25, v, 1), 0);
			memcpy(out + (size_t)k++ * TC_MAX_CH, v, sizeof(v));
		}
	}
	tc_twin_stop(tw);
}

static void predictions_do_not_depend_on_the_threads_timing(void **state)
{
	static double a[NSTEP * TC_MAX_CH], b[NSTEP * TC_MAX_CH], c[NSTEP * TC_MAX_CH];
	struct tc_config cfg;
	const struct tc_truth_ops *ops = tc_truth_find("simple");
	void *model;
	double air = air_at(0), r0[TC_MAX_CH], r1[TC_MAX_CH];

	(void)state;
	assert_int_equal(tc_config_load(&cfg, "config/rig.conf"), 0);
	drive(&cfg, 0, a);
	drive(&cfg, 2000, b);
	drive(&cfg, 300, c);
	assert_memory_equal(a, b, sizeof(a));
	assert_memory_equal(a, c, sizeof(a));
	/* and they are the model's: the prediction at 2j + 0.25 is three quarters of row 2j and
	 * one of row 2j + 1; row 2j is stepped with the newest reading at or before 2j, row 2j + 1
	 * (asked for at 2j + 0.25, before the reading at 2j + 1 can have come) with the newest
	 * reading the loop had given then: the twin holds the last air, it never looks ahead */
	assert_int_equal(ops->create(&model, &cfg), 0);
	for (int s = 0; s < NSTEP; s++) {
		int known = s % 2 ? s - 1 : s; /* the readings given when row s was asked for */

		air = air_at(known - known % 3);
		ops->advance(model, s, air);
		ops->values(model, s % 2 ? r1 : r0);
		if (s % 2 == 1)
			for (int i = 0; i < cfg.nch; i++)
				assert_near(a[(size_t)(s / 2) * TC_MAX_CH + (size_t)i],
					    0.75 * r0[i] + 0.25 * r1[i], 1e-9);
	}
	ops->destroy(model);
	tc_config_free(&cfg);
}

static void a_blocking_twin_loses_no_reading(void **state)
{
	struct tc_config cfg;
	struct tc_twin_cfg tc;
	struct tc_twin *tw;
	struct tc_twin_stats st;
	double v[TC_MAX_CH];
	int refused = 0;

	(void)state;
	assert_int_equal(tc_config_load(&cfg, "config/rig.conf"), 0);
	assert_int_equal(tc_twin_cfg_load(&tc, &cfg), 0);
	tc_strlcpy(tc.model, "simple", sizeof(tc.model));
	tc.queue = 16;
	assert_int_equal(tc_twin_start(&tw, &tc, &cfg, 1.0, 1), 0);
	/* far more readings than the queue holds, before any scan asks */
	for (int k = 0; k < 200; k++)
		refused += tc_twin_push_air(tw, k, air_at(k));
	assert_int_equal(refused, 0);
	assert_int_equal(tc_twin_predict(tw, 150, v, 1), 0);
	tc_twin_get_stats(tw, &st);
	assert_int_equal((int)st.dropped_air, 0);
	tc_twin_stop(tw);
	tc_config_free(&cfg);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(predictions_do_not_depend_on_the_threads_timing),
		cmocka_unit_test(a_blocking_twin_loses_no_reading),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
