/*
 * test_twin_fd.c - the finite-difference continuum against closed forms: a free beam cooled
 * uniformly reads ε = α ΔT exactly at its gauges; a beam with an eigenstrain linear in depth
 * bends into a plane section and reads it exactly (the incompatible modes: no locking); an
 * elastic bar pulled at its end stretches by F L / (E A) and contracts laterally by ν.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"

#include "../../twin/twin_internal.h"

/* A quarter beam on its frictionless base, weightless (the weight adds a strain of 1e-8). */
static void build(struct tw_fd *fd, double L, double W, double H, double h)
{
	struct tw_fd_params p = {0};

	p.quarter = 1;
	p.support = 1;
	p.L = L, p.W = W, p.H = H, p.h = h;
	p.E_a = 7.5e9, p.nu_a = 0.25, p.rho_a = 0;
	assert_int_equal(tw_fd_build(fd, &p), 0);
}

/* Mean of ∂u_x/∂x over [L/2 - a, L/2 + a] on the side face at height z. */
static double gauge(const struct tw_fd *fd, double a, double z)
{
	double p0[3] = {fd->L / 2 - a, fd->W, z}, p1[3] = {fd->L / 2 + a, fd->W, z};

	return (tw_fd_disp(fd, 0, 0, p1) - tw_fd_disp(fd, 0, 0, p0)) / (2 * a);
}

static void free_beam_uniform_cooling_reads_alpha_dT(void **state)
{
	struct tw_fd fd;
	const double alpha = 38e-6, dT = -30;

	(void)state;
	build(&fd, 0.26, 0.10, 0.05, 0.005);
	for (int z = 0; z < fd.nzone; z++)
		fd.eps[z] = alpha * dT;
	assert_true(tw_fd_solve(&fd, 1e-9, 50) > 0);
	/* at both gauges, to round-off */
	assert_near(gauge(&fd, 0.04, 0.04) / (alpha * dT), 1.0, 1e-9);
	assert_near(gauge(&fd, 0.04, 0.02) / (alpha * dT), 1.0, 1e-9);
	tw_fd_free(&fd);
}

static void linear_eigenstrain_bends_into_a_plane_section(void **state)
{
	/* ε*(z) = a + b z: a free beam takes exactly that strain (no stress), its curvature b */
	struct tw_fd fd;
	const double a = -1e-3, b = -0.02; /* per m */

	(void)state;
	build(&fd, 0.26, 0.10, 0.05, 0.005);
	for (int z = 0; z < fd.nzone; z++)
		fd.eps[z] = a + b * fd.zc[3 * z + 2];
	assert_true(tw_fd_solve(&fd, 1e-9, 200) > 0);
	/* zone-constant eigenstrain: the beam takes the plane section of the staircase, the mean
	 * exact and the slope b (1 - 1/n²) for n zones through the depth (its least squares) */
	{
		int n = fd.blk[0].nz;
		double zb = 0.025, bn = b * (1 - 1.0 / (n * n));
		assert_near(gauge(&fd, 0.04, 0.04), a + b * zb + bn * (0.04 - zb), 1e-9);
		assert_near(gauge(&fd, 0.04, 0.02), a + b * zb + bn * (0.02 - zb), 1e-9);
	}
	/* the beam curls (ends up for b < 0 at the top... here the top contracts more) and lifts
	 * off its base except near the middle */
	{
		int on = 0;
		for (int s = 0; s < fd.nsup; s++)
			on += fd.sup_on[s];
		assert_true(on < fd.nsup / 2);
		assert_true(on >= 1);
	}
	tw_fd_free(&fd);
}

static void elastic_bar_stretches_by_FL_over_EA(void **state)
{
	/* a quarter bar 0.2 × 0.02 × 0.02 m, symmetric about x = L/2: a force F on each end face
	 * (as nodal forces) stretches it by F L / (E A), lateral strain -ν ε */
	struct tw_fd fd;
	const double L = 0.2, W = 0.02, H = 0.02, F = 1000.0, E = 7.5e9, nu = 0.25;
	const struct tw_block *B;
	int nface = 0;

	(void)state;
	{
		struct tw_fd_params p = {0};
		p.quarter = 1, p.support = 1, p.L = L, p.W = W, p.H = H, p.h = 0.005;
		p.E_a = E, p.nu_a = nu, p.rho_a = 0;
		assert_int_equal(tw_fd_build(&fd, &p), 0);
	}
	/* the end face x = L of the quarter (half the section, W/2 × H) carries F/2, shared by
	 * its grid points with the trapezoid weights */
	B = &fd.blk[0];
	for (int k = 0; k <= B->nz; k++)
		for (int j = 0; j <= B->ny; j++) {
			int n = B->nx + (B->nx + 1) * (j + (B->ny + 1) * k);
			double w = (j == 0 || j == B->ny ? 0.5 : 1) * (k == 0 || k == B->nz ? 0.5 : 1);
			fd.ext[fd.eq[3 * n]] = F / 2 * w / ((double)B->ny * B->nz);
			nface++;
		}
	assert_true(tw_fd_solve(&fd, 1e-9, 50) > 0);
	{
		double eps = F / (E * W * H);
		/* away from the ends (Saint-Venant), at mid-height */
		assert_near(gauge(&fd, 0.04, H / 2) / eps, 1.0, 1e-3);
		/* lateral: the side face moves in by ν ε W / 2 */
		{
			double x[3] = {L / 2 + 0.02, W, H / 2};
			assert_near(tw_fd_disp(&fd, 0, 1, x) / (-nu * eps * W / 2), 1.0, 2e-3);
		}
	}
	(void)nface;
	tw_fd_free(&fd);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(free_beam_uniform_cooling_reads_alpha_dT),
		cmocka_unit_test(linear_eigenstrain_bends_into_a_plane_section),
		cmocka_unit_test(elastic_bar_stretches_by_FL_over_EA),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
