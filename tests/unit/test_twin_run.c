/*
 * test_twin_run.c - a whole history run at once (tc_twin_run_T, the composite on the worker
 * thread through every sample while the beams run beside it, the instruments' hooks after)
 * gives the values of the same history advanced sample by sample (tc_twin_advance, a handoff
 * at every heat step), bit for bit: every channel's value and instrument temperature at every
 * sample, with hooks that keep state from sample to sample (a lagging sensor, a drifting
 * gauge), a missing air reading, and mc gravel, whose iteration is the worker's long part;
 * and a twin built on two threads (the composite on the worker) gives them at every build.
 * A second run of the same model repeats the first; a history that goes back in time is
 * refused, naming the times, as sample by sample.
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
	air[700] = NAN; /* a reading the chamber did not give: the twin keeps the last */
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

static void a_whole_run_gives_the_values_of_sample_by_sample(void **state)
{
	struct tc_config cfg;
	struct tc_twin_model *tw;
	struct tc_twin_result res;
	double *t = malloc(N * sizeof(double)), *air = malloc(N * sizeof(double));
	double *v_run, *T_run, *v_adv, *T_adv;
	size_t nv;
	int strain = -1, lagged = 0;

	(void)state;
	assert_int_equal(tc_config_load(&cfg, "config/rig.conf"), 0);
	nv = (size_t)N * cfg.nch;
	v_run = malloc(nv * sizeof(double)), T_run = malloc(nv * sizeof(double));
	v_adv = malloc(nv * sizeof(double)), T_adv = malloc(nv * sizeof(double));
	assert_non_null(t), assert_non_null(air), assert_non_null(v_run), assert_non_null(T_run);
	assert_non_null(v_adv), assert_non_null(T_adv);
	history(&cfg, t, air);

	tw = create(&cfg, 2);
	assert_int_equal(tc_twin_run_T(tw, t, air, N, v_run, T_run, &res), 0);
	assert_int_equal(tc_twin_reset(tw), 0);
	for (int i = 0; i < N; i++) {
		assert_int_equal(tc_twin_advance(tw, t[i], air[i]), 0);
		tc_twin_values(tw, v_adv + (size_t)i * cfg.nch);
		tc_twin_instrument_T(tw, T_adv + (size_t)i * cfg.nch);
	}
	assert_memory_equal(v_run, v_adv, nv * sizeof(double));
	assert_memory_equal(T_run, T_adv, nv * sizeof(double));

	/* what was compared is a run: the composite's gauges contract, and the hooks acted */
	for (int c = 0; c < cfg.nch && strain < 0; c++)
		if (cfg.ch[c].kind == TC_CH_STRAIN && strcmp(cfg.ch[c].specimen, "composite") == 0)
			strain = c;
	assert_true(strain >= 0);
	assert_true(v_run[(size_t)(N - 1) * cfg.nch + strain] < -20); /* µε, 15 °C of cooling */
	for (int c = 0; c < cfg.nch; c++)
		if (cfg.ch[c].kind == TC_CH_TEMPERATURE &&
		    fabs(v_run[(size_t)(N - 1) * cfg.nch + c] - T_run[(size_t)(N - 1) * cfg.nch + c]) >
			    1e-6)
			lagged++;
	assert_true(lagged > 0); /* a lagging sensor reads other than its own temperature */

	/* and the same as a twin without the worker, built and run on one thread */
	tc_twin_destroy(tw);
	tw = create(&cfg, 1);
	assert_int_equal(tc_twin_run_T(tw, t, air, N, v_adv, T_adv, &res), 0);
	assert_memory_equal(v_run, v_adv, nv * sizeof(double));
	assert_memory_equal(T_run, T_adv, nv * sizeof(double));
	/* however the two threads that build a twin meet in METIS (which keeps its random state
	 * in a global: its orderings, the factors and every value with them, moved from one build
	 * to the next when two analyses ran at once) */
	for (int k = 0; k < 4; k++) {
		tc_twin_destroy(tw);
		tw = create(&cfg, 2);
		assert_int_equal(tc_twin_run_T(tw, t, air, N, v_adv, T_adv, &res), 0);
		assert_memory_equal(v_run, v_adv, nv * sizeof(double));
	}

	tc_twin_destroy(tw);
	free(t), free(air), free(v_run), free(T_run), free(v_adv), free(T_adv);
	tc_config_free(&cfg);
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
		cmocka_unit_test(a_whole_run_gives_the_values_of_sample_by_sample),
		cmocka_unit_test(a_run_after_a_reset_repeats_the_first),
		cmocka_unit_test(a_history_back_in_time_is_refused_with_its_times),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
