/*
 * bench_twin_dem.c - the DEM kernel's speed: particle-steps per second per core on a dense
 * packing of 20 000 spheres (radii 1.5-2.5 mm, frictional linear contacts with history, local
 * damping, gravity, a walled box), on one thread and on two, by the wall clock and by the CPU
 * time the process was given (the machine may be shared: the load average is printed with
 * them). The bed, once settled, is loaded again in a random order (a shuffle of its particles,
 * as a bed made by another code or placed at random comes), and run with the kernel keeping
 * that order (keep_order: as before it renumbered its particles) and renumbering them in the
 * order of its cells; with two threads, the share of the second thread's particles in the band
 * the first thread moves. Renumbered, it runs again with the richer contact law: rolling
 * resistance (μr 0.1) and a contact bond on every touching pair (strong enough that none
 * breaks at rest: each contact pays the whole law at every step). Prints figures; never fails
 * on time.
 */
#include "../twin/twin_internal.h"

#include <gsl/gsl_rng.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static double cpu_now(void)
{
	struct timespec t;

	clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* The 1-minute load average, or NAN. */
static double load_average(void)
{
	FILE *f = fopen("/proc/loadavg", "r");
	double l = NAN;

	if (f) {
		if (fscanf(f, "%lf", &l) != 1)
			l = NAN;
		fclose(f);
	}
	return l;
}

static int make_packing(struct tw_dem *d, int n, int threads)
{
	gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
	double vs = 0, side;
	int rc = tw_dem_alloc(d, n, threads);

	if (rc < 0)
		return rc;
	gsl_rng_set(rng, 5);
	for (int i = 0; i < n; i++) {
		d->r[i] = 1.5e-3 + 1.0e-3 * gsl_rng_uniform(rng);
		vs += 4.0 / 3 * M_PI * d->r[i] * d->r[i] * d->r[i];
	}
	side = cbrt(vs / 0.62); /* a cube at a solid fraction of 0.62: dense */
	for (int k = 0; k < 3; k++) {
		d->lo[k] = 0;
		d->hi[k] = side;
		d->wall_on[2 * k] = d->wall_on[2 * k + 1] = 1;
	}
	/* on a lattice at 0.8 of their size, then grown to full size without friction */
	{
		int m = (int)ceil(cbrt((double)n));
		double a = side / m;
		for (int i = 0; i < n; i++) {
			d->x[3 * i] = (i % m + 0.5) * a;
			d->x[3 * i + 1] = ((i / m) % m + 0.5) * a;
			d->x[3 * i + 2] = (i / (m * m) + 0.5) * a;
		}
	}
	d->E = 100e6;
	d->kn_ks = 1.4;
	d->damp = 0.7;
	tw_dem_masses(d, 2600, 1);
	d->skin = 0.3e-3;
	tw_dem_cycle(d, 1e-3, 2000, 6000);
	d->mu = 0.45;
	d->mu_wall = 0.45;
	d->g = 9.81;
	tw_dem_cycle(d, 1e-4, 2000, 4000);
	gsl_rng_free(rng);
	return 0;
}

/* The settled bed of `from` loaded into d in the order perm (d's particle q is from's perm[q]):
 * positions, velocities, radii, at rest in its box; no contact history. */
static int load_shuffled(struct tw_dem *d, const struct tw_dem *from, const int *perm, int threads,
			 int keep_order, int rich)
{
	int rc = tw_dem_alloc(d, from->n, threads);

	if (rc < 0)
		return rc;
	for (int q = 0; q < from->n; q++) {
		memcpy(d->x + 3 * q, from->x + 3 * perm[q], 3 * sizeof(double));
		memcpy(d->v + 3 * q, from->v + 3 * perm[q], 3 * sizeof(double));
		memcpy(d->w + 3 * q, from->w + 3 * perm[q], 3 * sizeof(double));
		d->r[q] = from->r[perm[q]];
	}
	memcpy(d->lo, from->lo, sizeof(d->lo));
	memcpy(d->hi, from->hi, sizeof(d->hi));
	memcpy(d->wall_on, from->wall_on, sizeof(d->wall_on));
	d->E = from->E, d->kn_ks = from->kn_ks, d->damp = from->damp;
	d->mu = from->mu, d->mu_wall = from->mu_wall, d->g = from->g;
	tw_dem_masses(d, 2600, 1);
	d->skin = from->skin;
	d->keep_order = keep_order;
	if (rich) {
		d->roll_mu = 0.1;
		d->bond_sn = d->bond_ss = 1e6;
		rc = tw_dem_bond_contacts(d);
		if (rc < 0)
			return rc;
	}
	return 0;
}

/* The runs: the order as loaded kept, or renumbered by cell; the plain law or the richer. */
static const struct run {
	int keep, rich;
	const char *what;
} runs[] = {
	{1, 0, "order kept"},
	{0, 0, "renumbered by cell"},
	{0, 1, "renumbered by cell, rolling resistance and bonds"},
};

/* A random permutation of n (Fisher–Yates, seeded). */
static int *shuffle(int n)
{
	gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
	int *p = malloc((size_t)n * sizeof(int));

	if (!rng || !p) {
		gsl_rng_free(rng);
		free(p);
		return NULL;
	}
	gsl_rng_set(rng, 11);
	for (int i = 0; i < n; i++)
		p[i] = i;
	for (int i = n - 1; i > 0; i--) {
		int j = (int)gsl_rng_uniform_int(rng, (unsigned long)i + 1), t = p[i];

		p[i] = p[j], p[j] = t;
	}
	gsl_rng_free(rng);
	return p;
}

int main(void)
{
	const int n = 20000;
	struct tw_dem bed, d;
	int *perm;

	if (make_packing(&bed, n, 2) < 0 || !(perm = shuffle(n))) {
		fprintf(stderr, "bench_twin_dem: %s\n", tc_err_msg());
		return 1;
	}
	for (size_t q = 0; q < sizeof(runs) / sizeof(runs[0]); q++)
		for (int threads = 1; threads <= 2; threads++) {
			const int keep = runs[q].keep;
			long steps = 3000;
			double w0, w, c0, c, contacts, band = 0;
			int reb;

			if (load_shuffled(&d, &bed, perm, threads, keep, runs[q].rich) < 0) {
				fprintf(stderr, "bench_twin_dem: %s\n", tc_err_msg());
				return 1;
			}
			tw_dem_step(&d); /* the list (and the order) made, the worker started */
			reb = d.rebuilds;
			w0 = tc_wall_now();
			c0 = cpu_now();
			for (long k = 0; k < steps; k++)
				tw_dem_step(&d);
			w = tc_wall_now() - w0;
			c = cpu_now() - c0;
			contacts = (double)d.ncontacts / n;
			if (threads > 1 && d.split < n)
				band = (double)(d.band_end - d.split) / (n - d.split);
			printf("DEM kernel: %d spheres (dense, %.1f contacts each) loaded in "
			       "random order, %s, %d thread%s: %.2f M particle-steps/s in all, "
			       "%.2f M per core (%ld steps in %.2f s, %d list rebuilds); %.2f M "
			       "per CPU-second given (load average %.1f on %ld cores)",
			       n, 2 * contacts, runs[q].what, threads,
			       threads > 1 ? "s" : "", n * steps / w / 1e6,
			       n * steps / w / 1e6 / threads, steps, w, d.rebuilds - reb,
			       n * steps / c / 1e6, load_average(), sysconf(_SC_NPROCESSORS_ONLN));
			if (threads > 1)
				printf("; shared band %.1f %% of the second thread's particles",
				       100 * band);
			if (!keep)
				printf("; %ld renumberings, %.1f %% of the particles moved each",
				       d.reorders,
				       d.reorders ? 100.0 * d.reordered / d.reorders / n : 0);
			if (runs[q].rich)
				printf("; %d bonds formed, %d intact", d.bonded,
				       tw_dem_count_bonds(&d));
			printf("\n");
			tw_dem_free(&d);
		}
	free(perm);
	tw_dem_free(&bed);
	return 0;
}
