/*
 * test_diag_stats.c - the statistics of the diagnosis on problems with known answers.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"
#include <errno.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdlib.h>

#include "../../twin/diag_stats.h"

#define N 4000

static void ar1_is_recovered_and_prewhitening_removes_it(void **state)
{
	gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
	double *x = malloc(N * sizeof(double));

	(void)state;
	gsl_rng_set(rng, 3);
	x[0] = 0;
	for (int i = 1; i < N; i++)
		x[i] = 0.8 * x[i - 1] + gsl_ran_gaussian(rng, 1.0);
	assert_near(tc_diag_ar1(x, N), 0.8, 0.03);
	assert_near(tc_diag_n_eff(N, 0.8), N * 0.2 / 1.8, 1e-9);
	tc_diag_prewhiten(x, x, N, 0, 0.8);
	assert_near(tc_diag_ar1(x, N), 0.0, 0.05);
	/* NaN pairs are skipped */
	x[10] = NAN;
	assert_true(isfinite(tc_diag_ar1(x, N)));
	free(x);
	gsl_rng_free(rng);
}

static void least_squares_recovers_coefficients(void **state)
{
	double *X = malloc(2 * N * sizeof(double)), *r = malloc(N * sizeof(double)), beta[2];

	(void)state;
	for (int i = 0; i < N; i++) {
		X[i] = 1.0;
		X[N + i] = i * 0.01;
		r[i] = 3.0 - 2.0 * i * 0.01;
	}
	r[5] = NAN; /* skipped */
	assert_near(tc_diag_lsq(r, N, X, 2, beta), 0.0, 1e-9);
	assert_near(beta[0], 3.0, 1e-9);
	assert_near(beta[1], -2.0, 1e-9);
	free(X);
	free(r);
}

static void score_finds_the_missing_column_and_its_size(void **state)
{
	gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
	double *x1 = malloc(N * sizeof(double)), *x2 = malloc(N * sizeof(double));
	double *x3 = malloc(N * sizeof(double)), *r = malloc(N * sizeof(double));
	struct tc_score s;

	(void)state;
	gsl_rng_set(rng, 5);
	for (int i = 0; i < N; i++) {
		double t = i / (double)N;
		x1[i] = t;		     /* the baseline's parameter: a trend */
		x2[i] = t > 0.5 ? 1.0 : 0.0; /* the missing effect: a step */
		x3[i] = gsl_ran_gaussian(rng, 1.0);
		/* residual after the baseline fit: 3 x step, with the trend part the baseline took */
		r[i] = 3.0 * x2[i] + gsl_ran_gaussian(rng, 0.1);
	}
	/* remove the part of r the baseline can explain, as a converged baseline fit would */
	{
		double b;
		double ssr = tc_diag_lsq(r, N, x1, 1, &b);
		(void)ssr;
		for (int i = 0; i < N; i++)
			r[i] -= b * x1[i];
	}
	assert_int_equal(tc_diag_score(r, N, x1, 1, x2, 1, 0.01, &s), 0);
	assert_near(s.step[0], 3.0, 0.05);
	assert_true(s.lm > 1000);
	assert_true(s.explained > 0.9);
	assert_true(s.kappa > 0.3);
	/* an unrelated column: LM of the order of a χ²₁ draw, nothing explained */
	assert_int_equal(tc_diag_score(r, N, x1, 1, x3, 1, 1.0, &s), 0);
	assert_true(s.explained < 0.01);
	/* a candidate that is the baseline's own column is confounded with it */
	for (int i = 0; i < N; i++)
		x3[i] = 2 * x1[i] + 1e-9 * (i % 3);
	tc_diag_score(r, N, x1, 1, x3, 1, 1.0, &s);
	assert_true(s.kappa < 0.15);
	assert_int_equal(s.confounded_with, 0);
	/* a vanishing column */
	for (int i = 0; i < N; i++)
		x3[i] = 0;
	assert_int_equal(tc_diag_score(r, N, x1, 1, x3, 1, 1.0, &s), -EDOM);
	free(x1);
	free(x2);
	free(x3);
	free(r);
	gsl_rng_free(rng);
}

static void bic_charges_for_parameters(void **state)
{
	(void)state;
	/* halving the SSR with one parameter on 100 effective points is strong evidence */
	assert_near(tc_diag_delta_bic(2.0, 1.0, 1, 100), 100 * log(0.5) + log(100), 1e-12);
	assert_true(tc_diag_delta_bic(2.0, 1.0, 1, 100) < -6);
	/* a 1 % drop does not pay for two parameters */
	assert_true(tc_diag_delta_bic(1.0, 0.99, 2, 100) > 0);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(ar1_is_recovered_and_prewhitening_removes_it),
		cmocka_unit_test(least_squares_recovers_coefficients),
		cmocka_unit_test(score_finds_the_missing_column_and_its_size),
		cmocka_unit_test(bic_charges_for_parameters),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
