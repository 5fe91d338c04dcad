/*
 * test_twin_interlayer.c - the resolved interlayer's solver (twin_interlayer.c) against closed
 * forms, and the patch test of the DEM composite's coarse-grained bond against it:
 *  - a column of n bonded spheres between two rigid plates: compression (bonds and closed
 *    contacts) and tension (bonds alone) stiffness is the series spring's, 2n/(E π r) the
 *    compliance; in tension every bond carries the same force, so the peak is σc π r²;
 *  - one sphere between two plates in shear: the parallel bond's bending moment holds its
 *    rotation, F/δ = (ks/2) kb/(kb + r² ks) with ks = Ē π r, kb = Ē π r³/4 (L = r on a
 *    plate), and its first bond breaks where |Fs|/A or |M| r/I reaches its strength;
 *  - the patch: the coarse-grained bond (tw_demc_coarse_bond) against the resolved layer's
 *    normal and shear stiffness and tensile and shear strength, averaged over the gaps the coat
 *    reaches, for a particle of the cut size (9.5 mm) and one of 19 mm (tolerances below).
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../../core/core.h"
#include "../../twin/twin_interlayer.h"

/* the study's values (config/twin.conf's interlayer block) */
static const struct tw_il_mat study = {100e6, 450e6, 1.0, 100e6, 100e6};

/* n spheres of radius r stacked between a plate at z = 0 and one at z = −2 n r. */
static void column(struct tw_il_net *net, int n, double r)
{
	double up[3] = {0, 0, 1}, down[3] = {0, 0, -1};

	tw_il_init(net, &study);
	for (int i = 0; i < n; i++) {
		double x[3] = {0, 0, -(2 * i + 1) * r};
		assert_int_equal(tw_il_add_sphere(net, x, r), i);
	}
	{
		double xc[3] = {0, 0, 0};
		assert_true(tw_il_add_bond(net, 0, TW_IL_TOP, up, xc, r, r) >= 0);
	}
	for (int i = 0; i + 1 < n; i++)
		assert_true(tw_il_bond_spheres(net, i + 1, i) >= 0);
	{
		double xc[3] = {0, 0, -2 * n * r};
		assert_true(tw_il_add_bond(net, n - 1, TW_IL_BOTTOM, down, xc, r, r) >= 0);
	}
	net->ref[1][2] = -2 * n * r;
}

static void column_normal(void **state)
{
	const double r = 0.4e-3, z[6] = {0, 0, 1};
	(void)state;

	for (int n = 1; n <= 4; n++) {
		struct tw_il_net net;
		struct tw_il_motion m;
		struct tw_il_curve c;
		double F[6], kc = (study.Ec + study.Eb) * M_PI * r / (2 * n),
			     kt = study.Eb * M_PI * r / (2 * n);

		column(&net, n, r);
		memset(&m, 0, sizeof(m));
		m.top[2] = -1e-6;
		assert_int_equal(tw_il_solve(&net, &m, NULL, F), 0);
		assert_near(-F[2] / 1e-6, kc, 1e-9 * kc);
		for (int e = 0; e < net.nb; e++)
			net.b[e].lin = 0;
		m.top[2] = 1;
		assert_int_equal(tw_il_load(&net, &m, z, net.nb, &c), 0);
		assert_near(c.k, kt, 1e-9 * kt);
		assert_near(c.peak, study.sn * M_PI * r * r, 1e-6 * study.sn * M_PI * r * r);
		tw_il_free(&net);
	}
}

static void sphere_shear(void **state)
{
	const double r = 0.35e-3, x[6] = {1};
	double ks = study.Eb * M_PI * r, kb = study.Eb * M_PI * r * r * r / 4;
	double k = ks / 2 * kb / (kb + r * r * ks);
	/* per unit δ: u = δ/2, θ = r ks δ / (2 (r² ks + kb)); the plate's bond carries F = k δ
	 * and the bending moment kb θ */
	double th = r * ks / (2 * (r * r * ks + kb)), A = M_PI * r * r,
	       I = M_PI * r * r * r * r / 4;
	double sigma = kb * th * r / I, tau = k / A;
	double lam = fmin(study.sn / sigma, study.ss / tau);
	struct tw_il_net net;
	struct tw_il_motion m;
	struct tw_il_curve c;
	(void)state;

	column(&net, 1, r);
	memset(&m, 0, sizeof(m));
	m.top[0] = 1;
	assert_int_equal(tw_il_load(&net, &m, x, net.nb, &c), 0);
	assert_near(c.k, k, 1e-9 * k);
	/* the bending, not the shear force, breaks it: the closed form's point */
	assert_true(study.sn / sigma < study.ss / tau);
	assert_near(c.first, lam * k, 1e-9 * lam * k);
	tw_il_free(&net);
}

/* The patch: the four figures (normal and shear stiffness, tensile and shear strength),
 * averaged over 8 gaps, against the resolved layer, for the cut size and twice it. What the
 * mean field reaches: all four within 6 % at the cut size; at 19 mm the stiffnesses within 7 %,
 * the tensile strength within 5 %, but the shear strength +33 %: the resolved layer of a large
 * particle breaks in shear at 0.75 of its tensile peak, first at the free inner edge of the
 * coat round the particle's top, which the mean field does not see (docs/twin-dem.md, the
 * interlayer). The column bond the
 * mean field replaced was 13 times as stiff here at the cut size and 64 % stronger. */
static const double tol[2][4] = {{0.05, 0.05, 0.06, 0.05}, {0.07, 0.07, 0.05, 0.35}};

static void patch_one(const struct tw_cfg *cf, double R, const double *t)
{
	struct tw_il_patch rows[8], s;

	assert_int_equal(tw_il_patch_gaps(cf, R, 8, rows, &s), 0);
	print_message("R %.2f mm: kt %+.1f %%, ks %+.1f %%, Ft %+.1f %%, Fs %+.1f %%\n", R * 1e3,
		      100 * (s.kt[1] / s.kt[0] - 1), 100 * (s.ks[1] / s.ks[0] - 1),
		      100 * (s.Ft[1] / s.Ft[0] - 1), 100 * (s.Fs[1] / s.Fs[0] - 1));
	assert_near(s.kt[1] / s.kt[0], 1, t[0]);
	assert_near(s.ks[1] / s.ks[0], 1, t[1]);
	assert_near(s.Ft[1] / s.Ft[0], 1, t[2]);
	assert_near(s.Fs[1] / s.Fs[0], 1, t[3]);
}

static void patch(void **state)
{
	struct tc_config rig;
	struct tc_twin_opts o;
	struct tw_cfg cf;
	(void)state;

	assert_int_equal(tc_config_load(&rig, "config/rig.conf"), 0);
	tc_twin_opts_init(&o);
	o.quiet = 1;
	assert_int_equal(tw_cfg_load(&cf, &rig, &o), 0);
	patch_one(&cf, cf.size_cut / 2, tol[0]);
	patch_one(&cf, cf.size_cut, tol[1]);
	tc_config_free(&rig);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
	    cmocka_unit_test(column_normal),
	    cmocka_unit_test(sphere_shear),
	    cmocka_unit_test(patch),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
