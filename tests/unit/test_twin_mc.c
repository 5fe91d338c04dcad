/*
 * test_twin_mc.c - the Mohr–Coulomb gravel (`mc`) against closed forms: a trial stress beyond
 * the shear face returns along the non-dilatant flow (σ1 − f/2, σ2, σ3 + f/2 in any principal
 * frame), one beyond the tension cut-off along its associated flow, an elastic one stays; and a
 * composite whose cooled beam makes the gravel yield along the interface converges (the
 * initial-strain iteration, to a ratio of 1e-8) to a state in equilibrium whose yielding zones
 * lie on the yield surface and whose others lie inside it.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "tc_assert.h"

#include "../../twin/twin_internal.h"

/* RIG.md's gravel: E 280 MPa, ν 0.35, φ 37.4°, c 69.1 kPa, tension cut-off 10 kPa */
#define E_G   280e6
#define NU_G  0.35
#define PHI   (37.4 * M_PI / 180)
#define COH   69.1e3
#define T_CUT 10e3

static const double G_G = E_G / (2 * (1 + NU_G)), K_G = E_G / (3 * (1 - 2 * NU_G));

/* σ = R diag(p) Rᵀ in Voigt order (xx yy zz yz xz xy), R a fixed rotation. */
static void rotated(const double p[3], double s[6])
{
	const double a = 0.4, b = -0.7, c = 1.1;
	double R[3][3], Rx[3][3] = {{1, 0, 0}, {0, cos(a), -sin(a)}, {0, sin(a), cos(a)}};
	double Ry[3][3] = {{cos(b), 0, sin(b)}, {0, 1, 0}, {-sin(b), 0, cos(b)}};
	double Rz[3][3] = {{cos(c), -sin(c), 0}, {sin(c), cos(c), 0}, {0, 0, 1}}, T[3][3];

	for (int i = 0; i < 3; i++)
		for (int j = 0; j < 3; j++) {
			T[i][j] = 0;
			for (int k = 0; k < 3; k++)
				T[i][j] += Ry[i][k] * Rz[k][j];
		}
	for (int i = 0; i < 3; i++)
		for (int j = 0; j < 3; j++) {
			R[i][j] = 0;
			for (int k = 0; k < 3; k++)
				R[i][j] += Rx[i][k] * T[k][j];
		}
	memset(s, 0, 6 * sizeof(double));
	for (int k = 0; k < 3; k++) {
		s[0] += p[k] * R[0][k] * R[0][k];
		s[1] += p[k] * R[1][k] * R[1][k];
		s[2] += p[k] * R[2][k] * R[2][k];
		s[3] += p[k] * R[1][k] * R[2][k];
		s[4] += p[k] * R[0][k] * R[2][k];
		s[5] += p[k] * R[0][k] * R[1][k];
	}
}

static void assert_stress(const double *s, const double *expect, double eps)
{
	for (int i = 0; i < 6; i++)
		assert_near(s[i], expect[i], eps);
}

static void shear_face_returns_along_the_nondilatant_flow(void **state)
{
	/* tension positive: σ −20, −100, −500 kPa; f = σ1 − σ3 + (σ1 + σ3) sin φ − 2c cos φ */
	double p[3] = {-20e3, -100e3, -500e3}, s[6], want[6];
	double f = p[0] - p[2] + (p[0] + p[2]) * sin(PHI) - 2 * COH * cos(PHI);
	double q[3] = {p[0] - f / 2, p[1], p[2] + f / 2};

	(void)state;
	assert_true(f > 10e3);
	rotated(p, s);
	assert_int_equal(tw_mc_return(s, G_G, K_G, PHI, COH, T_CUT), 1);
	rotated(q, want);
	assert_stress(s, want, 1e-6 * 500e3);
	/* on the face, the mean stress kept (no dilation) */
	assert_near(q[0] - q[2] + (q[0] + q[2]) * sin(PHI) - 2 * COH * cos(PHI), 0, 1e-6);
	assert_near(s[0] + s[1] + s[2], p[0] + p[1] + p[2], 1e-6);
}

static void tension_cut_off_returns_along_its_flow(void **state)
{
	/* inside the shear face, beyond the cut-off: σ1 to the cut-off, the others by the
	 * same multiplier times (K − 2G/3) */
	double p[3] = {30e3, 20e3, 15e3}, s[6], want[6];
	double a1 = K_G + 4 * G_G / 3, a2 = K_G - 2 * G_G / 3, lam = (p[0] - T_CUT) / a1;
	double q[3] = {T_CUT, p[1] - lam * a2, p[2] - lam * a2};

	(void)state;
	assert_true(q[1] < T_CUT);
	rotated(p, s);
	assert_int_equal(tw_mc_return(s, G_G, K_G, PHI, COH, T_CUT), 1);
	rotated(q, want);
	assert_stress(s, want, 1e-6 * 30e3);
}

static void elastic_trial_stays(void **state)
{
	double p[3] = {-50e3, -150e3, -400e3}, s[6], s0[6];

	(void)state;
	assert_true(p[0] - p[2] + (p[0] + p[2]) * sin(PHI) - 2 * COH * cos(PHI) < 0);
	rotated(p, s);
	memcpy(s0, s, sizeof(s));
	assert_int_equal(tw_mc_return(s, G_G, K_G, PHI, COH, T_CUT), 0);
	assert_stress(s, s0, 0);
}

/* The shear and tension functions of a stress (Pa): the larger of the two. */
static double yield_fn(const double s[6])
{
	double w[3], v[3][3], hi, lo;

	tw_eig_sym3(s, w, v);
	hi = fmax(w[0], fmax(w[1], w[2]));
	lo = fmin(w[0], fmin(w[1], w[2]));
	return fmax(hi - lo + (hi + lo) * sin(PHI) - 2 * COH * cos(PHI), hi - T_CUT);
}

/* The halvings the convergence tests allow (twin.conf's mc_max_halvings; the twin's default
 * is none, docs/twin.md): this composite's iteration converges to 1e-8 where it may halve. */
#define TEST_HALVINGS 6

/* The unit composite: a quarter of the 260 × 100 × 50 mm beam on 50 mm of RIG.md's gravel,
 * 12.5 mm zones, the tack coat's springs between them; halving allowed (TEST_HALVINGS). */
static void build_composite(struct tw_fd *fd)
{
	struct tw_fd_params p = {0};

	p.quarter = 1;
	p.L = 0.26, p.W = 0.10, p.H = 0.05, p.Hg = 0.05, p.h = 0.0125;
	p.E_a = 7.5e9, p.nu_a = 0.25, p.rho_a = 2400;
	p.E_g = E_G, p.nu_g = NU_G, p.rho_g = 2600 * 0.76;
	p.kn_area = 550e6 / 1e-3, p.ks_area = p.kn_area;
	p.gravel_block = 1;
	assert_int_equal(tw_fd_build(fd, &p), 0);
	fd->mc = 1;
	fd->mc_G = G_G, fd->mc_K = K_G, fd->mc_phi = PHI, fd->mc_c = COH, fd->mc_t = T_CUT;
	assert_int_equal(fd->mc_max_halvings, TW_MC_HALVINGS_DEFAULT);
	fd->mc_max_halvings = TEST_HALVINGS;
}

/* The beam cooled by 30 °C at 38e-6/°C, the gravel at 8e-6/°C, in n equal steps (the plastic
 * strain follows the path); the side gauges' strains (µε) at 1/5 and 3/5 of the depth. */
static void cool_composite(struct tw_fd *fd, int n, double tol, int max_iter, double g[2])
{
	for (int k = 1; k <= n; k++) {
		for (int z = 0; z < fd->nzone; z++)
			fd->eps[z] = -30.0 * k / n * (fd->zmat[z] == 0 ? 38e-6 : 8e-6);
		assert_true(tw_fd_solve(fd, tol, max_iter) >= 1);
	}
	for (int i = 0; i < 2; i++) {
		double z = 0.05 + 0.05 * (1 - (i ? 0.6 : 0.2));
		double a[3] = {0.13 - 0.04, 0.10, z}, b[3] = {0.13 + 0.04, 0.10, z};

		g[i] = (tw_fd_disp(fd, 0, 0, b) - tw_fd_disp(fd, 0, 0, a)) / 0.08 * 1e6;
	}
}

/* the 0.5 °C path's gauges, for the coarse paths below */
static double g_fine[2];

static void cooled_composite_yields_along_the_interface_in_equilibrium(void **state)
{
	struct tw_fd fd;
	double *Ku, res = 0, load = 0, fmax_y = -HUGE_VAL, fmax_e = -HUGE_VAL;

	(void)state;
	build_composite(&fd);
	/* in steps of 0.5 °C, as the twin steps it */
	cool_composite(&fd, 60, 1e-8, 2000, g_fine);
	assert_int_equal(fd.mc_unconverged, 0);
	assert_true(fd.mc_worst <= 1e-8);
	/* the interface's shear is beyond the cohesion: a part of the gravel yields, not all */
	assert_true(fd.nyield > 0);
	assert_true(fd.nyield < fd.blk[1].nx * fd.blk[1].ny * fd.blk[1].nz);
	/* equilibrium: K u = the load of the eigenstrains and the plastic strains reached */
	Ku = calloc((size_t)fd.neq, sizeof(double));
	assert_non_null(Ku);
	tw_fd_rhs(&fd);
	tw_sp_matvec(&fd.sp, fd.u, Ku);
	for (int n = 0; n < fd.neq; n++) {
		res += fabs(Ku[n] - fd.rhs[n]);
		load += fabs(fd.rhs[n]);
	}
	assert_true(res <= 1e-6 * load);
	/* the yielding zones on the yield surface, the others inside it */
	for (int z = 0; z < fd.nzone; z++) {
		const struct tw_elastic *el = &fd.el[fd.zmat[z]];
		double e[6], s[6], f;

		if (fd.zmat[z] != 1)
			continue;
		tw_fd_zone_strain(&fd, z, e);
		for (int i = 0; i < 6; i++)
			e[i] -= fd.ep[6 * z + i] + (i < 3 ? fd.eps[z] : 0);
		for (int i = 0; i < 6; i++) {
			s[i] = 0;
			for (int k = 0; k < 6; k++)
				s[i] += el->D[i][k] * e[k];
		}
		f = yield_fn(s);
		if (fd.yield[z])
			fmax_y = fmax(fmax_y, fabs(f));
		else
			fmax_e = fmax(fmax_e, f);
	}
	assert_true(fmax_y <= 1e-4 * COH);
	assert_true(fmax_e <= 1e-4 * COH);
	free(Ku);
	tw_fd_free(&fd);
}

/*
 * Cooled in 3 °C steps, where the initial-strain iteration does not converge (it cycles at a
 * ratio of ~5e-4: the yield set changes by a few zones each iteration), each step is halved
 * until it does, with 60 iterations or 1000 and a tolerance of 1e-5 or 1e-7 alike: none is
 * left unconverged, and the answer stops depending on the tolerance and the cap but for the
 * path the sub-steps take. The plastic strain follows that path (the 0.5 °C path reads 0.2–0.4 %
 * from these; halving all its steps moves it by 0.16–0.29 %), hence the bound: 0.5 % between
 * the two (they are 0.06–0.11 % apart) and from the 0.5 °C path. Without the halving these steps stopped unconverged at the
 * cap, 1 % from the 0.5 °C path.
 */
static void coarse_steps_converge_by_halving_to_a_tolerance_free_answer(void **state)
{
	struct tw_fd fd;
	double g_loose[2], g_tight[2], g_capped[2];

	(void)state;
	assert_true(g_fine[0] < -1000); /* the 0.5 °C path ran (the test before) */
	build_composite(&fd);
	cool_composite(&fd, 10, 1e-5, 60, g_loose);
	assert_int_equal(fd.mc_unconverged, 0);
	assert_true(fd.mc_halvings > 0);
	assert_true(fd.mc_worst <= 1e-5);
	/* mc_max_halvings = 0 (the twin's default, test_twin.py): the same steps taken whole,
	 * each accepted as it stands and counted, none halved */
	tw_fd_reset(&fd);
	fd.mc_max_halvings = 0;
	cool_composite(&fd, 10, 1e-5, 60, g_capped);
	assert_int_equal(fd.mc_halvings, 0);
	assert_true(fd.mc_unconverged > 0);
	assert_true(fd.mc_worst > 1e-5);
	print_message("  unhalved: %d of 10 steps above the tolerance (worst ratio %.2g), gauges "
		      "%+.2f %%, %+.2f %% from the 0.5 °C path\n", fd.mc_unconverged, fd.mc_worst,
		      100 * (g_capped[0] / g_fine[0] - 1), 100 * (g_capped[1] / g_fine[1] - 1));
	fd.mc_max_halvings = TEST_HALVINGS;
	tw_fd_reset(&fd);
	cool_composite(&fd, 10, 1e-7, 1000, g_tight);
	assert_int_equal(fd.mc_unconverged, 0);
	assert_true(fd.mc_worst <= 1e-7);
	for (int i = 0; i < 2; i++) {
		assert_near(g_loose[i], g_tight[i], 5e-3 * fabs(g_tight[i]));
		assert_near(g_loose[i], g_fine[i], 5e-3 * fabs(g_fine[i]));
		assert_near(g_tight[i], g_fine[i], 5e-3 * fabs(g_fine[i]));
	}
	tw_fd_free(&fd);
}

/*
 * The sub-step control: a failure halves the sub-step; a longer one is tried after mc_wait
 * sub-steps have converged in a row, and each time it fails the wait doubles (to 16), so a
 * step that hovers at the tolerance (the −20 °C program, twin/MC.md) goes at the size that
 * converges instead of failing the longer one every other sub-step; a longer one that
 * converges halves the wait again, and the size reached is the next step's start.
 */
static void sub_steps_wait_longer_each_time_a_longer_one_fails(void **state)
{
	struct tw_fd fd = {0};
	int grew;

	(void)state;
	fd.mc_h = 1, fd.mc_wait = 1;
	tw_mc_next_size(&fd, 0, 0); /* the whole step fails */
	assert_true(fd.mc_h == 0.5);
	assert_int_equal(fd.mc_wait, 1);
	tw_mc_next_size(&fd, 1, 0); /* a half converges: the next is tried whole */
	assert_true(fd.mc_h == 1);
	/* it fails again: the wait doubles, twice as many halves before the next try */
	for (int round = 1; round <= 5; round++) {
		int need = 1 << round > 16 ? 16 : 1 << round;

		tw_mc_next_size(&fd, 0, 1);
		assert_true(fd.mc_h == 0.5);
		assert_int_equal(fd.mc_wait, need);
		for (int k = 1; k < need; k++) {
			tw_mc_next_size(&fd, 1, 0);
			assert_true(fd.mc_h == 0.5);
		}
		tw_mc_next_size(&fd, 1, 0);
		assert_true(fd.mc_h == 1);
	}
	/* the longer one converges at last: the wait halves, the size stays */
	grew = 1;
	tw_mc_next_size(&fd, 1, grew);
	assert_int_equal(fd.mc_wait, 8);
	assert_true(fd.mc_h == 1);
	/* a failure at a size reached by halving (not a longer try) leaves the wait */
	tw_mc_next_size(&fd, 0, 0);
	tw_mc_next_size(&fd, 0, 0);
	assert_true(fd.mc_h == 0.25);
	assert_int_equal(fd.mc_wait, 8);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(shear_face_returns_along_the_nondilatant_flow),
		cmocka_unit_test(tension_cut_off_returns_along_its_flow),
		cmocka_unit_test(elastic_trial_stays),
		cmocka_unit_test(cooled_composite_yields_along_the_interface_in_equilibrium),
		cmocka_unit_test(coarse_steps_converge_by_halving_to_a_tolerance_free_answer),
		cmocka_unit_test(sub_steps_wait_longer_each_time_a_longer_one_fails),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
