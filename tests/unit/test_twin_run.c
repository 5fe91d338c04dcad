/*
 * test_twin_run.c - whole histories run through the twin: a second run of the same model
 * repeats the first bit for bit (the calibration and the diagnosis run one model many times);
 * a history that goes back in time is refused, naming the times.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../../core/core.h"
#include "../../twin/twin.h"

#define N 2400 /* 40 minutes at 1 Hz: a hold, then cooling at 30 °C/h */

static void history(const struct tc_config *cfg, double *t, double *air)
{
	for (int i = 0; i < N; i++) {
		t[i] = i;
		air[i] = cfg->program.initial_C - (i < 600 ? 0 : (i - 600) / 120.0);
	}
}

static struct tc_twin_model *create(const struct tc_config *cfg, int threads)
{
	struct tc_twin_opts o;
	struct tc_twin_model *tw;

	tc_twin_opts_init(&o);
	o.gravel = "mc";
	o.effects = "alpha_T,sensor_lag,gauge_drift";
	o.zone_mm = 10;
	o.threads = threads;
	o.quiet = 1;
	assert_int_equal(tc_twin_create(&tw, cfg, &o), 0);
	return tw;
}

/* The calibration and the diagnosis run one model many times: a run after a reset repeats the
 * first bit for bit (the supports that lifted during the first are back in contact, and the
 * factor with them is the one built, not the first run's updated back). */
static void a_run_after_a_reset_repeats_the_first(void **state)
{
	struct tc_config cfg;
	struct tc_twin_model *tw;
	struct tc_twin_result r1, r2;
	double *t = malloc(N * sizeof(double)), *air = malloc(N * sizeof(double));
	double *v1, *v2;
	size_t nv;

	(void)state;
	assert_int_equal(tc_config_load(&cfg, "config/rig.conf"), 0);
	nv = (size_t)N * cfg.nch;
	v1 = malloc(nv * sizeof(double)), v2 = malloc(nv * sizeof(double));
	assert_non_null(t), assert_non_null(air), assert_non_null(v1), assert_non_null(v2);
	history(&cfg, t, air);
	tw = create(&cfg, 2);
	assert_int_equal(tc_twin_run(tw, t, air, N, v1, &r1), 0);
	assert_int_equal(tc_twin_run(tw, t, air, N, v2, &r2), 0);
	assert_memory_equal(v1, v2, nv * sizeof(double));
	assert_int_equal(r1.iterations, r2.iterations);
	tc_twin_destroy(tw);
	free(t), free(air), free(v1), free(v2);
	tc_config_free(&cfg);
}

static void a_history_back_in_time_is_refused_with_its_times(void **state)
{
	struct tc_config cfg;
	struct tc_twin_model *tw;
	struct tc_twin_result res;
	double t[4] = {0, 30, 20, 90}, air[4] = {10, 10, 10, 10}, v[4 * TC_MAX_CH];
	(void)state;
	assert_int_equal(tc_config_load(&cfg, "config/rig.conf"), 0);
	tw = create(&cfg, 2);
	tc_err_clear();
	assert_int_equal(tc_twin_run(tw, t, air, 4, v, &res), -EINVAL);
	assert_non_null(strstr(tc_err_msg(), "time went backwards (20 after 30 s)"));
	tc_twin_destroy(tw);
	tc_config_free(&cfg);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(a_run_after_a_reset_repeats_the_first),
		cmocka_unit_test(a_history_back_in_time_is_refused_with_its_times),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
