/*
 * test_twin_dem_calib.c - the inverse method of `tcrig twin --calibrate-dem` (twin_dem_calib.c,
 * tw_fit_run) against truths that do not come from the model it fits: a face-centred cubic
 * packing of equal spheres, whose triaxial peak the closed form σ1/σ3 = 2(1 + μ)/(1 − μ) gives,
 * calibrated on the friction to the closed form's peak of a μ gives that μ back; a model with a
 * known solution is solved within its tolerances and bounds; a target the model cannot reach is
 * reported as not met; more parameters than targets are refused.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tc_assert.h"

#include "../../twin/twin_triaxial.h"

/* ---- the FCC packing (tests/unit/test_twin_triaxial.c derives its closed form) ---------- */

enum { CELLS = 3, M = 2 * CELLS + 1 };
static const double R = 5e-3, S3 = 100e3;

static void fcc_sample(struct tw_dem *d)
{
	const double a = 2 * M_SQRT2 * R;
	int n = 0;

	assert_int_equal(tw_dem_alloc(d, (M * M * M + 1) / 2, 1), 0);
	for (int i = 0; i < M; i++)
		for (int j = 0; j < M; j++)
			for (int k = 0; k < M; k++) {
				if ((i + j + k) % 2)
					continue;
				d->x[3 * n] = R + i * a / 2;
				d->x[3 * n + 1] = R + j * a / 2;
				d->x[3 * n + 2] = R + k * a / 2;
				d->r[n++] = R;
			}
	for (int k = 0; k < 3; k++) {
		d->lo[k] = 0;
		d->hi[k] = CELLS * a + 2 * R;
		d->wall_on[2 * k] = d->wall_on[2 * k + 1] = 1;
	}
	d->E = 300e6;
	d->kn_ks = 1.4;
	d->damp = 0.7;
	d->mu = 0;
	d->mu_wall = 0;
	d->g = 0;
	d->skin = 0.2 * R;
	tw_dem_masses(d, 2600, 1);
	for (int i = 0; i < n; i++)
		d->Iinv[i] = 0; /* the closed form's mechanism: sliding, no rolling */
	assert_int_equal(tw_dem_neighbours(d), 0);
}

static double closed_form_ratio(double mu)
{
	return 2 * (1 + mu) / (1 - mu);
}

/* The model: the FCC packing's peak stress ratio σ1/σ3 at the friction v[0]. */
static int fcc_peak_ratio(void *ctx, const double *v, double *out)
{
	struct tc_triaxial_test *t = ctx;
	struct tw_dem d;
	int rc;

	fcc_sample(&d);
	rc = tw_triaxial_test_sample(&d, 2600, v[0], S3, 0.005, t);
	tw_dem_free(&d);
	out[0] = 1 + t->peak_deviator_kPa * 1e3 / S3;
	return rc;
}

/* Calibrated on the friction to the closed form's peak at μ = 0.30, from the study's 0.45,
 * the packing gives back μ within 0.01. The DEM's peak stands within 2 % of the closed form
 * (test_twin_triaxial.c; 0.7 % at 0.45, 1.0 % at 0.30), and dμ = d(ratio) (1 − μ)² / 4: 2 % of
 * the ratio 3.71 is 0.009 of μ. The fit itself meets the ratio within 0.2 %. */
static void fcc_friction_is_recovered_from_its_closed_form_peak(void **state)
{
	const double mu = 0.30;
	struct tc_triaxial_test *t = calloc(1, sizeof(*t));
	struct tw_fit f;

	(void)state;
	assert_non_null(t);
	memset(&f, 0, sizeof(f));
	f.np = 1;
	f.nt = 1;
	f.p[0] = (struct tw_fit_param){"dem.friction", 0.01, 2, 0.45};
	f.t[0] = (struct tw_fit_target){"peak ratio", closed_form_ratio(mu),
					2e-3 * closed_form_ratio(mu)};
	f.eval = fcc_peak_ratio;
	f.ctx = t;
	f.log = stdout;
	f.max_evals = 20;
	assert_int_equal(tw_fit_run(&f), 0);
	printf("fcc: μ %.4f recovered (truth %.2f) in %d evaluations, ratio %.4f (closed form "
	       "%.4f)\n",
	       f.v[0], mu, f.evals, f.out[0], closed_form_ratio(mu));
	assert_true(f.met);
	assert_true(fabs(f.v[0] - mu) < 0.01);
	assert_true(f.evals <= 12);
	free(t);
}

/* ---- the fit on models with known answers ----------------------------------------------- */

static int product_and_sum(void *ctx, const double *v, double *out)
{
	int *calls = ctx;

	(*calls)++;
	out[0] = v[0] * v[1];
	out[1] = v[0] + v[1];
	out[2] = v[0] - v[1];
	return 0;
}

/* Three targets, two parameters (v0 = 3, v1 = 2 meets them all): met within tolerance, inside
 * the bounds, every evaluation counted. */
static void a_known_solution_is_met_within_its_tolerances(void **state)
{
	struct tw_fit f;
	int calls = 0;

	(void)state;
	memset(&f, 0, sizeof(f));
	f.np = 2;
	f.nt = 3;
	f.p[0] = (struct tw_fit_param){"a", 0.5, 10, 1};
	f.p[1] = (struct tw_fit_param){"b", 0.5, 10, 5};
	f.t[0] = (struct tw_fit_target){"a b", 6, 0.05};
	f.t[1] = (struct tw_fit_target){"a + b", 5, 0.05};
	f.t[2] = (struct tw_fit_target){"a - b", 1, 0.05};
	f.eval = product_and_sum;
	f.ctx = &calls;
	f.max_evals = 60;
	assert_int_equal(tw_fit_run(&f), 0);
	assert_true(f.met);
	assert_true(f.worst <= 1);
	assert_int_equal(calls, f.evals);
}

static int saturating(void *ctx, const double *v, double *out)
{
	(void)ctx;
	out[0] = 30 * v[0] / (1 + v[0]); /* below 30 whatever v */
	return 0;
}

/* A target beyond what the model can give: not met, the best point at the bound, within the
 * evaluations allowed. */
static void an_unreachable_target_is_not_met(void **state)
{
	struct tw_fit f;

	(void)state;
	memset(&f, 0, sizeof(f));
	f.np = 1;
	f.nt = 1;
	f.p[0] = (struct tw_fit_param){"v", 0.01, 2, 0.45};
	f.t[0] = (struct tw_fit_target){"φ", 37.4, 1.5};
	f.eval = saturating;
	f.max_evals = 15;
	assert_int_equal(tw_fit_run(&f), 0);
	assert_false(f.met);
	assert_true(f.worst > 1);
	assert_true(f.evals <= 15);
	assert_true(f.v[0] > 1.9); /* as far as the bound lets it */
}

/* stop_within: the first evaluation within every tolerance ends the fit; asked for a third
 * of it, the fit goes on to that, with more evaluations. */
static void stop_within_asks_for_a_margin(void **state)
{
	struct tw_fit f;
	double worst[2];
	int evals[2];

	(void)state;
	for (int k = 0; k < 2; k++) {
		memset(&f, 0, sizeof(f));
		f.np = 1;
		f.nt = 1;
		f.p[0] = (struct tw_fit_param){"v", 0.01, 5, 0.45};
		f.t[0] = (struct tw_fit_target){"q", 20, 1.0};
		f.eval = saturating;
		f.max_evals = 30;
		f.stop_within = k ? 0.3 : 0;
		assert_int_equal(tw_fit_run(&f), 0);
		assert_true(f.met);
		worst[k] = f.worst;
		evals[k] = f.evals;
		printf("stop_within %.1f: worst misfit %.3f of the tolerance, %d evaluations\n",
		       k ? 0.3 : 1.0, f.worst, f.evals);
	}
	assert_true(worst[0] > 0.3);
	assert_true(worst[1] <= 0.3);
	assert_true(evals[1] > evals[0]);
}

static void more_parameters_than_targets_are_refused(void **state)
{
	struct tw_fit f;
	int calls = 0;

	(void)state;
	memset(&f, 0, sizeof(f));
	f.np = 2;
	f.nt = 1;
	f.p[0] = (struct tw_fit_param){"a", 0.5, 10, 1};
	f.p[1] = (struct tw_fit_param){"b", 0.5, 10, 5};
	f.t[0] = (struct tw_fit_target){"a b", 6, 0.01};
	f.eval = product_and_sum;
	f.ctx = &calls;
	f.max_evals = 10;
	assert_int_equal(tw_fit_run(&f), -EINVAL);
	assert_non_null(strstr(tc_err_msg(), "2 parameters for 1 target"));
	assert_int_equal(calls, 0);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
	    cmocka_unit_test(a_known_solution_is_met_within_its_tolerances),
	    cmocka_unit_test(an_unreachable_target_is_not_met),
	    cmocka_unit_test(stop_within_asks_for_a_margin),
	    cmocka_unit_test(more_parameters_than_targets_are_refused),
	    cmocka_unit_test(fcc_friction_is_recovered_from_its_closed_form_peak),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
