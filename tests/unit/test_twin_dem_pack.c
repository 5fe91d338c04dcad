/*
 * test_twin_dem_pack.c - the packing's measures against closed forms: a sphere's volume in a
 * box (a cap, a half, a quarter, an eighth); the solid fraction of simple cubic and
 * face-centred cubic lattices (π/6, π/(3√2)) in boxes whose sides are whole cells, placed
 * anywhere (the spheres cut at every edge and corner); a packing's interior porosity with its
 * wall band left out (a lattice set off from the mould's walls, loose there) and its whole
 * mould's; the coordination, with a rattler and open near pairs that do not count.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"

#include <stdlib.h>
#include <string.h>

#include "../../twin/twin_internal.h"

static void a_sphere_in_a_box_is_its_cap_half_quarter_eighth(void **state)
{
	const double x[3] = {0.1, 0.2, 0.3}, R = 0.05, V = 4.0 / 3 * M_PI * R * R * R, h = 0.013;
	const double big = 1;
	double lo[3], hi[3];

	(void)state;
	for (int a = 0; a < 3; a++) {
		lo[a] = x[a] - big;
		hi[a] = x[a] + big;
	}
	assert_near(tw_sphere_box_volume(x, R, lo, hi), V, 1e-12 * V);
	/* a cap of height h: π h² (3R − h) / 3, cut by a side (x) wall, not the floor */
	hi[0] = x[0] - R + h;
	assert_near(tw_sphere_box_volume(x, R, lo, hi), M_PI * h * h * (3 * R - h) / 3, 1e-10 * V);
	hi[0] = x[0];
	assert_near(tw_sphere_box_volume(x, R, lo, hi), V / 2, 1e-10 * V);
	lo[1] = x[1];
	assert_near(tw_sphere_box_volume(x, R, lo, hi), V / 4, 1e-10 * V);
	hi[2] = x[2];
	assert_near(tw_sphere_box_volume(x, R, lo, hi), V / 8, 1e-10 * V);
	lo[2] = x[2] + R;
	assert_near(tw_sphere_box_volume(x, R, lo, hi), 0, 0);
}

/* A lattice's spheres: cells [c0, c1) in each direction of side a, `per` spheres a cell at
 * the offsets off (in cells), radius r. */
static int lattice(double a, int c0, int c1, const double (*off)[3], int per, double r, double **x,
		   double **rr)
{
	int m = c1 - c0, n = m * m * m * per, k = 0;

	*x = malloc(3 * (size_t)n * sizeof(double));
	*rr = malloc((size_t)n * sizeof(double));
	assert_non_null(*x);
	assert_non_null(*rr);
	for (int i = c0; i < c1; i++)
		for (int j = c0; j < c1; j++)
			for (int l = c0; l < c1; l++)
				for (int p = 0; p < per; p++, k++) {
					(*x)[3 * k] = (i + off[p][0]) * a;
					(*x)[3 * k + 1] = (j + off[p][1]) * a;
					(*x)[3 * k + 2] = (l + off[p][2]) * a;
					(*rr)[k] = r;
				}
	return n;
}

/* In a box of whole cells placed anywhere, the solid fraction is the lattice's. */
static void lattices_fill_whole_cells_anywhere_at_their_closed_form(void **state)
{
	static const double sc[1][3] = {{0, 0, 0}};
	static const double fcc[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
	const double a = 7e-3, lo[3] = {0.13 * a, 0.71 * a, -0.37 * a};
	const double hi[3] = {lo[0] + 3 * a, lo[1] + 2 * a, lo[2] + 4 * a}, V = 24 * a * a * a;
	double *x, *r;
	int n;

	(void)state;
	n = lattice(a, -2, 6, sc, 1, a / 2, &x, &r);
	assert_near(tw_solid_in_box(x, r, n, lo, hi) / V, M_PI / 6, 1e-10);
	free(x), free(r);
	n = lattice(a, -2, 6, fcc, 4, a / (2 * sqrt(2)), &x, &r);
	assert_near(tw_solid_in_box(x, r, n, lo, hi) / V, M_PI / (3 * sqrt(2)), 1e-10);
	free(x), free(r);
}

/*
 * A simple cubic lattice of touching spheres (diameter a) set off half a cell from each wall
 * of its mould, (m + 1) a a side, and from its lid: the mould's porosity counts the loose gap
 * along the walls, 1 − m³ π / (6 (m + 1)³); the interior (one mean diameter, a, left out along
 * every wall) is whole cells of the lattice: π/6's complement. The fines phase (its mass
 * fraction P) gives the layer's porosity 1 − (1 − n_s) / (1 − P).
 */
static void the_interior_leaves_out_the_walls_loose_band(void **state)
{
	static const double sc[1][3] = {{0, 0, 0}};
	const double a = 10e-3;
	const int m = 5;
	struct tw_packing p;
	struct tw_cfg c;

	(void)state;
	memset(&p, 0, sizeof(p));
	memset(&c, 0, sizeof(c));
	p.n = lattice(a, 1, m + 1, sc, 1, a / 2, &p.x, &p.r);
	p.L = p.W = p.H = (m + 1) * a;
	c.size_cut = 9.5e-3;
	c.fines = 0;
	tw_packing_measure(&p, &c);
	assert_near(p.fig.band, a, 1e-15);
	assert_near(p.fig.n_interior, 1 - M_PI / 6, 1e-10);
	assert_near(p.fig.n_whole, 1 - m * m * m * M_PI / (6.0 * (m + 1) * (m + 1) * (m + 1)),
		    1e-10);
	assert_near(p.fig.fines_frac, 0, 0);
	assert_near(tw_layer_porosity(0.36, 0.15), 1 - 0.64 / 0.85, 1e-15);
	tw_packing_free(&p);
}

/* The lattice's m³ spheres, each touching its six neighbours (overlap 1 µm), one more sphere
 * touching only one of them (a rattler), and near pairs that are open (gap > 0). */
static void coordination_counts_closed_contacts_and_leaves_out_rattlers(void **state)
{
	static const double sc[1][3] = {{0, 0, 0}};
	const double a = 10e-3;
	const int m = 4, N = m * m * m;
	struct tw_packing p;
	struct tw_cfg c;
	long pairs = 0;
	int k = 0;

	(void)state;
	memset(&p, 0, sizeof(p));
	memset(&c, 0, sizeof(c));
	p.n = lattice(a, 0, m, sc, 1, a / 2, &p.x, &p.r);
	p.x = realloc(p.x, 3 * (size_t)(N + 1) * sizeof(double));
	p.r = realloc(p.r, (size_t)(N + 1) * sizeof(double));
	p.c = calloc(8 * (size_t)N, sizeof(*p.c));
	assert_non_null(p.x);
	assert_non_null(p.r);
	assert_non_null(p.c);
	p.x[3 * N] = -a, p.x[3 * N + 1] = 0, p.x[3 * N + 2] = 0; /* beside particle 0 */
	p.r[N] = a / 2;
	p.n = N + 1;
	for (int i = 0; i < N; i++)
		for (int j = i + 1; j < N; j++) {
			double d2 = 0;

			for (int e = 0; e < 3; e++)
				d2 += (p.x[3 * i + e] - p.x[3 * j + e]) *
				      (p.x[3 * i + e] - p.x[3 * j + e]);
			if (d2 < 1.01 * a * a) {
				p.c[k++] = (struct tw_pcontact){.i = i, .j = j, .gap = -1e-6};
				pairs++;
			} else if (d2 < 2.01 * a * a && k < 4 * N) { /* a diagonal: open */
				p.c[k++] = (struct tw_pcontact){.i = i, .j = j, .gap = 1e-4};
			}
		}
	p.c[k++] = (struct tw_pcontact){.i = 0, .j = N, .gap = -1e-6};
	p.nc = k;
	p.L = p.W = p.H = m * a;
	c.size_cut = 9.5e-3;
	tw_packing_measure(&p, &c);
	assert_int_equal(pairs, 3 * m * m * (m - 1));
	assert_near(p.fig.coord, (2.0 * pairs + 2) / (N + 1), 1e-12);
	assert_int_equal(p.fig.rattlers, 1);
	assert_near(p.fig.coord_mech, 2.0 * pairs / N, 1e-12);
	tw_packing_free(&p);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
	    cmocka_unit_test(a_sphere_in_a_box_is_its_cap_half_quarter_eighth),
	    cmocka_unit_test(lattices_fill_whole_cells_anywhere_at_their_closed_form),
	    cmocka_unit_test(the_interior_leaves_out_the_walls_loose_band),
	    cmocka_unit_test(coordination_counts_closed_contacts_and_leaves_out_rattlers),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
