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

static void ar1_is_recovered_and_white_noise_has_none(void **state)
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
	for (int i = 0; i < N; i++)
		x[i] = gsl_ran_gaussian(rng, 1.0);
	assert_near(tc_diag_ar1(x, N), 0.0, 0.05);
	assert_near(tc_diag_n_eff(N, tc_diag_ar1(x, N)), N, 0.1 * N);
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
		cmocka_unit_test(ar1_is_recovered_and_white_noise_has_none),
		cmocka_unit_test(least_squares_recovers_coefficients),
		cmocka_unit_test(bic_charges_for_parameters),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
