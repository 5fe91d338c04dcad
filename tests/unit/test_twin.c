/*
 * test_twin.c - the twin alongside: its thread's predictions equal the predictor run directly
 * on the same air readings (the newest reading at or before each step); it predicts up to
 * horizon_s past the last reading and no further; a caller that may not wait gets -EAGAIN, not
 * a stale value; the air queue, when full, refuses a reading and counts it.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>
#include <string.h>
#include <unistd.h>

#include "../../app/app_watch.h"
#include "../../drivers/drivers.h"

static double air_at(double t)
{
	return t < 100 ? 10.0 : 10.0 - (t - 100) * 0.01; /* 36 °C/h: a steep ramp */
}

static void load(struct tc_config *cfg)
{
	assert_int_equal(tc_config_load(cfg, "config/rig.conf"), 0);
}

/* The shipped rig's twin alongside, with the 1-D predictor in place of the FDM-DEM twin its
 * default names: these tests are about the thread that runs it, not the model. */
static void load_twin_cfg(struct tc_twin_cfg *tc, const struct tc_config *cfg)
{
	assert_int_equal(tc_twin_cfg_load(tc, cfg), 0);
	tc_strlcpy(tc->model, "simple", sizeof(tc->model));
}

static void predictions_equal_the_model_run_directly(void **state)
{
	struct tc_config cfg;
	struct tc_twin_cfg tc;
	struct tc_twin *tw;
	const struct tc_truth_ops *ops;
	void *model;
	double v[TC_MAX_CH], ref[TC_MAX_CH], air = 10.0;

	(void)state;
	load(&cfg);
	assert_int_equal(tc_twin_cfg_load(&tc, &cfg), 0);
	assert_string_equal(tc.model, "twin"); /* the shipped default: the twin itself */
	load_twin_cfg(&tc, &cfg);
	/* no horizon: the twin steps only where it has the reading (with one, it holds the last
	 * reading over the horizon, and the result depends on when the thread runs) */
	tc.horizon_s = 0;
	assert_int_equal(tc_twin_start(&tw, &tc, &cfg, 1.0, 1), 0);
	ops = tc_truth_find("simple");
	assert_int_equal(ops->create(&model, &cfg), 0);
	for (int k = 0; k <= 900; k++) {
		double t = k;
		if (k % 2 == 0) { /* the chamber is read every 2 s, before the scan */
			tc_twin_push_air(tw, t, air_at(t));
			air = air_at(t);
		}
		assert_int_equal(tc_twin_predict(tw, t, v, 1), 0);
		ops->advance(model, t, air);
		ops->values(model, ref);
		for (int i = 0; i < cfg.nch; i++)
			assert_true(fabs(v[i] - ref[i]) < 1e-9);
	}
	/* the strain of the free beam has fallen with the air */
	assert_true(v[0] < -50);
	/* between grid points: linear between the two rows */
	double a[TC_MAX_CH], b[TC_MAX_CH], m[TC_MAX_CH];
	tc_twin_push_air(tw, 902, air_at(902));
	assert_int_equal(tc_twin_predict(tw, 901, a, 1), 0);
	assert_int_equal(tc_twin_predict(tw, 902, b, 1), 0);
	assert_int_equal(tc_twin_predict(tw, 901.25, m, 1), 0);
	assert_true(fabs(m[0] - (0.75 * a[0] + 0.25 * b[0])) < 1e-9);
	ops->destroy(model);
	tc_twin_stop(tw);
	tc_config_free(&cfg);
}

static void it_runs_ahead_by_the_horizon_and_no_further(void **state)
{
	struct tc_config cfg;
	struct tc_twin_cfg tc;
	struct tc_twin *tw;
	struct tc_twin_stats st;
	double v[TC_MAX_CH];

	(void)state;
	load(&cfg);
	load_twin_cfg(&tc, &cfg);
	tc.horizon_s = 10;
	assert_int_equal(tc_twin_start(&tw, &tc, &cfg, 1.0, 0), 0);
	tc_twin_push_air(tw, 0, 10.0);
	tc_twin_push_air(tw, 50, 9.5);
	for (int i = 0; i < 200; i++) { /* wait for the thread, without asking it to go further */
		tc_twin_get_stats(tw, &st);
		if (st.twin_t >= 60)
			break;
		usleep(5000);
	}
	usleep(20000);
	tc_twin_get_stats(tw, &st);
	assert_true(st.twin_t == 60); /* 50 + horizon */
	assert_int_equal(tc_twin_predict(tw, 55, v, 0), 0);
	assert_int_equal(tc_twin_predict(tw, 61, v, 0), -EAGAIN);
	tc_twin_stop(tw);
	tc_config_free(&cfg);
}

static void a_full_queue_refuses_and_counts(void **state)
{
	struct tc_config cfg;
	struct tc_twin_cfg tc;
	struct tc_twin *tw;
	struct tc_twin_stats st;
	int refused = 0;

	(void)state;
	load(&cfg);
	load_twin_cfg(&tc, &cfg);
	tc.queue = 16;
	tc.horizon_s = 0;
	assert_int_equal(tc_twin_start(&tw, &tc, &cfg, 1.0, 0), 0);
	/* readings far ahead of what the twin may predict stay queued: the queue fills */
	tc_twin_push_air(tw, 0, 10.0);
	for (int k = 0; k < 40; k++)
		refused += tc_twin_push_air(tw, 1000.0 + k, 9.0);
	tc_twin_get_stats(tw, &st);
	assert_true(refused > 0);
	assert_int_equal((int)st.dropped_air, refused);
	tc_twin_stop(tw);
	tc_config_free(&cfg);
}

/* A live twin far behind at the end of a run (more rows than its ring keeps): the end must not
 * wait for the last row at once, since the twin steps only as rows are taken; after
 * tc_twin_finish the loop takes them one by one, waiting for each. (It hung here before.) */
static void the_end_waits_for_a_twin_far_behind_row_by_row(void **state)
{
	struct tc_config cfg;
	struct tc_twin_cfg tc;
	struct tc_twin *tw;
	double v[TC_MAX_CH];
	const int n = 2000; /* rows, against a ring of 256 + horizon */

	(void)state;
	load(&cfg);
	load_twin_cfg(&tc, &cfg);
	tc.horizon_s = 0;
	tc.queue = 4 * n;
	assert_int_equal(tc_twin_start(&tw, &tc, &cfg, 1.0, 0), 0);
	for (int k = 0; k <= n; k++)
		assert_int_equal(tc_twin_push_air(tw, k, air_at(k)), 0);
	alarm(60); /* a hang is a failure, not a stuck test run */
	tc_twin_finish(tw, n);
	for (int k = 0; k <= n; k++)
		assert_int_equal(tc_twin_predict(tw, k, v, 1), 0);
	alarm(0);
	assert_true(v[0] < -50); /* the free beam has contracted with the air */
	tc_twin_stop(tw);
	tc_config_free(&cfg);
}

static void unknown_predictor_is_refused_with_its_line(void **state)
{
	struct tc_config cfg;
	struct tc_twin_cfg tc;
	config_t t;

	(void)state;
	memset(&cfg, 0, sizeof(cfg));
	strcpy(cfg.path, "rig.conf");
	config_init(&t);
	assert_int_equal(config_read_string(&t, "rig = {\n twin = {\n  model = \"fdm\";\n };\n};\n"),
			 CONFIG_TRUE);
	cfg.tree = &t;
	assert_int_equal(tc_twin_cfg_load(&tc, &cfg), -EINVAL);
	assert_non_null(strstr(tc_err_msg(), ":3: rig.twin.model"));
	assert_non_null(strstr(tc_err_msg(), "\"fdm\""));
	config_destroy(&t);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(predictions_equal_the_model_run_directly),
		cmocka_unit_test(it_runs_ahead_by_the_horizon_and_no_further),
		cmocka_unit_test(a_full_queue_refuses_and_counts),
		cmocka_unit_test(the_end_waits_for_a_twin_far_behind_row_by_row),
		cmocka_unit_test(unknown_predictor_is_refused_with_its_line),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
