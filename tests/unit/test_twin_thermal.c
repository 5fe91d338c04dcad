/*
 * test_twin_thermal.c - the twin's heat conduction against the series solution of a slab whose
 * two faces are brought to a new temperature at t = 0 (the side faces insulated: 1-D), and a
 * steady ramp's lag against its closed form.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"

#include "../../twin/twin_internal.h"

/* T(z, t) of a slab 0..L at T0, faces at Ts from t = 0, κ = k / ρc. */
static double series(double z, double t, double L, double kappa, double T0, double Ts)
{
	double s = 0;

	for (int n = 0; n < 400; n++) {
		double m = 2 * n + 1;
		s += 4 / (m * M_PI) * sin(m * M_PI * z / L) *
		     exp(-m * m * M_PI * M_PI * kappa * t / (L * L));
	}
	return Ts + (T0 - Ts) * s;
}

static void make_slab(struct tw_thermal *th, double dt, double dz, int nz)
{
	struct tw_thermal_mat m[2] = {{1.36, 2400 * 1080.0}, {1.36, 2400 * 1080.0}};
	struct tw_box_faces f = {-1, -1, -1, -1, TC_FACE_EXPOSED, TC_FACE_EXPOSED, 0};
	struct tc_thermal_bc bc = {{INFINITY, INFINITY, 0}};
	int cells[64] = {0};

	assert_int_equal(tw_thermal_init(th, 3, 3, nz, 0.005, 0.005, dz, cells, m, 2, &f, &bc, dt,
					 10.0),
			 0);
}

static void slab_against_the_series_solution(void **state)
{
	const double L = 0.05, kappa = 1.36 / (2400 * 1080.0);
	struct tw_thermal th;
	int nz = 41; /* 1.25 mm */

	(void)state;
	make_slab(&th, 10.0, L / (nz - 1), nz);
	for (int step = 1; step <= 360; step++) { /* one hour */
		tw_thermal_step(&th, -20.0);
		if (step % 120 == 0) { /* 20, 40, 60 min (the step at t = 0 is the worst case of a
					* θ = 1/2 scheme; the chamber's air has none) */
			double t = step * 10.0;
			for (int k = 0; k < nz; k += 5) {
				double z = k * L / (nz - 1);
				/* within 0.15 % of the 30 °C step */
				assert_near(tw_thermal_at(&th, 1, 1, k),
					    series(z, t, L, kappa, 10.0, -20.0), 0.045);
			}
		}
	}
	tw_thermal_free(&th);
}

static void steady_ramp_lags_by_its_closed_form(void **state)
{
	/* faces falling at r: the centre lags by r L² / (8 κ) once the transient is gone */
	const double L = 0.05, kappa = 1.36 / (2400 * 1080.0), r = 10.0 / 3600;
	struct tw_thermal th;
	int nz = 21;
	double air = 10;

	(void)state;
	make_slab(&th, 30.0, L / (nz - 1), nz);
	for (int step = 1; step <= 360; step++) { /* three hours at 10 °C/h */
		air -= r * 30.0;
		tw_thermal_step(&th, air);
	}
	assert_near(tw_thermal_at(&th, 1, 1, nz / 2) - air, r * L * L / (8 * kappa), 0.01);
	tw_thermal_free(&th);
}

static void insulated_faces_conserve_heat(void **state)
{
	struct tw_thermal_mat m[2] = {{1.2, 1.2e6}, {1.36, 2.6e6}};
	struct tw_box_faces f = {-1, TC_FACE_MOULD, -1, TC_FACE_MOULD, TC_FACE_MOULD, TC_FACE_MOULD,
				 99};
	struct tc_thermal_bc bc = {{INFINITY, INFINITY, 0}};
	int cells[8] = {1, 1, 1, 0, 0, 0, 0, 0};
	struct tw_thermal th;
	double e0 = 0, e1 = 0;

	(void)state;
	assert_int_equal(tw_thermal_init(&th, 5, 4, 7, 0.005, 0.005, 0.005, cells, m, 2, &f, &bc,
					 20.0, 0.0),
			 0);
	/* a hot spot, then nothing leaves: the heat content stays */
	th.T[0] = 50;
	for (int n = 0; n < 5 * 4 * 7; n++)
		e0 += th.cap[n] * th.T[n];
	for (int s = 0; s < 200; s++)
		tw_thermal_step(&th, -30.0);
	for (int n = 0; n < 5 * 4 * 7; n++)
		e1 += th.cap[n] * th.T[n];
	assert_near(e1, e0, 1e-9 * fabs(e0));
	tw_thermal_free(&th);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(slab_against_the_series_solution),
		cmocka_unit_test(steady_ramp_lags_by_its_closed_form),
		cmocka_unit_test(insulated_faces_conserve_heat),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
