/*
 * test_twin_demc_lattice.c - the DEM composite's coupled solve (twin_dem_couple.c) against
 * closed forms, on regular packings laid under a rigid beam (its modulus 10⁷ MPa, the tack
 * coat's 10⁶ MPa; the coarse bond to the face is then the coat's small spheres' contacts in
 * mean field, in series with the columns) and loaded by a force on the beam's bottom face:
 *  - compression: columns of two bonded spheres on the mould's floor; the beam's settlement
 *    is that of the columns' contacts in series (pair, floor), the columns in parallel;
 *  - shear with rolling resistance: one layer of spheres; each sphere is held by the face's
 *    bond above and the floor's contact below, and its rotation by the floor's rolling
 *    stiffness kr = ks r² alone, so that its compliance is 1/ks_face + 5/ks_floor (the face's
 *    share negligible here); without rolling resistance the layer has no shear stiffness;
 *  - a gravel contact bond breaks at its strength: two layers sheared, the pairs' bonds
 *    (dem.bond_shear_kPa) hold at 0.98 of bond_ss π r² and all break at 1.02, the contacts
 *    then held by friction;
 *  - the Newton solve follows contacts that close: one column in two has a gap under it (of
 *    eight sizes); the solve (dem_tangent = 1) meets 10⁻⁵ in at most 4 updates and the
 *    piecewise-linear settlement to 2 × 10⁻⁴ of it.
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
#include "../../twin/twin_dem_couple.h"

#define RAD    5e-3   /* the spheres' radius, m */
#define PITCH  2.4e-2 /* the columns' spacing: no contact between them */
#define GRADES 8      /* the gaps under the open columns: gap/8, 2 gap/8, ... gap */

static struct tc_config cfg;
static struct tc_twin_model *tw;
static struct tw_specimen *sp;
static double weight; /* the beam's, N */

static struct tw_specimen *composite_sp(struct tc_twin_model *t)
{
	struct tw_model *m = (struct tw_model *)t;

	for (int i = 0; i < m->nsp; i++)
		if (m->sp[i].kind == TW_COMPOSITE)
			return &m->sp[i];
	return NULL;
}

static int setup(void **state)
{
	struct tc_twin_opts o;
	struct tw_model *m;

	(void)state;
	tc_twin_opts_init(&o);
	o.gravel = "dem";
	o.size_cut_mm = 13.2;
	o.threads = 1;
	o.quiet = 1;
	cfg.mixture.E_MPa = 1e7; /* a rigid beam */
	if (tc_twin_create(&tw, &cfg, &o) < 0)
		return -1;
	sp = composite_sp(tw);
	m = (struct tw_model *)tw;
	m->cfg.il_modulus = m->cfg.pb_modulus = 1e12; /* a stiff tack coat */
	weight =
	    cfg.mixture.density_kg_m3 * 9.81 * m->cfg.beam[0] * m->cfg.beam[1] * m->cfg.beam[2];
	return sp ? 0 : -1;
}

static int teardown(void **state)
{
	(void)state;
	tc_twin_destroy(tw);
	return 0;
}

/* Columns of `layers` touching spheres on the floor, `gap` (m) under every second column's
 * lowest sphere, each column carrying its share of the beam's weight at rest. */
static int lattice(struct tw_packing *p, int layers, double gap)
{
	int nx = (int)(sp->L / PITCH), ny = (int)(sp->W / PITCH), ncol = nx * ny, n, k = 0;
	double w;

	memset(p, 0, sizeof(*p));
	n = ncol * layers;
	p->n = n;
	p->x = calloc((size_t)n * 3, sizeof(double));
	p->r = calloc((size_t)n, sizeof(double));
	p->c = calloc((size_t)n * 3, sizeof(*p->c));
	assert_non_null(p->x), assert_non_null(p->r), assert_non_null(p->c);
	p->L = sp->L, p->W = sp->W, p->H = 2 * RAD * layers + gap;
	w = weight / ncol;
	for (int col = 0; col < ncol; col++) {
		int ix = col % nx, iy = col / nx, open = gap > 0 && (ix + iy) % 2;
		double g = gap * (1 + col % GRADES) / GRADES;

		for (int l = 0; l < layers; l++) {
			int i = col * layers + l;

			p->x[3 * i] = (ix + 0.5) * sp->L / nx;
			p->x[3 * i + 1] = (iy + 0.5) * sp->W / ny;
			p->x[3 * i + 2] = RAD + 2 * RAD * l + gap;
			p->r[i] = RAD;
			if (l == 0) { /* the floor */
				p->c[k] = (struct tw_pcontact){
				    .i = i, .j = -5, .fn = open ? 0 : w, .gap = open ? g : 0};
				k++;
			}
			if (l + 1 < layers) {
				p->c[k] = (struct tw_pcontact){.i = i, .j = i + 1, .fn = w};
				k++;
			} else { /* the lid: the beam's weight at rest */
				p->c[k] = (struct tw_pcontact){.i = i, .j = -6, .fn = w};
				k++;
			}
		}
	}
	p->nc = k;
	return ncol;
}

/* The normal stiffness of the coarse-grained bond from a sphere of radius r touching the beam's
 * face to the face (tw_demc_coarse_bond: the coat's mean field, bounded by its small spheres'
 * contacts however stiff the coat's material), in series with the columns. */
static double face_kn(double r)
{
	struct tw_model *m = (struct tw_model *)tw;
	struct tw_demc_bond b;

	assert_int_equal(tw_demc_coarse_bond(&m->cfg, r, 0, &b), 1);
	return b.kn_c;
}

static void stiffnesses(double r1, double r2, double *kn, double *ks)
{
	struct tw_dem probe;
	struct tw_model *m = (struct tw_model *)tw;

	memset(&probe, 0, sizeof(probe));
	probe.E = m->cfg.contact_modulus;
	probe.kn_ks = m->cfg.kn_ks;
	tw_dem_contact_k(&probe, r1, r2, kn, ks);
}

/* The composite on the lattice, at rest, then loaded by F (N, total, on the face's grid
 * points evenly); returns the face's mean displacement along `axis` and the step's
 * iterations and ratio. */
static double load(struct tw_demc *d, int axis, double F, int *it, double *ratio)
{
	struct tw_fd *fd = tw_demc_fd(d);
	const struct tw_block *B = &fd->blk[0];
	int nface = (B->nx + 1) * (B->ny + 1);
	double u = 0;
	struct tc_twin_info info;

	tw_demc_reset(d);
	assert_true(tw_demc_solve(d, 0, 0) >= 0);
	for (int q = 0; q < nface; q++) {
		int e = fd->eq[3 * (B->node0 + q) + axis];
		if (e >= 0)
			fd->ext[e] = F / nface;
	}
	*it = tw_demc_solve(d, 1, 1);
	assert_true(*it >= 0);
	tw_demc_info(d, &info);
	*ratio = info.worst_ratio;
	for (int q = 0; q < nface; q++)
		u += fd->u[fd->eq[3 * (B->node0 + q) + axis]];
	return u / nface;
}

static struct tw_demc *build(int layers, double gap, int *ncol)
{
	struct tw_packing p;
	struct tw_demc *d;

	*ncol = lattice(&p, layers, gap);
	assert_int_equal(tw_demc_create_packed(&d, sp, &p), 0);
	return d;
}

static void a_bonded_lattice_settles_as_its_contacts_in_series(void **state)
{
	struct tw_model *m = (struct tw_model *)tw;
	struct tw_demc *d;
	double knp, ksp, knw, ksw, F = -2 * weight, u, ratio, expect;
	int ncol, it;

	(void)state;
	m->cfg.bond_sn = m->cfg.bond_ss = 1e8;
	d = build(2, 0, &ncol);
	stiffnesses(RAD, RAD, &knp, &ksp);
	stiffnesses(RAD, 0, &knw, &ksw);
	u = load(d, 2, F, &it, &ratio);
	expect = F / ncol * (1 / knp + 1 / knw + 1 / face_kn(RAD));
	assert_true(ratio < 1e-5);
	print_message("settlement %.6e expected %.6e\n", u, expect);
	assert_near(u, expect, 2e-3 * fabs(expect));
	tw_demc_destroy(d);
	m->cfg.bond_sn = m->cfg.bond_ss = 0;
}

static void rolling_resistance_gives_a_layer_its_shear_stiffness(void **state)
{
	struct tw_model *m = (struct tw_model *)tw;
	struct tw_demc *d;
	double knw, ksw, F = 0.1 * weight, u, ratio, expect;
	int ncol, it;

	(void)state;
	m->cfg.roll_mu = 1.0;
	d = build(1, 0, &ncol);
	stiffnesses(RAD, 0, &knw, &ksw);
	u = load(d, 0, F, &it, &ratio);
	expect = F / ncol * 5 / ksw;
	assert_true(ratio < 1e-5);
	print_message("shear %.6e expected %.6e\n", u, expect);
	assert_near(u, expect, 2e-3 * fabs(expect));
	tw_demc_destroy(d);
	m->cfg.roll_mu = 0;
}

static void a_contact_bond_breaks_at_its_strength(void **state)
{
	struct tw_model *m = (struct tw_model *)tw;
	struct tw_demc *d;
	double strength, u, ratio;
	int ncol, it, made, broken;

	(void)state;
	m->cfg.roll_mu = 1.0;
	m->cfg.bond_sn = 1e8;
	m->cfg.bond_ss = 500; /* Pa: below the floor's friction on the columns' weight */
	strength = m->cfg.bond_ss * M_PI * RAD * RAD;
	d = build(2, 0, &ncol);
	u = load(d, 0, 0.98 * strength * ncol, &it, &ratio);
	tw_demc_gravel_bonds(d, &made, &broken);
	assert_int_equal(made, ncol);
	assert_int_equal(broken, 0);
	assert_true(ratio < 1e-5 && u > 0);
	u = load(d, 0, 1.02 * strength * ncol, &it, &ratio);
	tw_demc_gravel_bonds(d, &made, &broken);
	assert_int_equal(broken, ncol);
	assert_true(ratio < 1e-5 && u > 0);
	tw_demc_destroy(d);
	m->cfg.roll_mu = m->cfg.bond_sn = m->cfg.bond_ss = 0;
}

static void the_newton_solve_follows_contacts_that_close(void **state)
{
	struct tw_model *m = (struct tw_model *)tw;
	struct tw_demc *d;
	double knw, ksw, gap = 2e-7, F, u, ratio, k, expect;
	int ncol, it;

	(void)state;
	d = build(1, gap, &ncol);
	stiffnesses(RAD, 0, &knw, &ksw);
	k = 1 / (1 / knw + 1 / face_kn(RAD));
	/* a settlement of 2 gaps: every gap closed, each column pressed by 2 gap less its own */
	{
		int nx = (int)(sp->L / PITCH), ny = (int)(sp->W / PITCH);
		double sum = 0;

		for (int c = 0; c < nx * ny; c++)
			if ((c % nx + c / nx) % 2)
				sum += gap * (1 + c % GRADES) / GRADES;
		expect = -2 * gap;
		F = -k * (ncol * 2 * gap - sum);
	}
	m->cfg.dem_tangent = 1;
	u = load(d, 2, F, &it, &ratio);
	assert_true(ratio < 1e-5);
	/* the gaps' closure found in one refactorisation each round: the piecewise-linear answer
	 * to the solve's round-off, where the ratio's 10⁻⁵ alone allows 10⁻³ of it */
	assert_true(it <= 4);
	assert_near(u, expect, 2e-4 * fabs(expect));
	m->cfg.dem_tangent = 0;
	tw_demc_destroy(d);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
	    cmocka_unit_test(a_bonded_lattice_settles_as_its_contacts_in_series),
	    cmocka_unit_test(rolling_resistance_gives_a_layer_its_shear_stiffness),
	    cmocka_unit_test(a_contact_bond_breaks_at_its_strength),
	    cmocka_unit_test(the_newton_solve_follows_contacts_that_close),
	};

	if (tc_config_load(&cfg, "config/rig.conf") < 0)
		return 1;
	return cmocka_run_group_tests(tests, setup, teardown);
}
