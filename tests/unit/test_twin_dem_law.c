/*
 * test_twin_dem_law.c - the DEM kernel's richer contact law (twin_dem.c: pair_loop_rich)
 * against closed forms:
 *  - two spheres rolled on each other without slip: the rolling moment is kr θ (kr = ks R̄²,
 *    R̄ = r1 r2 / (r1 + r2), θ the relative rotation) up to its cap μr R̄ Fn, and held there;
 *    a twist about the contact normal makes none;
 *  - a contact bond pulled apart carries tension kn × stretch up to exactly its strength
 *    bond_sn π r̄², then breaks for good (no force apart, and frictional when pressed again);
 *    slid, it holds without slipping beyond μ Fn up to exactly bond_ss π r̄², then slides at
 *    μ Fn;
 *  - a bonded simple-cubic lattice between a fixed bottom layer and a rigid top layer, against
 *    its analytic stiffness (the closed forms are worked out above each test);
 *  - a rolling moment goes on across a renumbering that swaps its contact's two ends as it
 *    would without one; a shaken bed with bonds and rolling resistance, some bonds broken and
 *    some moments capped, gives the same bits loaded in random order and in order, on one
 *    thread and two, on every vector path the CPU runs;
 *  - what a user calibrates by: on a small regular sample's triaxial test, rolling resistance
 *    raises the friction angle and bonds raise the cohesion.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"

#include <gsl/gsl_rng.h>
#include <stdlib.h>
#include <string.h>

#include "../../twin/twin_internal.h"
#include "../../twin/twin_triaxial.h"

/* Two spheres along x, j (id 1) at r1 + r2 + gap from i (id 0), held: their velocities and
 * angular velocities stay as set, the forces on them are computed. */
static void held_pair(struct tw_dem *d, double r1, double r2, double gap)
{
	assert_int_equal(tw_dem_alloc(d, 2, 1), 0);
	d->r[0] = r1, d->r[1] = r2;
	d->x[0] = 0, d->x[3] = r1 + r2 + gap;
	d->E = 100e6;
	d->kn_ks = 1.4;
	d->mu = 0.45;
	d->damp = 0;
	tw_dem_masses(d, 2600, 0);
	d->dt = 1e-6;
	for (int i = 0; i < 2; i++)
		d->minv[i] = d->Iinv[i] = 0;
}

/* Sphere j rolls on sphere i without slip (ri ωi = −rj ωj about z: the contact point's
 * velocities cancel, exactly with these radii), so that their relative rotation is
 * θ = (ωj − ωi) t and no tangential spring grows; the moment on j is −kr θ about z until it
 * reaches μr R̄ Fn, and stays there. */
static void a_rolled_pair_resists_with_kr_theta_up_to_its_cap(void **state)
{
	const double r1 = 2e-3, r2 = 4e-3, mur = 0.3, wj = 1.0, Rb = r1 * r2 / (r1 + r2);

	(void)state;
	for (int run = 1; run <= 2; run++) {
		struct tw_dem d;
		const double ov = run * 2e-6; /* twice the normal force: twice the cap */
		double kn, ks, kr, cap, theta = 0;
		int capped = 0;

		held_pair(&d, r1, r2, -ov);
		d.roll_mu = mur;
		d.w[2] = -wj * r2 / r1;
		d.w[5] = wj;
		tw_dem_contact_k(&d, r1, r2, &kn, &ks);
		kr = ks * Rb * Rb;
		cap = mur * Rb * kn * ov;
		for (int k = 0; k < 800; k++) {
			const double *ti = d.tq + 3 * d.slot[0], *tj = d.tq + 3 * d.slot[1];
			const double *fj = d.f + 3 * d.slot[1];
			double expect;

			tw_dem_step(&d);
			theta += (d.w[3 * d.slot[1] + 2] - d.w[3 * d.slot[0] + 2]) * d.dt;
			expect = kr * theta < cap ? kr * theta : cap;
			capped += kr * theta > cap;
			assert_near(tj[2], -expect, 1e-9 * cap);
			assert_near(ti[2], expect, 1e-9 * cap);
			assert_near(tj[0], 0, 1e-12 * cap);
			assert_near(tj[1], 0, 1e-12 * cap);
			assert_near(fj[1], 0, 1e-12 * kn * ov); /* no slip: no tangential force */
			assert_near(fj[0], kn * ov, 1e-9 * kn * ov);
		}
		assert_true(capped > 100 && capped < 700); /* below the cap, then at it */
		tw_dem_free(&d);
	}
}

/* A twist (rotation about the contact normal) is no rolling: no moment. */
static void a_twist_makes_no_rolling_moment(void **state)
{
	struct tw_dem d;

	(void)state;
	held_pair(&d, 3e-3, 3e-3, -2e-6);
	d.roll_mu = 0.3;
	d.w[0] = 5.0; /* i twists about x, the normal */
	for (int k = 0; k < 200; k++) {
		tw_dem_step(&d);
		for (int c = 0; c < 6; c++)
			assert_near(d.tq[c], 0, 1e-15);
	}
	tw_dem_free(&d);
}

/* Tension on j (id 1) along the line of centres: minus its force along +x. */
static double tension_on_j(const struct tw_dem *d)
{
	return -d->f[3 * d->slot[1]];
}

/* Two touching spheres bonded, j pulled away at v: the tension is kn × stretch while the bond
 * holds, the largest carried is the strength within one step's growth, kn v dt; then none. */
static void a_bond_breaks_in_tension_at_its_strength(void **state)
{
	const double r1 = 3e-3, r2 = 4e-3, sn = 200e3, v = 0.01;
	struct tw_dem d;
	double kn, ks, strength = sn * M_PI * r1 * r1, most = 0;
	int broke = -1;

	(void)state;
	held_pair(&d, r1, r2, 0); /* touching */
	d.bond_sn = sn;
	d.bond_ss = 1e9;
	assert_int_equal(tw_dem_bond_contacts(&d), 1);
	tw_dem_contact_k(&d, r1, r2, &kn, &ks);
	d.v[3] = v;
	for (int k = 0; k < 3000; k++) {
		double stretch = d.x[3 * d.slot[1]] - d.x[3 * d.slot[0]] - (r1 + r2);

		tw_dem_step(&d);
		if (broke < 0 && tw_dem_count_bonds(&d) == 1) {
			assert_near(tension_on_j(&d), kn * stretch, 1e-9 * strength);
			most = tension_on_j(&d) > most ? tension_on_j(&d) : most;
		} else {
			broke = broke < 0 ? k : broke;
			assert_near(d.f[3 * d.slot[1]], 0, 0); /* apart: no force */
		}
	}
	print_message("tension: broke at step %d carrying %.6g N of %.6g\n", broke, most, strength);
	assert_true(broke > 1000);
	assert_true(most <= strength && most > strength - kn * v * d.dt);
	/* pressed again, it is a frictional contact: no bond forms again, and slid it slips at
	 * μ Fn */
	d.v[3] = 0, d.v[4] = 0.05;
	d.x[3 * d.slot[1]] = d.x[3 * d.slot[0]] + r1 + r2 - 5e-6;
	for (int k = 0; k < 300; k++)
		tw_dem_step(&d);
	assert_int_equal(tw_dem_count_bonds(&d), 0);
	{
		const double *fj = d.f + 3 * d.slot[1], *xj = d.x + 3 * d.slot[1];
		const double *xi = d.x + 3 * d.slot[0];
		double nv[3], dist = 0, fn = 0, ft2 = 0;

		for (int c = 0; c < 3; c++) {
			nv[c] = xj[c] - xi[c];
			dist += nv[c] * nv[c];
		}
		dist = sqrt(dist);
		for (int c = 0; c < 3; c++)
			fn += fj[c] * nv[c] / dist;
		for (int c = 0; c < 3; c++)
			ft2 += (fj[c] - fn * nv[c] / dist) * (fj[c] - fn * nv[c] / dist);
		/* the limit at the overlap a step ago (j moves after its force) */
		assert_near(sqrt(ft2), 0.45 * fn, 1e-3 * fn);
	}
	tw_dem_free(&d);
}

/* Two pressed spheres bonded, j slid along y at v: the spring grows as ks × slip past μ Fn
 * (a bond does not slide) until exactly bond_ss π r̄², within a step's growth ks v dt; then
 * the contact slides at μ Fn. */
static void a_bond_breaks_in_shear_at_its_strength(void **state)
{
	const double r = 4e-3, ov = 5e-6, v = 0.01;
	struct tw_dem d;
	double kn, ks, strength, most = 0, ss;
	int broke = -1, above_friction = 0;

	(void)state;
	held_pair(&d, r, r, -ov);
	tw_dem_contact_k(&d, r, r, &kn, &ks);
	strength = 3 * 0.45 * kn * ov;
	ss = strength / (M_PI * r * r);
	d.bond_sn = 1e9;
	d.bond_ss = ss;
	assert_int_equal(tw_dem_bond_contacts(&d), 1);
	d.v[4] = v;
	for (int k = 0; k < 2000; k++) {
		const double *fj = d.f + 3 * d.slot[1];
		double nv[3], dist = 0, fn = 0, ft2 = 0, ft, s = k * v * d.dt;

		/* the normal the step's force is computed on: at the positions before it */
		for (int c = 0; c < 3; c++) {
			nv[c] = d.x[3 * d.slot[1] + c] - d.x[3 * d.slot[0] + c];
			dist += nv[c] * nv[c];
		}
		dist = sqrt(dist);
		tw_dem_step(&d);
		for (int c = 0; c < 3; c++)
			fn += fj[c] * nv[c] / dist;
		for (int c = 0; c < 3; c++)
			ft2 += (fj[c] - fn * nv[c] / dist) * (fj[c] - fn * nv[c] / dist);
		ft = sqrt(ft2);
		if (broke < 0 && tw_dem_count_bonds(&d) == 1) {
			/* the slip up to this step's start, s + v dt after it */
			assert_near(ft, ks * (s + v * d.dt), 1e-3 * strength);
			above_friction += ft > 0.45 * fabs(fn) * 1.01;
			most = ft > most ? ft : most;
		} else {
			broke = broke < 0 ? k : broke;
			assert_near(ft, 0.45 * fabs(fn), 2e-3 * fabs(fn));
		}
	}
	print_message("shear: broke at step %d carrying %.6g N of %.6g\n", broke, most, strength);
	assert_true(broke > 0 && above_friction > broke / 2);
	assert_true(most <= strength * (1 + 1e-12) && most > strength - 1.001 * ks * v * d.dt);
	tw_dem_free(&d);
}

/* ---- a bonded lattice ------------------------------------------------------------------------ */

/* A simple-cubic lattice of nx × ny × nz spheres of radius R touching (spacing 2R, the
 * positions exact in binary), E, κ 1.4, no friction, local damping 0.7, scaled masses, the
 * layers k = 0 (the fixed bottom) and nz − 1 (the rigid top plate) held; every touching pair
 * bonded (their number checked). rot = 0: no sphere rotates. */
#define R (1.0 / 512)
static void lattice(struct tw_dem *d, int nx, int ny, int nz, int rot, double mur)
{
	const int n = nx * ny * nz;

	assert_int_equal(tw_dem_alloc(d, n, 1), 0);
	for (int e = 0; e < n; e++) {
		const int i = e % nx, j = (e / nx) % ny, k = e / (nx * ny);

		d->x[3 * e] = R + 2 * R * i;
		d->x[3 * e + 1] = R + 2 * R * j;
		d->x[3 * e + 2] = R + 2 * R * k;
		d->r[e] = R;
	}
	d->E = 100e6;
	d->kn_ks = 1.4;
	d->mu = 0;
	d->damp = 0.7;
	d->roll_mu = mur;
	d->bond_sn = d->bond_ss = 1e9; /* none breaks here */
	tw_dem_masses(d, 2600, 1);
	for (int e = 0; e < n; e++) {
		const int k = e / (nx * ny);

		if (k == 0 || k == nz - 1)
			d->minv[e] = 0;
		if (k == 0 || k == nz - 1 || !rot)
			d->Iinv[e] = 0;
	}
	assert_int_equal(tw_dem_bond_contacts(d),
			 nx * ny * (nz - 1) + nx * (ny - 1) * nz + (nx - 1) * ny * nz);
}

/* The top layer (ids with k = nz − 1) moved by u rigidly, at a constant velocity over 2000
 * steps (the tangential springs grow with the contacts' relative velocity), then held. */
static void move_top(struct tw_dem *d, int nxy, const double u[3])
{
	enum { STEPS = 2000 };

	if (!d->nb_j)
		tw_dem_step(d); /* the list, the time step */
	for (int k = 0; k <= STEPS; k++) {
		for (int e = d->n - nxy; e < d->n; e++)
			for (int c = 0; c < 3; c++)
				d->v[3 * d->slot[e] + c] = k < STEPS ? u[c] / (STEPS * d->dt) : 0;
		if (k < STEPS)
			tw_dem_step(d);
	}
}

/* The contacts' force on the top layer, component c, after `steps` steps. */
static double top_force(struct tw_dem *d, int nxy, int c, int steps)
{
	double s = 0;

	for (int k = 0; k < steps; k++)
		tw_dem_step(d);
	for (int e = d->n - nxy; e < d->n; e++)
		s += d->f[3 * d->slot[e] + c];
	return s;
}

/*
 * Compression and tension. A column of n = nz − 1 contacts, each a normal spring kn in
 * series: under a rigid plate moved down by δ its force is kn δ / n. Every column is the same
 * and moves alike (each layer by δ k / n), so that the layers' in-plane contacts stay as they
 * were and carry nothing; the plate takes nx ny kn δ / n. Pulled up by δ, the bonds carry the
 * same in tension.
 */
static void a_bonded_lattice_takes_kn_over_n_per_column(void **state)
{
	enum { NX = 3, NY = 3, NZ = 4 };
	const double delta = 1e-6;

	(void)state;
	for (int sign = -1; sign <= 1; sign += 2) {
		struct tw_dem d;
		double kn, ks, u[3] = {0, 0, sign * delta}, F, expect;

		lattice(&d, NX, NY, NZ, 1, 0);
		tw_dem_contact_k(&d, R, R, &kn, &ks);
		move_top(&d, NX * NY, u);
		F = top_force(&d, NX * NY, 2, 20000);
		expect = -sign * NX * NY * kn * delta / (NZ - 1);
		print_message("lattice %s: %.6g N, closed form %.6g\n",
			      sign < 0 ? "compressed" : "pulled", F, expect);
		assert_near(F, expect, 1e-6 * fabs(expect));
		assert_int_equal(tw_dem_count_bonds(&d), d.bonded);
		tw_dem_free(&d);
	}
}

/*
 * Shear, the spheres held from rotating. The plate moved along x by δ: each column's n
 * contacts are shear springs ks in series (a bond does not slide), the layers move by δ k / n
 * alike, the in-plane contacts stay as they were: the plate takes nx ny ks δ / n.
 */
static void a_bonded_lattice_held_from_rotating_shears_at_ks_over_n(void **state)
{
	enum { NX = 3, NY = 3, NZ = 4 };
	const double delta = 1e-6, u[3] = {delta, 0, 0};
	struct tw_dem d;
	double kn, ks, F, expect;

	(void)state;
	lattice(&d, NX, NY, NZ, 0, 0);
	tw_dem_contact_k(&d, R, R, &kn, &ks);
	move_top(&d, NX * NY, u);
	F = top_force(&d, NX * NY, 0, 20000);
	expect = -NX * NY * ks * delta / (NZ - 1);
	print_message("lattice sheared, no rotation: %.6g N, closed form %.6g\n", F, expect);
	assert_near(F, expect, 1e-4 * fabs(expect));
	tw_dem_free(&d);
}

/*
 * Shear with the spheres free to rotate, one sphere thick along the shear (a wall of ny
 * columns: contacts along y neither slip nor roll when the spheres turn about y, so the columns
 * are independent), the lattice first pressed by δz (Fn = kn δz / n in each vertical contact,
 * which the rolling cap μr R̄ Fn needs), then the plate moved along x by δ.
 *   A column: spheres k = 0 .. n (0 and n held), displacement u_k and rotation θ_k about y.
 * Contact k (between k and k + 1) slips s_k = u_{k+1} − u_k − R (θ_{k+1} + θ_k) and carries
 * the shear force F = ks s_k, the same in every contact (the spheres' force balance); it
 * turns both its spheres by R F. Its rolling moment is kr (θ_{k+1} − θ_k) (kr = ks R̄²,
 * R̄ = R / 2 for equal spheres), and a sphere's torques balance when
 *   kr (θ_{k+1} − 2 θ_k + θ_{k−1}) = −2 R F,   so θ_k = (R F / kr) k (n − k).
 * Summing the slips, n F / ks = δ − 2 R Σ θ_k = δ − (2 R² F / kr) (n³ − n) / 6, so
 *   F = δ / (n / ks + R² (n³ − n) / (3 kr)) = ks δ / (n + 4 (n³ − n) / 3),
 * ks δ / 35 at n = 3 (held from rotating it would be ks δ / 3; with no rolling resistance the
 * column is a mechanism and carries nothing). The largest moment, R F (n − 1), stays below
 * the cap.
 */
static void a_bonded_wall_with_rolling_resistance_shears_at_its_closed_form(void **state)
{
	enum { NX = 1, NY = 3, NZ = 4 };
	const int n = NZ - 1;
	const double dz = 1e-6, delta = 1e-6, uz[3] = {0, 0, -dz}, ux[3] = {delta, 0, 0};
	struct tw_dem d;
	double kn, ks, F, Fz, expect, kr;

	(void)state;
	lattice(&d, NX, NY, NZ, 1, 1.0);
	tw_dem_contact_k(&d, R, R, &kn, &ks);
	kr = ks * (R / 2) * (R / 2);
	move_top(&d, NX * NY, uz);
	Fz = top_force(&d, NX * NY, 2, 20000);
	move_top(&d, NX * NY, ux);
	F = top_force(&d, NX * NY, 0, 200000);
	expect = -NY * delta / (n / ks + R * R * (n * n * n - n) / (3 * kr));
	print_message("wall sheared, rotating, rolling resistance: %.6g N, closed form %.6g "
		      "(held from rotating: %.6g); pressed %.6g N\n",
		      F, expect, -NY * ks * delta / n, Fz);
	assert_true(R * fabs(F / NY) * (n - 1) < 1.0 * (R / 2) * kn * dz / n); /* below the cap */
	assert_near(Fz, NY * kn * dz / n, 1e-3 * NY * kn * dz / n);
	assert_near(F, expect, 5e-3 * fabs(expect));
	tw_dem_free(&d);
}

/* ---- history across renumbering -------------------------------------------------------------- */

/* Two pressed spheres, the upper (id 0, loaded first) behind the lower in x, sliding past it
 * along x and turning about y, both held at their velocities: their places in the order swap
 * at a list build while the rolling spring holds a moment. moment[k]: the rolling moment on
 * the upper sphere (about y) at each step; returns the step at which the kernel renumbered
 * (-1: never). */
static int roll_past(int keep_order, int steps, double *moment)
{
	struct tw_dem d;
	const double r = 4e-3, ov = 20e-6;
	int swapped = -1;

	assert_int_equal(tw_dem_alloc(&d, 2, 1), 0);
	d.keep_order = keep_order;
	d.r[0] = d.r[1] = r;
	d.x[0] = -0.3e-3, d.x[2] = 2 * r - ov;
	d.E = 100e6;
	d.kn_ks = 1.4;
	d.mu = 100;	 /* no slip */
	d.roll_mu = 100; /* no cap */
	d.damp = 0;
	d.skin = 0.2e-3;
	tw_dem_masses(&d, 2600, 0);
	d.dt = 1e-7;
	d.minv[0] = d.minv[1] = 0;
	d.Iinv[0] = d.Iinv[1] = 0;
	d.v[0] = 1.0;
	d.w[1] = 20.0;
	for (int k = 0; k < steps; k++) {
		long before = d.reorders;
		double m; /* the pair's moment on j; the upper sphere is j once renumbered */

		tw_dem_step(&d);
		if (d.reorders > before && k > 0)
			swapped = k;
		m = d.nb_ft[4 * (size_t)d.nb_n + 0]; /* the moment's y, column 4 */
		moment[k] = d.slot[0] == 1 ? m : -m;
	}
	tw_dem_free(&d);
	return swapped;
}

static void a_rolling_moment_goes_on_across_a_renumbering(void **state)
{
	enum { STEPS = 6000 };
	static double kept[STEPS], renumbered[STEPS];
	int at;

	(void)state;
	assert_int_equal(roll_past(1, STEPS, kept), -1);
	at = roll_past(0, STEPS, renumbered);
	assert_true(at > 0);
	print_message("renumbered at step %d, the moment at %.4g N m\n", at, renumbered[at]);
	assert_true(fabs(renumbered[at]) > 100 * fabs(renumbered[1] - renumbered[0]));
	for (int k = 1; k < STEPS; k++) {
		assert_near(renumbered[k], kept[k], 1e-12 * fabs(kept[STEPS - 1]));
		/* it keeps growing at its rate, with no jump at the renumbering */
		assert_near(renumbered[k] - renumbered[k - 1], renumbered[1] - renumbered[0],
			    0.05 * fabs(renumbered[1] - renumbered[0]));
	}
}

/* A random permutation of n (Fisher–Yates). */
static int *shuffled(int n, unsigned long seed)
{
	gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
	int *p = malloc((size_t)n * sizeof(int));

	assert_non_null(rng);
	assert_non_null(p);
	gsl_rng_set(rng, seed);
	for (int i = 0; i < n; i++)
		p[i] = i;
	for (int i = n - 1; i > 0; i--) {
		int j = (int)gsl_rng_uniform_int(rng, (unsigned long)i + 1), t = p[i];
		p[i] = p[j], p[j] = t;
	}
	gsl_rng_free(rng);
	return p;
}

/* A box of 13 × 13 × 14 spheres pressed together (test_twin_dem.c's), loaded in the order perm
 * (NULL: the lattice's), with friction, rolling resistance, gravity and walls; bonded after 20
 * steps, then shaken and spun (each sphere given a random velocity and angular velocity), the
 * lid taken off, and run to `steps` steps on
 * `threads` threads by the vector path `path` (NULL: the widest the CPU runs). */
static void bonded_box(struct tw_dem *d, const int *perm, int threads, int steps, const char *path)
{
	gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
	const int m = 13, layers = 14, n = m * m * layers;
	const double a = 2e-3;
	double *x = malloc(3 * (size_t)n * sizeof(double)),
	       *v = malloc(3 * (size_t)n * sizeof(double));
	double *r = malloc((size_t)n * sizeof(double)), *w = malloc(3 * (size_t)n * sizeof(double));

	assert_non_null(x);
	assert_non_null(v);
	assert_non_null(r);
	assert_non_null(w);
	for (int i = 0; i < n; i++) {
		r[i] = 0.5 * a * (1 + 0.04 * gsl_rng_uniform(rng));
		x[3 * i] = (i % m + 0.5) * a;
		x[3 * i + 1] = ((i / m) % m + 0.5) * a;
		x[3 * i + 2] = (i / (m * m) + 0.5) * a;
		for (int c = 0; c < 3; c++)
			v[3 * i + c] = 2.0 * (gsl_rng_uniform(rng) - 0.5);
	}
	for (int i = 0; i < 3 * n; i++) /* spun, rad/s */
		w[i] = 2000.0 * (gsl_rng_uniform(rng) - 0.5);
	assert_int_equal(tw_dem_alloc(d, n, threads), 0);
	if (path)
		assert_int_equal(tw_dem_set_path(d, path), 0);
	for (int q = 0; q < n; q++) {
		int i = perm ? perm[q] : q;
		memcpy(d->x + 3 * q, x + 3 * i, 3 * sizeof(double));
		d->r[q] = r[i];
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
	d->skin = 0.02e-3;
	d->roll_mu = 0.1;
	d->bond_sn = 0.5e6;
	d->bond_ss = 1e6;
	tw_dem_masses(d, 2600, 1);
	for (int k = 0; k < 20; k++)
		tw_dem_step(d);
	assert_true(tw_dem_bond_contacts(d) > n);
	for (int q = 0; q < n; q++) { /* shaken and spun: by id, whatever the order now */
		memcpy(d->v + 3 * d->slot[q], v + 3 * (perm ? perm[q] : q), 3 * sizeof(double));
		memcpy(d->w + 3 * d->slot[q], w + 3 * (perm ? perm[q] : q), 3 * sizeof(double));
	}
	d->wall_on[5] = 0; /* the lid off: the pressed bed springs up */
	for (int k = 20; k < steps; k++)
		tw_dem_step(d);
	free(x), free(v), free(r), free(w);
	gsl_rng_free(rng);
}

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
	/* the springs, the rolling moments and the bonds */
	assert_memory_equal(a->nb_ft, b->nb_ft, TW_HCOLS * (size_t)a->nb_n * sizeof(double));
}

/* How many pairs hold a rolling moment at their cap μr R̄ Fn (within 1e-9), and how many
 * hold one at all. */
static void count_moments(const struct tw_dem *d, int *capped, int *held)
{
	const size_t m = (size_t)d->nb_n;

	*capped = *held = 0;
	for (int k = 0; k < d->nb_n; k++) {
		const int i = d->nb_i[k], j = d->nb_j[k];
		double q = 0, M = 0, kn, ks, Rb = d->r[i] * d->r[j] / (d->r[i] + d->r[j]), cap;

		for (int c = 0; c < 3; c++) {
			q += (d->x[3 * j + c] - d->x[3 * i + c]) *
			     (d->x[3 * j + c] - d->x[3 * i + c]);
			M += d->nb_ft[(3 + c) * m + k] * d->nb_ft[(3 + c) * m + k];
		}
		tw_dem_contact_k(d, d->r[i], d->r[j], &kn, &ks);
		(void)ks;
		M = sqrt(M);
		*held += M > 0;
		/* the cap at the positions of the step's start: x has moved since; a loose test */
		cap = d->roll_mu * Rb * kn * (d->r[i] + d->r[j] - sqrt(q));
		*capped += M > 0 && fabs(M - cap) < 0.02 * cap;
	}
}

static void a_bonded_rolling_bed_gives_the_same_bits_in_any_order_and_path(void **state)
{
	const char *paths[] = {"avx512", "avx2"};
	struct tw_dem a, b;
	int *perm = shuffled(13 * 13 * 14, 7), capped, held, intact;

	(void)state;
	bonded_box(&a, NULL, 1, 200, "generic");
	print_message("%d list builds, %ld renumberings, %d contacts\n", a.rebuilds, a.reorders,
		      a.ncontacts);
	assert_true(a.rebuilds > 2 && a.ncontacts > a.n && a.reorders > 1);
	intact = tw_dem_count_bonds(&a);
	count_moments(&a, &capped, &held);
	print_message("bonds: %d formed, %d intact; rolling moments: %d held, ~%d at the cap; %d "
		      "list builds\n",
		      a.bonded, intact, held, capped, a.rebuilds);
	assert_true(intact > a.bonded / 10 && intact < a.bonded); /* some broken, many not */
	assert_true(held > a.n && capped > 10);
	bonded_box(&b, perm, 1, 200, "generic");
	assert_same_bits(&a, &b);
	tw_dem_free(&b);
	bonded_box(&b, perm, 2, 200, "generic");
	assert_true(b.split > 0 && b.split < b.n);
	assert_same_bits(&a, &b);
	tw_dem_free(&b);
	for (int p = 0; p < 2; p++) {
		assert_int_equal(tw_dem_alloc(&b, 8, 1), 0);
		int rc = tw_dem_set_path(&b, paths[p]);
		tw_dem_free(&b);
		if (rc == -ENOTSUP)
			continue;
		bonded_box(&b, perm, 2, 200, paths[p]);
		assert_same_bits(&a, &b);
		tw_dem_free(&b);
	}
	free(perm);
	tw_dem_free(&a);
}

/* ---- what the parameters do to a triaxial test ---------------------------------------------- */

/* The peak deviator (kPa) of test_twin_triaxial.c's face-centred cubic sample (3 cells, spheres
 * of 5 mm, friction 0.45, free to rotate) at s3, with rolling friction mur and bonds of
 * strength sb (Pa, tensile and shear alike) made at the consolidated state. */
static double fcc_peak(double s3, double mur, double sb)
{
	enum { CELLS = 3, M = 2 * CELLS + 1 };
	const double r = 5e-3, a = 2 * M_SQRT2 * r;
	struct tw_dem d;
	struct tc_triaxial_test *t = calloc(1, sizeof(*t));
	double peak;
	int n = 0;

	assert_non_null(t);
	assert_int_equal(tw_dem_alloc(&d, (M * M * M + 1) / 2, 1), 0);
	for (int i = 0; i < M; i++)
		for (int j = 0; j < M; j++)
			for (int k = 0; k < M; k++) {
				if ((i + j + k) % 2)
					continue;
				d.x[3 * n] = r + i * a / 2;
				d.x[3 * n + 1] = r + j * a / 2;
				d.x[3 * n + 2] = r + k * a / 2;
				d.r[n++] = r;
			}
	for (int k = 0; k < 3; k++) {
		d.lo[k] = 0;
		d.hi[k] = CELLS * a + 2 * r;
		d.wall_on[2 * k] = d.wall_on[2 * k + 1] = 1;
	}
	d.E = 300e6;
	d.kn_ks = 1.4;
	d.damp = 0.7;
	d.skin = 0.2 * r;
	d.roll_mu = mur;
	d.bond_sn = d.bond_ss = sb;
	tw_dem_masses(&d, 2600, 1);
	assert_int_equal(tw_dem_neighbours(&d), 0);
	assert_int_equal(tw_triaxial_test_sample(&d, 2600, 0.45, s3, 0.01, t), 0);
	assert_int_equal(t->bonds > 0, sb > 0);
	peak = t->peak_deviator_kPa;
	tw_dem_free(&d);
	free(t);
	return peak;
}

/* The envelope of the fcc sample's peaks at 50 and 100 kPa: φ (degrees) and c (kPa). */
static void fcc_envelope(double mur, double sb, double *phi, double *c)
{
	const double s3[2] = {50e3, 100e3};
	double q[2], rms;

	for (int k = 0; k < 2; k++)
		q[k] = 1e3 * fcc_peak(s3[k], mur, sb);
	assert_int_equal(tc_mohr_coulomb_fit(s3, q, 2, phi, c, &rms), 0);
	*c /= 1e3;
	print_message("fcc, rolling friction %.2f, bonds %.0f kPa: peaks %.1f, %.1f kPa; φ %.1f°, "
		      "c %.1f kPa\n",
		      mur, sb / 1e3, q[0] / 1e3, q[1] / 1e3, *phi, *c);
}

/* Free to rotate, the fcc sample's spheres roll at its peak (test_twin_triaxial.c); rolling
 * resistance holds them, and the peak rises towards the sliding mechanism's in proportion
 * to σ3: a larger φ, no cohesion. Bonds hold the contacts from sliding up to a strength that
 * does not depend on σ3: the peaks rise by about the same, a cohesion. */
static void rolling_friction_raises_phi_and_bonds_raise_c(void **state)
{
	double phi0, c0, phir, cr, phib, cb;

	(void)state;
	fcc_envelope(0, 0, &phi0, &c0);
	fcc_envelope(0.3, 0, &phir, &cr);
	fcc_envelope(0, 50e3, &phib, &cb);
	assert_true(phir > phi0 + 1.0);
	assert_true(fabs(cr) < 5.0 && fabs(c0) < 5.0);
	assert_true(cb > c0 + 10.0);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
	    cmocka_unit_test(a_rolled_pair_resists_with_kr_theta_up_to_its_cap),
	    cmocka_unit_test(a_twist_makes_no_rolling_moment),
	    cmocka_unit_test(a_bond_breaks_in_tension_at_its_strength),
	    cmocka_unit_test(a_bond_breaks_in_shear_at_its_strength),
	    cmocka_unit_test(a_bonded_lattice_takes_kn_over_n_per_column),
	    cmocka_unit_test(a_bonded_lattice_held_from_rotating_shears_at_ks_over_n),
	    cmocka_unit_test(a_bonded_wall_with_rolling_resistance_shears_at_its_closed_form),
	    cmocka_unit_test(a_rolling_moment_goes_on_across_a_renumbering),
	    cmocka_unit_test(a_bonded_rolling_bed_gives_the_same_bits_in_any_order_and_path),
	    cmocka_unit_test(rolling_friction_raises_phi_and_bonds_raise_c),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
