/*
 * test_diag_locate.c - localisation, signatures and sensor faults on synthetic residuals whose
 * answer is known: a step below 0 °C in the composite only, a drift, a stuck gauge.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <stdlib.h>
#include <string.h>

#include "../../twin/diag_locate.h"

#define N 25200 /* 7 h at 1 Hz: the 10 -> 0 °C program */

struct fixture {
	struct tc_diag_problem p;
	double t[N], T[N];
	int phase[N];
	double buf[4][3][N];
	gsl_rng *rng;
};

/* free-1/5, composite-1/5, composite-3/5 strains and the T-free sensor; predictions exact,
 * measurements = prediction + noise (σ 0.5) + what the test adds. */
static struct fixture *make(void)
{
	struct fixture *f = calloc(1, sizeof(*f));
	const char *names[4] = {"free-1/5", "composite-1/5", "composite-3/5", "T-free"};
	const char *spec[4] = {"free", "composite", "composite", "free"};
	double depth[4] = {0.2, 0.2, 0.6, NAN};

	f->rng = gsl_rng_alloc(gsl_rng_mt19937);
	gsl_rng_set(f->rng, 11);
	f->p.n = N;
	f->p.t = f->t;
	f->p.phase = f->phase;
	f->p.t_cool = 10800;
	f->p.T_start = 10;
	f->p.nch = 4;
	for (int i = 0; i < N; i++) {
		f->t[i] = i;
		f->phase[i] = i < 10800 ? 0 : i < 14400 ? 1 : 2;
		f->T[i] = i < 10800 ? 10 : i < 14400 ? 10 - (i - 10800) / 360.0 : 0;
	}
	for (int c = 0; c < 4; c++) {
		struct tc_diag_channel *ch = &f->p.ch[c];
		strcpy(ch->name, names[c]);
		strcpy(ch->specimen, spec[c]);
		ch->is_strain = c < 3;
		ch->depth_frac = depth[c];
		ch->meas = f->buf[c][0];
		ch->pred = f->buf[c][1];
		ch->resid = f->buf[c][2];
		ch->T = f->T;
		for (int i = 0; i < N; i++) {
			ch->pred[i] = c < 3 ? 40 * (f->T[i] - 10) : f->T[i];
			ch->meas[i] = ch->pred[i] + gsl_ran_gaussian(f->rng, c < 3 ? 0.5 : 0.05);
		}
	}
	return f;
}

static void release(struct fixture *f)
{
	gsl_rng_free(f->rng);
	free(f);
}

static void a_step_below_freezing_in_the_composite_is_located_and_named(void **state)
{
	struct fixture *f = make();
	struct tc_diag_where w;
	struct tc_diag_signature s;

	(void)state;
	/* +20 µε (an expansion) once the composite is below 2.5 °C, stronger at depth */
	for (int i = 0; i < N; i++) {
		if (f->T[i] < 2.5) {
			f->p.ch[1].meas[i] += 12;
			f->p.ch[2].meas[i] += 20;
		}
	}
	tc_diag_residuals(&f->p);
	assert_near(f->p.ch[0].sigma, 0.5, 0.05);
	assert_int_equal(tc_diag_sensor_faults(&f->p), 0);
	tc_diag_where(&f->p, 900, &w);
	assert_near(w.rmse[0], 0.5, 0.05);
	assert_true(w.rmse[2] > 10);
	assert_near(w.rmse_phase[2][0], 0.5, 0.05); /* nothing in the initial hold */
	assert_true(w.nfail >= 2);
	assert_int_equal(w.fail[0].channel, 2); /* the worst is the lower composite gauge */
	assert_true(w.fail[0].t_start >= 10800 + 2400);
	assert_true(w.fail[0].t_start <= 10800 + 3000);
	assert_true(w.fail[0].T_hi <= 3.0);
	for (int k = 0; k < w.nfail; k++)
		assert_int_not_equal(w.fail[k].channel, 0); /* never on the free beam */
	tc_diag_signature(&f->p, &s);
	assert_string_equal(s.shape[0].name, "step_below");
	assert_near(s.shape[0].param, 2.5, 1e-9);
	assert_true(s.shape[0].explained > 0.95);
	assert_true(s.composite_share > 0.99);
	assert_true(s.depth_ratio_composite > 1.5);
	release(f);
}

static void a_drift_is_proportional_to_time(void **state)
{
	struct fixture *f = make();
	struct tc_diag_signature s;

	(void)state;
	for (int c = 0; c < 3; c++)
		for (int i = 0; i < N; i++)
			f->p.ch[c].meas[i] += 3.0 * (c + 1) * f->t[i] / 3600.0;
	tc_diag_residuals(&f->p);
	tc_diag_signature(&f->p, &s);
	assert_string_equal(s.shape[0].name, "time");
	assert_true(s.shape[0].explained > 0.95);
	assert_near(s.shape[0].amp[2], 9.0, 0.1); /* µε per hour on composite-3/5 */
	release(f);
}

static void a_stuck_gauge_is_a_sensor_fault_not_physics(void **state)
{
	struct fixture *f = make();
	struct tc_diag_where w;

	(void)state;
	for (int i = 12000; i < N; i++)
		f->p.ch[1].meas[i] = f->p.ch[1].meas[12000];
	tc_diag_residuals(&f->p);
	assert_int_equal(tc_diag_sensor_faults(&f->p), 1);
	assert_true(f->p.ch[1].fault);
	assert_non_null(strstr(f->p.ch[1].fault_text, "stuck"));
	tc_diag_where(&f->p, 900, &w);
	/* a broken gauge is not a model failure */
	for (int k = 0; k < w.nfail; k++)
		assert_int_not_equal(w.fail[k].channel, 1);
	assert_near(w.rmse_strain, 0.5, 0.05);
	release(f);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(a_step_below_freezing_in_the_composite_is_located_and_named),
		cmocka_unit_test(a_drift_is_proportional_to_time),
		cmocka_unit_test(a_stuck_gauge_is_a_sensor_fault_not_physics),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
