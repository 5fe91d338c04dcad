/*
 * twin_triaxial_export.c - `tcrig twin --triaxial --export-sample DIR`: each consolidated
 * triaxial sample, as the shear takes it over, written for an established DEM code to run the
 * same test (bench/liggghts-triaxial.sh, docs/twin-triaxial.md "Cross-check against
 * LIGGGHTS"). Per confining stress, two files:
 *  - sample-<kPa>.data: a LIGGGHTS data file (atom_style granular): each sphere's diameter,
 *    position, velocity, angular velocity and a density that gives it the kernel's inertial
 *    (density-scaled) mass; its atom type is its radius class;
 *  - sample-<kPa>.json: the walls, the contact law's stiffnesses per pair of classes (and per
 *    class on a wall) as the kernel computes them (tw_dem_contact_k), the friction, the local
 *    damping, the time step, the servo's gain and the platen's path over the shear as steps of
 *    constant rate.
 * LIGGGHTS' hooke/stiffness takes one kn per pair of atom types, not per pair of radii: the
 * radii are put into classes no wider than CLASS_RATIO, each class's stiffness that of its
 * middle radius, so that a contact's stiffness is within about 1 % of the kernel's.
 */
#include "twin_internal.h"
#include "twin_triaxial.h"

#include <jansson.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define CLASS_RATIO 1.02 /* a class's largest radius over its smallest, at most */
#define PATH_TOL    1e-8 /* strain a step: a constant-rate segment of the path stays this close */

struct classes {
	int n;
	double *r; /* each class's radius (the middle of its members') */
	int *of;   /* each particle's class */
};

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;

	return x < y ? -1 : x > y;
}

/* The radii into classes: sorted, a class begun at its smallest member takes every radius up
 * to CLASS_RATIO times that. */
static int make_classes(const struct tw_dem *d, struct classes *k)
{
	double *s = malloc((size_t)d->n * sizeof(double) + 8);
	double *lo = malloc((size_t)d->n * sizeof(double) + 8);

	k->r = malloc((size_t)d->n * sizeof(double) + 8);
	k->of = malloc((size_t)d->n * sizeof(int) + 8);
	k->n = 0;
	if (!s || !lo || !k->r || !k->of) {
		free(s), free(lo), free(k->r), free(k->of);
		return tc_err(-ENOMEM, "triaxial export: out of memory");
	}
	memcpy(s, d->r, (size_t)d->n * sizeof(double));
	qsort(s, (size_t)d->n, sizeof(double), cmp_double);
	for (int i = 0; i < d->n; i++) {
		if (k->n == 0 || s[i] > lo[k->n - 1] * CLASS_RATIO)
			lo[k->n++] = s[i];
		k->r[k->n - 1] = 0.5 * (lo[k->n - 1] + s[i]);
	}
	for (int i = 0; i < d->n; i++) {
		int c = 0;

		while (c + 1 < k->n && d->r[i] >= lo[c + 1])
			c++;
		k->of[i] = c;
	}
	free(s), free(lo);
	return 0;
}

static json_t *number_array(const double *v, int n)
{
	json_t *a = json_array();

	for (int i = 0; i < n && a; i++)
		json_array_append_new(a, json_real(v[i]));
	return a;
}

/* kn, ks between the classes (nc × nc) and of each class on a wall (the last row), by the
 * kernel's law; the friction the same way (the walls' is mu_wall). */
static json_t *law_json(const struct tw_dem *d, const struct classes *k, double friction)
{
	int nt = k->n + 1;
	json_t *kn = json_array(), *ks = json_array(), *mu = json_array(), *o = json_object();

	for (int a = 0; a < nt; a++) {
		json_t *rn = json_array(), *rs = json_array(), *rm = json_array();

		for (int b = 0; b < nt; b++) {
			double n = 0, s = 0, m = 0;

			if (a < k->n && b < k->n)
				tw_dem_contact_k(d, k->r[a], k->r[b], &n, &s), m = friction;
			else if (a < k->n || b < k->n)
				tw_dem_contact_k(d, k->r[a < k->n ? a : b], 0, &n, &s),
				    m = d->mu_wall;
			json_array_append_new(rn, json_real(n));
			json_array_append_new(rs, json_real(s));
			json_array_append_new(rm, json_real(m));
		}
		json_array_append_new(kn, rn);
		json_array_append_new(ks, rs);
		json_array_append_new(mu, rm);
	}
	json_object_set_new(o, "kn_N_m", kn);
	json_object_set_new(o, "ks_N_m", ks);
	json_object_set_new(o, "friction", mu);
	return o;
}

/* The platen's path as segments of constant rate: [first step, steps, strain a step, whether
 * in the unload-reload cycle], each step within PATH_TOL of its segment's rate. */
static json_t *path_json(const struct tw_triaxial_params *p)
{
	int max = 200000, n;
	double *de = malloc((size_t)max * sizeof(double));
	unsigned char *cyc = malloc((size_t)max);
	json_t *a = json_array();

	if (!de || !cyc || !a) {
		free(de), free(cyc), json_decref(a);
		return NULL;
	}
	n = tw_triaxial_platen_path(p, de, cyc, max);
	for (int s = 0; s < n;) {
		double lo = de[s], hi = de[s], sum = 0;
		int e = s;

		while (e < n && cyc[e] == cyc[s] && fmax(hi, de[e]) - fmin(lo, de[e]) <= PATH_TOL) {
			lo = fmin(lo, de[e]), hi = fmax(hi, de[e]);
			sum += de[e++];
		}
		json_array_append_new(a,
				      json_pack("[i, i, f, b]", s, e - s, sum / (e - s), cyc[s]));
		s = e;
	}
	free(de), free(cyc);
	return a;
}

static json_t *params_json(const struct tw_dem *d, const struct tw_cfg *c, double s3,
			   const struct tw_triaxial_params *p, const struct classes *k)
{
	double *m = malloc((size_t)k->n * sizeof(double) + 8), rmin = INFINITY;
	json_t *o;

	if (!m)
		return NULL;
	for (int i = 0; i < d->n; i++)
		rmin = fmin(rmin, d->r[i]);
	/* the inertial mass of each class's radius (density scaling: ∝ r, tw_dem_masses) */
	for (int a = 0; a < k->n; a++)
		m[a] = p->density * 4.0 / 3 * M_PI * rmin * rmin * rmin * k->r[a] / rmin;
	o = json_pack("{s:f, s:i, s:[f,f,f], s:[f,f,f], s:f, s:f, s:f, s:f, s:f, s:f, s:f, s:f, "
		      "s:f, s:i, s:i, s:f, s:f}",
		      "confining_kPa", s3 / 1e3, "particles", d->n, "lo", d->lo[0], d->lo[1],
		      d->lo[2], "hi", d->hi[0], d->hi[1], d->hi[2], "dt_s", d->dt,
		      "contact_modulus_Pa", d->E, "kn_ks", d->kn_ks, "friction", c->friction,
		      "wall_friction", d->mu_wall, "local_damping", d->damp, "density_kg_m3",
		      p->density, "skin_m", d->skin, "end_strain", p->end_strain,
		      "record_every", p->record_every, "smooth_w", p->smooth_w, "elastic_upto",
		      p->elastic_upto, "rmin_m", rmin);
	/* what the LIGGGHTS input does not model: bench/liggghts_triaxial.py refuses a law
	 * with them */
	json_object_set_new(o, "rolling_friction", json_real(d->roll_mu));
	json_object_set_new(o, "bond_tensile_Pa", json_real(d->bond_sn));
	json_object_set_new(o, "bond_shear_Pa", json_real(d->bond_ss));
	json_object_set_new(o, "servo",
			    json_pack("{s:f, s:f}", "step_m", p->servo_step, "ki", p->servo_ki));
	json_object_set_new(o, "class_radius_m", number_array(k->r, k->n));
	json_object_set_new(o, "class_inertial_mass_kg", number_array(m, k->n));
	json_object_set_new(o, "law", law_json(d, k, c->friction));
	json_object_set_new(o, "platen_path", path_json(p));
	free(m);
	return o;
}

/* The LIGGGHTS data file: the box (the walls with room for them to move: the meshes are inside
 * it), each atom as id, type, diameter, density, x, y, z, and its velocities. */
static int write_data(const char *path, const struct tw_dem *d, const struct classes *k)
{
	FILE *f = fopen(path, "w");

	if (!f)
		return tc_err(-errno, "triaxial export: cannot write %s: %s", path,
			      strerror(errno));
	fprintf(f,
		"LIGGGHTS data file: tcrig's consolidated triaxial sample\n\n%d atoms\n%d atom "
		"types\n\n",
		d->n, k->n + 1);
	for (int a = 0; a < 3; a++) {
		double L = d->hi[a] - d->lo[a];

		fprintf(f, "%.17g %.17g %clo %chi\n", d->lo[a] - L, d->hi[a] + L, 'x' + a, 'x' + a);
	}
	fprintf(f, "\nAtoms\n\n");
	for (int i = 0; i < d->n; i++) {
		double mi = 1.0 / d->minv[i], r = d->r[i];

		fprintf(f, "%d %d %.17g %.17g %.17g %.17g %.17g\n", i + 1, k->of[i] + 1, 2 * r,
			mi / (4.0 / 3 * M_PI * r * r * r), d->x[3 * i], d->x[3 * i + 1],
			d->x[3 * i + 2]);
	}
	fprintf(f, "\nVelocities\n\n");
	for (int i = 0; i < d->n; i++)
		fprintf(f, "%d %.17g %.17g %.17g %.17g %.17g %.17g\n", i + 1, d->v[3 * i],
			d->v[3 * i + 1], d->v[3 * i + 2], d->w[3 * i], d->w[3 * i + 1],
			d->w[3 * i + 2]);
	if (fclose(f) != 0)
		return tc_err(-EIO, "triaxial export: cannot write %s", path);
	return 0;
}

int tw_triaxial_export(const struct tw_dem *d, const struct tw_cfg *c, double s3,
		       const struct tw_triaxial_params *p, const char *dir)
{
	char data[TC_PATH_LEN], par[TC_PATH_LEN];
	struct classes k;
	json_t *o;
	int rc;

	if (mkdir(dir, 0777) < 0 && errno != EEXIST)
		return tc_err(-errno, "--export-sample %s: %s", dir, strerror(errno));
	snprintf(data, sizeof(data), "%s/sample-%.1fkPa.data", dir, s3 / 1e3);
	snprintf(par, sizeof(par), "%s/sample-%.1fkPa.json", dir, s3 / 1e3);
	rc = make_classes(d, &k);
	if (rc < 0)
		return rc;
	rc = write_data(data, d, &k);
	o = rc < 0 ? NULL : params_json(d, c, s3, p, &k);
	if (rc >= 0 && !o)
		rc = tc_err(-ENOMEM, "triaxial export: out of memory");
	if (rc >= 0 && json_dump_file(o, par, JSON_INDENT(1) | JSON_REAL_PRECISION(17)) != 0)
		rc = tc_err(-EIO, "triaxial export: cannot write %s", par);
	json_decref(o);
	free(k.r), free(k.of);
	return rc;
}
