/*
 * test_twin_dem.c - the DEM kernel against closed forms: two spheres pressed together push
 * apart with the linear contact law (kn = E* π r̄² / (r1 + r2)); sheared, the tangential
 * spring grows as ks times the slip until the Coulomb limit μ fn; a sphere oscillating on a
 * wall keeps its energy without damping and, with Cundall's local damping α, loses the share
 * (1 − α)/(1 + α) of it each half cycle; the neighbour list finds every pair a brute-force
 * search finds; two threads give the same positions, velocities, forces and neighbour list as
 * one, bit for bit, wherever they part the particles and when the second sleeps between
 * steps; every vector path the CPU runs (AVX-512, AVX2) gives the generic loop's bits.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"

#include <gsl/gsl_rng.h>
#include <time.h>
#include <string.h>

#include "../../twin/twin_internal.h"

static void two(struct tw_dem *d, double r1, double r2, double gap)
{
	assert_int_equal(tw_dem_alloc(d, 2, 1), 0);
	d->r[0] = r1, d->r[1] = r2;
	d->x[0] = 0, d->x[3] = r1 + r2 + gap;
	d->E = 100e6;
	d->kn_ks = 1.4;
	d->mu = 0.45;
	d->damp = 0;
	tw_dem_masses(d, 2600, 0);
}

static void two_spheres_follow_the_linear_contact_law(void **state)
{
	struct tw_dem d;
	const double r1 = 3e-3, r2 = 5e-3, ov = 2e-6;
	double kn, ks;

	(void)state;
	two(&d, r1, r2, -ov);
	d.dt = 1e-9; /* one evaluation at the overlap given */
	tw_dem_step(&d);
	kn = d.E * M_PI * r1 * r1 / (r1 + r2);
	assert_near(d.f[0], -kn * ov, 1e-9 * kn * ov);
	assert_near(d.f[3], kn * ov, 1e-9 * kn * ov);
	tw_dem_contact_k(&d, r1, r2, &kn, &ks);
	assert_near(ks, kn / 1.4, 1e-12 * kn);
	/* apart: no force */
	tw_dem_free(&d);
	two(&d, r1, r2, 1e-7);
	tw_dem_step(&d);
	assert_near(d.f[0], 0, 0);
	tw_dem_free(&d);
}

static void shear_grows_as_ks_slip_until_coulomb(void **state)
{
	struct tw_dem d;
	const double r = 4e-3, ov = 5e-6, v = 1.0;
	double kn, ks, fn, s = 0;

	(void)state;
	two(&d, r, r, -ov);
	tw_dem_contact_k(&d, r, r, &kn, &ks);
	fn = kn * ov;
	d.dt = 1e-7;
	d.minv[0] = d.minv[1] = 0; /* held: the velocities stay as set */
	d.Iinv[0] = d.Iinv[1] = 0;
	d.v[4] = v; /* sphere 1 slides along +y */
	for (int k = 1; k <= 400; k++) {
		tw_dem_step(&d);
		s += v * d.dt;
		/* the tangential force on sphere 1 opposes its slip */
		double nv[3], dist = 0, fdn = 0, ft, expect = ks * s < 0.45 * fn ? ks * s : 0.45 * fn;
		for (int c = 0; c < 3; c++) {
			nv[c] = d.x[3 + c] - d.x[c];
			dist += nv[c] * nv[c];
		}
		dist = sqrt(dist);
		/* the limit with the overlap of now (sliding apart reduces it a little) */
		if (ks * s >= 0.45 * fn)
			expect = 0.45 * kn * (2 * r - dist);
		for (int c = 0; c < 3; c++)
			fdn += d.f[3 + c] * nv[c] / dist;
		ft = d.f[4] - fdn * nv[1] / dist;
		assert_near(ft, -expect, 1e-3 * expect);
	}
	assert_true(ks * s > 0.45 * fn); /* the limit was reached */
	tw_dem_free(&d);
}

/* Peaks of the kinetic energy of a sphere oscillating on the floor under gravity. */
static void bounce(double alpha, double *ratio, double *drift)
{
	struct tw_dem d;
	const double r = 5e-3;
	double kn, ks, dlt, ke_prev = -1, peaks[8], last = 0;
	int np = 0, rising = 0;

	assert_int_equal(tw_dem_alloc(&d, 1, 1), 0);
	d.r[0] = r;
	d.E = 100e6;
	d.kn_ks = 1.4;
	d.damp = alpha;
	d.g = 9.81;
	d.lo[2] = 0;
	d.wall_on[4] = 1;
	tw_dem_masses(&d, 2600, 0);
	tw_dem_contact_k(&d, r, 0, &kn, &ks);
	dlt = d.m[0] * d.g / kn; /* equilibrium overlap */
	d.x[2] = r - 1.5 * dlt;	 /* pressed half as much again: oscillates about it */
	d.dt /= 10;
	for (long k = 0; k < 200000 && np < 8; k++) {
		double ke;
		tw_dem_step(&d);
		ke = tw_dem_kinetic(&d);
		if (ke > ke_prev)
			rising = 1;
		else if (rising && ke < ke_prev) {
			peaks[np++] = ke_prev; /* passing the equilibrium */
			rising = 0;
		}
		ke_prev = ke;
		last = ke;
	}
	(void)last;
	assert_true(np >= 3);
	*ratio = peaks[1] / peaks[0];
	*drift = peaks[np - 1] / peaks[0];
	tw_dem_free(&d);
}

static void local_damping_removes_its_share_each_half_cycle(void **state)
{
	double ratio, drift;

	(void)state;
	bounce(0.0, &ratio, &drift);
	assert_near(drift, 1.0, 0.01); /* undamped: the energy stays */
	bounce(0.7, &ratio, &drift);
	assert_near(ratio, (1 - 0.7) / (1 + 0.7), 0.01);
	bounce(0.3, &ratio, &drift);
	assert_near(ratio, (1 - 0.3) / (1 + 0.3), 0.01);
}

static void neighbour_list_finds_every_pair(void **state)
{
	struct tw_dem d;
	gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
	const int n = 800;
	int listed = 0, brute = 0;

	(void)state;
	assert_int_equal(tw_dem_alloc(&d, n, 1), 0);
	for (int i = 0; i < n; i++) {
		d.r[i] = 1e-3 + 4e-3 * gsl_rng_uniform(rng);
		for (int c = 0; c < 3; c++)
			d.x[3 * i + c] = 0.08 * gsl_rng_uniform(rng);
	}
	d.skin = 0.5e-3;
	assert_int_equal(tw_dem_neighbours(&d), 0);
	for (int i = 0; i < n; i++)
		for (int j = i + 1; j < n; j++) {
			double q = 0, cut = d.r[i] + d.r[j] + d.skin;
			for (int c = 0; c < 3; c++)
				q += (d.x[3 * i + c] - d.x[3 * j + c]) * (d.x[3 * i + c] - d.x[3 * j + c]);
			if (q < cut * cut) {
				int found = 0;
				brute++;
				for (int k = d.nb_start[i]; k < d.nb_start[i + 1]; k++)
					found |= d.nb_j[k] == j;
				assert_true(found);
			}
		}
	listed = d.nb_n;
	assert_int_equal(listed, brute);
	gsl_rng_free(rng);
	tw_dem_free(&d);
}

/* A box of 13 × 13 × `layers` spheres pressed together, shaken, with friction, gravity and
 * walls: `steps` steps on `threads` threads, `pause_us` microseconds apart, by the kernel's
 * vector path `path` (NULL: the widest the CPU runs). */
static void shaken_box_by(struct tw_dem *d, int threads, int layers, int steps, int pause_us,
			  const char *path)
{
	gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
	const int m = 13, n = m * m * layers;
	const double a = 2e-3;
	const struct timespec pause = {0, 1000L * pause_us};

	assert_int_equal(tw_dem_alloc(d, n, threads), 0);
	if (path)
		assert_int_equal(tw_dem_set_path(d, path), 0);
	for (int i = 0; i < n; i++) {
		d->r[i] = 0.52 * a * (1 + 0.1 * gsl_rng_uniform(rng));
		d->x[3 * i] = (i % m + 0.5) * a;
		d->x[3 * i + 1] = ((i / m) % m + 0.5) * a;
		d->x[3 * i + 2] = (i / (m * m) + 0.5) * a;
		for (int c = 0; c < 3; c++)
			d->v[3 * i + c] = 0.05 * (gsl_rng_uniform(rng) - 0.5);
	}
	for (int k = 0; k < 3; k++) {
		d->lo[k] = 0;
		d->hi[k] = (k < 2 ? m : layers) * a;
		d->wall_on[2 * k] = d->wall_on[2 * k + 1] = 1;
	}
	d->E = 100e6;
	d->kn_ks = 1.4;
	d->mu = 0.45;
	d->mu_wall = 0.3;
	d->damp = 0.7;
	d->g = 9.81;
	d->skin = 0.05e-3;
	tw_dem_masses(d, 2600, 1);
	for (int k = 0; k < steps; k++) {
		tw_dem_step(d);
		if (pause_us > 0)
			nanosleep(&pause, NULL);
	}
	gsl_rng_free(rng);
}

static void shaken_box(struct tw_dem *d, int threads, int layers, int steps, int pause_us)
{
	shaken_box_by(d, threads, layers, steps, pause_us, NULL);
}

/* Everything a step leaves, and the neighbour list it made, the same bit for bit in a and b. */
static void assert_same_bits(const struct tw_dem *a, const struct tw_dem *b)
{
	size_t v3 = 3 * (size_t)a->n * sizeof(double);

	assert_int_equal(a->rebuilds, b->rebuilds);
	assert_memory_equal(a->x, b->x, v3);
	assert_memory_equal(a->v, b->v, v3);
	assert_memory_equal(a->w, b->w, v3);
	assert_memory_equal(a->f, b->f, v3);
	assert_memory_equal(a->tq, b->tq, v3);
	assert_memory_equal(a->wall_force, b->wall_force, sizeof(a->wall_force));
	assert_int_equal(a->ncontacts, b->ncontacts);
	assert_true(a->mean_unbal == b->mean_unbal && a->mean_contact == b->mean_contact);
	assert_int_equal(a->nb_n, b->nb_n);
	assert_memory_equal(a->nb_start, b->nb_start, ((size_t)a->n + 1) * sizeof(int));
	assert_memory_equal(a->nb_j, b->nb_j, (size_t)a->nb_n * sizeof(int));
	assert_memory_equal(a->nb_ft, b->nb_ft, 3 * (size_t)a->nb_n * sizeof(double));
}

static void two_threads_give_the_same_bits_as_one(void **state)
{
	struct tw_dem a, b;

	(void)state;
	/* 14 and 15 layers: the threads part the particles at different places, the second
	 * part's first particles (the band the first part's pairs reach) moved by the first
	 * thread; both list builds split between the threads too */
	for (int layers = 14; layers <= 15; layers++) {
		shaken_box(&a, 1, layers, 150, 0);
		shaken_box(&b, 2, layers, 150, 0);
		assert_true(a.n > 2000); /* large enough for the second thread */
		assert_true(a.rebuilds > 2 && a.ncontacts > a.n);
		assert_true(b.split > 0 && b.split < b.n && b.band_end > b.split);
		assert_same_bits(&a, &b);
		tw_dem_free(&a);
		tw_dem_free(&b);
	}
}

/* Steps far apart (a caller that does other work between them): the second thread sleeps
 * between steps and wakes for each, and the figures are those of one thread. */
static void two_threads_wake_for_each_step_with_the_same_bits(void **state)
{
	struct tw_dem a, b;

	(void)state;
	shaken_box(&a, 1, 14, 40, 0);
	shaken_box(&b, 2, 14, 40, 3000);
	assert_true(a.rebuilds > 1);
	assert_same_bits(&a, &b);
	tw_dem_free(&a);
	tw_dem_free(&b);
}

/* Each vector path this CPU runs (AVX-512, AVX2, the generic loop GCC vectorises) gives the
 * generic path's bits, on two threads; one it cannot run is refused by name. */
static void every_vector_path_gives_the_same_bits(void **state)
{
	const char *paths[] = {"avx512", "avx2"};
	struct tw_dem a, b;
	int ran = 0;

	(void)state;
	shaken_box_by(&a, 2, 14, 100, 0, "generic");
	assert_true(a.rebuilds > 1 && a.ncontacts > a.n);
	for (int p = 0; p < 2; p++) {
		assert_int_equal(tw_dem_alloc(&b, 8, 1), 0);
		int rc = tw_dem_set_path(&b, paths[p]);
		tw_dem_free(&b);
		if (rc == -ENOTSUP) {
			assert_non_null(strstr(tc_err_msg(), paths[p]));
			continue;
		}
		assert_int_equal(rc, 0);
		shaken_box_by(&b, 2, 14, 100, 0, paths[p]);
		assert_same_bits(&a, &b);
		tw_dem_free(&b);
		ran++;
	}
	assert_int_equal(tw_dem_alloc(&b, 8, 1), 0);
	assert_int_equal(tw_dem_set_path(&b, "sse9"), -EINVAL);
	assert_non_null(strstr(tc_err_msg(), "sse9"));
	tw_dem_free(&b);
	print_message("vector paths beside the generic one: %d\n", ran);
	tw_dem_free(&a);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(two_spheres_follow_the_linear_contact_law),
		cmocka_unit_test(shear_grows_as_ks_slip_until_coulomb),
		cmocka_unit_test(local_damping_removes_its_share_each_half_cycle),
		cmocka_unit_test(neighbour_list_finds_every_pair),
		cmocka_unit_test(two_threads_give_the_same_bits_as_one),
		cmocka_unit_test(two_threads_wake_for_each_step_with_the_same_bits),
		cmocka_unit_test(every_vector_path_gives_the_same_bits),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
