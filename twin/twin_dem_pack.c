/*
 * twin_dem_pack.c - the gravel layer's packing: spheres with the gradation between the fines
 * size d_f and the largest sieve (those between d_f and the size cut set to the cut), made once
 * and cached on disk keyed by everything it depends on; the fraction finer than d_f is a fines
 * phase that fills the skeleton's voids and is not simulated (docs/twin-dem.md: the packing).
 *
 * Making it (tw_pack_dense, the triaxial sample's too): the spheres are placed at random at a
 * fraction of their size in the mould (260 × 100 mm) with its lid raised so that at full size
 * they fill about half of it, grown to full size without friction (radius expansion) and
 * compacted, still without friction, by the lid servoed to the compaction stress, to rest: the
 * densest state frictionless spheres reach (random close packing, denser with the sizes
 * mixed). Then friction (gravel and walls as twin.conf says) and gravity come on at the
 * compaction stress, to rest, and the lid is let up to the beam's weight, to rest. The number
 * of spheres is set so that the compacted layer is the mould's height (a second pass with the
 * count corrected when the first ends more than 1 % off). The beam is laid on the layer at the
 * lid's height. Contact forces at rest are kept with the packing: they are its state of
 * stress, which the quasi-static solve of the composite starts from.
 *
 * Measured (tw_packing_measure): the skeleton's porosity in the interior, a band of one mean
 * diameter left out along each wall and under the lid (exact sphere–box volumes), and in the
 * whole mould; the layer's with the fines; the coordination number.
 *
 * The cache: $TCRIG_CACHE, else $XDG_CACHE_HOME/tcrig, else ~/.cache/tcrig (twin.conf or
 * --cache can name another); one file per packing, packing-<hash>.bin, written atomically.
 */
#include "twin_internal.h"

#include <gsl/gsl_integration.h>
#include <gsl/gsl_rng.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define PACK_MAGIC  "TCRIGPK3"
#define GEN_MODULUS TW_GEN_MODULUS
/* The first guess of the whole mould's porosity (spheres only, the walls' loosening with it)
 * that sets the count of spheres; a second pass corrects it. */
#define PACK_FIRST_GUESS 0.40

/* Fraction passing at diameter dd (log-linear between sieves). */
static double passing_at(const struct tw_cfg *c, double dd)
{
	if (dd >= c->sieve[0])
		return c->passing[0];
	for (int k = 0; k + 1 < c->nsieve; k++) {
		double a = c->sieve[k], b = c->sieve[k + 1];
		if (dd <= a && dd >= b) {
			double f = log(dd / b) / log(a / b);
			return c->passing[k + 1] + f * (c->passing[k] - c->passing[k + 1]);
		}
	}
	return c->passing[c->nsieve - 1] * dd / c->sieve[c->nsieve - 1];
}

double tw_fines_size(const struct tw_cfg *c)
{
	return c->fines < c->size_cut ? c->fines : c->size_cut;
}

double tw_fines_fraction(const struct tw_cfg *c)
{
	return tw_fines_size(c) > 0 ? passing_at(c, tw_fines_size(c)) : 0;
}

double tw_sphere_density(const struct tw_cfg *c)
{
	return c->dem_density / (1 - tw_fines_fraction(c));
}

int tw_gradation_radii(const struct tw_cfg *c, double volume, uint64_t seed, double **out,
		       int *nout)
{
	gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
	double cut = c->size_cut, *r = NULL, acc = 0, pf = tw_fines_fraction(c);
	int n = 0, cap = 0;

	if (!rng)
		return tc_err(-ENOMEM, "twin: out of memory");
	gsl_rng_set(rng, (unsigned long)seed);
	/* volume is the spheres': the gradation's solid without the fines phase. Bands above the
	 * cut, then the cut itself for everything between d_f and the cut */
	volume /= 1 - pf;
	for (int k = -1; k + 1 < c->nsieve; k++) {
		double hi, lo, frac, target;

		if (k < 0) {
			hi = lo = cut;
			frac = passing_at(c, cut) - pf;
		} else {
			hi = c->sieve[k];
			lo = c->sieve[k + 1];
			if (hi <= cut)
				continue;
			if (lo < cut)
				lo = cut;
			frac = c->passing[k] - passing_at(c, lo);
		}
		target = frac * volume;
		acc = 0;
		while (acc < target) {
			double dd = lo + (hi - lo) * gsl_rng_uniform(rng), v = M_PI / 6 * dd * dd * dd;

			if (acc + v / 2 > target)
				break;
			if (n == cap) {
				double *t = realloc(r, (size_t)(cap ? cap * 2 : 1024) * sizeof(double));
				if (!t) {
					free(r);
					gsl_rng_free(rng);
					return tc_err(-ENOMEM, "twin: out of memory");
				}
				r = t;
				cap = cap ? cap * 2 : 1024;
			}
			r[n++] = dd / 2;
			acc += v;
		}
	}
	gsl_rng_free(rng);
	/* largest first (placement), deterministic */
	for (int i = 1; i < n; i++) {
		double v = r[i];
		int j = i - 1;
		while (j >= 0 && r[j] < v) {
			r[j + 1] = r[j];
			j--;
		}
		r[j + 1] = v;
	}
	*out = r;
	*nout = n;
	return 0;
}

/* Random placement without overlap at a fraction s of the radii (a cell grid of the largest). */
static int place(struct tw_dem *d, const double *rf, double s, const double lo[3],
		 const double hi[3], gsl_rng *rng)
{
	double cs = 2 * rf[0] * s;
	int nc[3], *head, *next, placed = 0;

	for (int c = 0; c < 3; c++)
		nc[c] = (int)((hi[c] - lo[c]) / cs) + 1;
	head = malloc((size_t)nc[0] * nc[1] * nc[2] * sizeof(int));
	next = malloc((size_t)d->n * sizeof(int));
	if (!head || !next) {
		free(head);
		free(next);
		return tc_err(-ENOMEM, "twin: out of memory");
	}
	for (int i = 0; i < nc[0] * nc[1] * nc[2]; i++)
		head[i] = -1;
	for (int i = 0; i < d->n; i++) {
		double ri = rf[i] * s, p[3];
		int ok = 0;

		for (int attempt = 0; attempt < 20000 && !ok; attempt++) {
			int ci[3];
			ok = 1;
			for (int c = 0; c < 3; c++) {
				p[c] = lo[c] + ri + (hi[c] - lo[c] - 2 * ri) * gsl_rng_uniform(rng);
				ci[c] = (int)((p[c] - lo[c]) / cs);
			}
			for (int dz = -1; dz <= 1 && ok; dz++)
				for (int dy = -1; dy <= 1 && ok; dy++)
					for (int dx = -1; dx <= 1 && ok; dx++) {
						int a = ci[0] + dx, b = ci[1] + dy, e = ci[2] + dz;
						if (a < 0 || b < 0 || e < 0 || a >= nc[0] ||
						    b >= nc[1] || e >= nc[2])
							continue;
						for (int j = head[a + nc[0] * (b + nc[1] * e)];
						     j >= 0 && ok; j = next[j]) {
							double q = 0, rr = ri + rf[j] * s;
							for (int c = 0; c < 3; c++)
								q += (p[c] - d->x[3 * j + c]) *
								     (p[c] - d->x[3 * j + c]);
							if (q < rr * rr)
								ok = 0;
						}
					}
		}
		if (!ok) {
			free(head);
			free(next);
			return tc_err(-EAGAIN, "twin: cannot place particle %d of %d", i, d->n);
		}
		{
			int ci[3], k;
			for (int c = 0; c < 3; c++) {
				d->x[3 * i + c] = p[c];
				ci[c] = (int)((p[c] - lo[c]) / cs);
			}
			k = ci[0] + nc[0] * (ci[1] + nc[1] * ci[2]);
			next[i] = head[k];
			head[k] = i;
			placed++;
		}
	}
	free(head);
	free(next);
	return placed;
}

int tw_pack_place(struct tw_dem *d, const double *rf, double s, const double lo[3],
		  const double hi[3], uint64_t seed)
{
	gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
	int rc;

	if (!rng)
		return tc_err(-ENOMEM, "twin: out of memory");
	gsl_rng_set(rng, (unsigned long)seed);
	rc = place(d, rf, s, lo, hi, rng);
	gsl_rng_free(rng);
	return rc;
}

/* ---- making a skeleton dense ------------------------------------------------------------- */

#define PACK_GROW_STAGES 20	/* radius expansion from PACK_PLACE_SCALE to full size */
#define PACK_GROW_CYCLES 400	/* at most, a stage */
#define PACK_SERVO_STEP	 2e-4	/* a servoed wall's largest move a cycle, in smallest radii,
				 * at the packing's modulus GEN_MODULUS */
#define PACK_REST_RATIO	 1e-5	/* at rest: the unbalanced-force ratio (PFC's default) */
#define PACK_REST_STRESS 0.01	/* ... and every servoed wall within this of its stress */
#define PACK_MAX_CYCLES	 150000 /* a stage held to rest: at most */

static double wall_area(const struct tw_dem *d, int k)
{
	int ax = k >> 1, a = (ax + 1) % 3, b = (ax + 2) % 3;

	return (d->hi[a] - d->lo[a]) * (d->hi[b] - d->lo[b]);
}

/* The walls in mask move toward the stress target: each by step times its relative stress
 * error (clamped to ±1), outward when it carries too much. Returns the largest error. */
static double servo_walls(struct tw_dem *d, unsigned mask, double target, double step)
{
	double worst = 0;

	for (int k = 0; k < 6; k++) {
		double e;

		if (!(mask >> k & 1))
			continue;
		e = (d->wall_force[k] / wall_area(d, k) - target) / target;
		e = e > 1 ? 1 : e < -1 ? -1 : e;
		worst = fabs(e) > worst ? fabs(e) : worst;
		if (k & 1)
			d->hi[k >> 1] += step * e;
		else
			d->lo[k >> 1] -= step * e;
	}
	return worst;
}

/* Cycles with the walls in mask servoed to target until at rest (PACK_REST_*, after at least
 * min cycles) or max cycles; the cycles, or -EIO if the kernel failed. */
static long servo_to_rest(struct tw_dem *d, unsigned mask, double target, double step, long min,
			  long max, const char *what)
{
	double e = 1, ratio = 1;

	for (long k = 0; k < max; k++) {
		e = servo_walls(d, mask, target, step);
		ratio = tw_dem_step(d);
		if (!isfinite(ratio))
			return tc_err(-EIO, "twin: the packing's cycling failed");
		if (k >= min && ratio < PACK_REST_RATIO && e < PACK_REST_STRESS)
			return k + 1;
	}
	tc_warn("twin: the packing's %s did not come to rest in %ld cycles (unbalanced-force "
		"ratio %.2g, walls within %.1f %% of %.0f Pa); going on from there",
		what, max, ratio, 100 * e, target);
	return max;
}

long tw_pack_dense(struct tw_dem *d, const double *rf, const struct tw_pack_spec *s)
{
	double rmin = INFINITY, step;
	long cyc = 0, k;

	for (int i = 0; i < d->n; i++)
		rmin = rf[i] < rmin ? rf[i] : rmin;
	/* the servo's gain is the walls' stiffness (∝ E) times its step over the stress: a
	 * stiffer sample (the triaxial's, at the contact modulus) takes a smaller step (a
	 * larger one left its six walls ringing, at a ratio of 10⁻²) */
	step = PACK_SERVO_STEP * rmin * (GEN_MODULUS / d->E);
	d->mu = d->mu_wall = d->g = 0;
	d->skin = 0.2 * rmin;
	for (int st = 1; st <= PACK_GROW_STAGES; st++) {
		double sc = PACK_PLACE_SCALE + (1 - PACK_PLACE_SCALE) * st / PACK_GROW_STAGES;

		for (int i = 0; i < d->n; i++)
			d->r[i] = rf[d->id[i]] * sc; /* the kernel renumbers its particles */
		tw_dem_masses(d, s->density, 1);
		if (tw_dem_neighbours(d) < 0)
			return -ENOMEM;
		k = tw_dem_cycle(d, 1e-2, 50, PACK_GROW_CYCLES);
		if (k < 0)
			return tc_err(-EIO, "twin: the packing's cycling failed");
		cyc += k;
	}
	/* frictionless compaction to the densest state, then friction and gravity on */
	k = servo_to_rest(d, s->servo, s->stress, step, 1000, PACK_MAX_CYCLES,
			  "frictionless compaction");
	if (k < 0)
		return k;
	cyc += k;
	d->mu = s->mu;
	d->mu_wall = s->mu_wall;
	d->g = s->g;
	k = servo_to_rest(d, s->servo, s->stress, step, 1000, PACK_MAX_CYCLES,
			  "compaction with friction");
	return k < 0 ? k : cyc + k;
}

/* ---- measuring it ------------------------------------------------------------------------ */

/* S(u) = ∫0^u √(ρ² − X²) dX */
static double chord_integral(double u, double rho)
{
	return 0.5 * (u * sqrt(fmax(rho * rho - u * u, 0)) + rho * rho * asin(fmin(u / rho, 1)));
}

/* The signed area of the disc of radius rho (centre 0) in the rectangle between 0 and (x, y). */
static double disc_corner(double x, double y, double rho)
{
	double sg = (x < 0) != (y < 0) ? -1 : 1, xp = fmin(fabs(x), rho), yp = fmin(fabs(y), rho),
	       x0;

	if (xp * xp + yp * yp <= rho * rho)
		return sg * xp * yp;
	x0 = sqrt(rho * rho - yp * yp);
	return sg * (yp * x0 + chord_integral(xp, rho) - chord_integral(x0, rho));
}

struct slice {
	double R, x0, x1, y0, y1; /* the rectangle relative to the centre */
};

/* The area of the sphere's slice at height z (from its centre) in the rectangle. */
static double slice_area(double z, void *arg)
{
	const struct slice *s = arg;
	double rho2 = s->R * s->R - z * z, rho;

	if (rho2 <= 0)
		return 0;
	rho = sqrt(rho2);
	return disc_corner(s->x1, s->y1, rho) - disc_corner(s->x0, s->y1, rho) -
	       disc_corner(s->x1, s->y0, rho) + disc_corner(s->x0, s->y0, rho);
}

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;

	return (x > y) - (x < y);
}

/* The heights in (za, zb) where the slice's area has a kink (its disc meets an edge or a
 * corner of the rectangle), with za and zb, sorted: the break points of QAGP. */
static int slice_breaks(const struct slice *s, double za, double zb, double *pts)
{
	double e[4] = {s->x0, s->x1, s->y0, s->y1}, d2[8];
	int n = 0, m = 0;

	for (int k = 0; k < 4; k++)
		d2[m++] = e[k] * e[k];
	for (int a = 0; a < 2; a++)
		for (int b = 2; b < 4; b++)
			d2[m++] = e[a] * e[a] + e[b] * e[b];
	pts[n++] = za;
	pts[n++] = zb;
	for (int k = 0; k < m; k++) {
		double h2 = s->R * s->R - d2[k];

		if (h2 <= 0)
			continue;
		for (int sg = -1; sg <= 1; sg += 2) {
			double z = sg * sqrt(h2);

			if (z > za && z < zb)
				pts[n++] = z;
		}
	}
	qsort(pts, (size_t)n, sizeof(double), cmp_double);
	m = 1;
	for (int k = 1; k < n; k++)
		if (pts[k] > pts[m - 1])
			pts[m++] = pts[k];
	return m;
}

double tw_sphere_box_volume(const double x[3], double R, const double lo[3], const double hi[3])
{
	struct slice s = {R, lo[0] - x[0], hi[0] - x[0], lo[1] - x[1], hi[1] - x[1]};
	double za = fmax(-R, lo[2] - x[2]), zb = fmin(R, hi[2] - x[2]), pts[20], v, err;
	int inside = 1, np;
	gsl_integration_workspace *w;
	gsl_function f = {slice_area, &s};

	for (int c = 0; c < 3; c++) {
		if (x[c] + R <= lo[c] || x[c] - R >= hi[c])
			return 0;
		inside &= x[c] - R >= lo[c] && x[c] + R <= hi[c];
	}
	if (inside)
		return 4.0 / 3 * M_PI * R * R * R;
	if (s.x0 <= -R && s.x1 >= R && s.y0 <= -R && s.y1 >= R) /* cut in z alone: two caps */
		return M_PI * (R * R * (zb - za) - (zb * zb * zb - za * za * za) / 3);
	np = slice_breaks(&s, za, zb, pts);
	w = gsl_integration_workspace_alloc(256);
	if (!w)
		return NAN;
	gsl_set_error_handler_off();
	if (gsl_integration_qagp(&f, pts, (size_t)np, 0, 1e-12, 256, w, &v, &err) != 0 &&
	    err > 1e-9 * R * R * R)
		v = NAN;
	gsl_integration_workspace_free(w);
	return v;
}

double tw_solid_in_box(const double *x, const double *r, int n, const double lo[3],
		       const double hi[3])
{
	double v = 0;

	for (int i = 0; i < n; i++)
		v += tw_sphere_box_volume(x + 3 * i, r[i], lo, hi);
	return v;
}

/* Closed contacts per particle (pairs and walls, overlap > 0) into cnt; the coordination; the
 * mechanical one: the contacts among the particles with at least two, per such particle (the
 * rattlers, fewer than two, and every contact they have left out). */
static void coordination(const struct tw_packing *p, int *cnt, struct tw_pack_figures *f)
{
	long all = 0, mech = 0;
	int kept = 0;

	memset(cnt, 0, (size_t)p->n * sizeof(int));
	for (int k = 0; k < p->nc; k++)
		if (p->c[k].gap < 0) {
			cnt[p->c[k].i]++;
			if (p->c[k].j >= 0)
				cnt[p->c[k].j]++;
		}
	for (int i = 0; i < p->n; i++)
		all += cnt[i];
	for (int k = 0; k < p->nc; k++) {
		const struct tw_pcontact *c = &p->c[k];

		if (c->gap >= 0 || cnt[c->i] < 2)
			continue;
		if (c->j < 0)
			mech++;
		else if (cnt[c->j] >= 2)
			mech += 2;
	}
	f->rattlers = 0;
	for (int i = 0; i < p->n; i++) {
		f->rattlers += cnt[i] < 2;
		kept += cnt[i] >= 2;
	}
	f->coord = p->n ? (double)all / p->n : 0;
	f->coord_mech = kept ? (double)mech / kept : 0;
}

void tw_packing_measure(struct tw_packing *p, const struct tw_cfg *c)
{
	struct tw_pack_figures *f = &p->fig;
	double lo[3] = {0, 0, 0}, hi[3] = {p->L, p->W, p->H}, dmean = 0, vol;
	int *cnt = malloc((size_t)p->n * sizeof(int) + 8);

	for (int i = 0; i < p->n; i++)
		dmean += 2 * p->r[i] / p->n;
	f->band = dmean;
	f->fines = tw_fines_size(c);
	f->fines_frac = tw_fines_fraction(c);
	f->n_whole = 1 - tw_solid_in_box(p->x, p->r, p->n, lo, hi) / (p->L * p->W * p->H);
	for (int a = 0; a < 3; a++) {
		lo[a] += f->band;
		hi[a] -= f->band;
	}
	vol = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
	f->n_interior = vol > 0 ? 1 - tw_solid_in_box(p->x, p->r, p->n, lo, hi) / vol : NAN;
	if (cnt)
		coordination(p, cnt, f);
	else
		f->coord = f->coord_mech = NAN;
	free(cnt);
}

void tw_packing_info(const struct tw_packing *p, struct tc_twin_info *info)
{
	const struct tw_pack_figures *f = &p->fig;

	info->porosity = f->n_whole;
	info->porosity_interior = f->n_interior;
	info->porosity_layer = tw_layer_porosity(f->n_interior, f->fines_frac);
	info->porosity_layer_whole = tw_layer_porosity(f->n_whole, f->fines_frac);
	info->fines_mm = f->fines * 1e3;
	info->fines_fraction = f->fines_frac;
	info->wall_band_mm = f->band * 1e3;
	info->coordination = f->coord;
	info->coordination_mech = f->coord_mech;
	info->rattlers = f->rattlers;
}

static void log_line(FILE *log, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void log_line(FILE *log, const char *fmt, ...)
{
	va_list ap;

	if (!log)
		return;
	va_start(ap, fmt);
	fprintf(log, "tcrig: twin: ");
	vfprintf(log, fmt, ap);
	fputc('\n', log);
	va_end(ap);
	fflush(log);
}

/* The contacts at rest (pairs within the skin, walls touching). */
static int record_contacts(struct tw_dem *d, struct tw_packing *p)
{
	int cap = d->nb_n + 6 * d->n + 1, nc = 0;

	p->c = calloc((size_t)cap, sizeof(*p->c));
	if (!p->c)
		return tc_err(-ENOMEM, "twin: out of memory");
	for (int i = 0; i < d->n; i++) {
		for (int k = d->nb_start[i]; k < d->nb_start[i + 1]; k++) {
			int j = d->nb_j[k];
			double q = 0, dist, ov, kn, ks;
			struct tw_pcontact *c;

			for (int a = 0; a < 3; a++)
				q += (d->x[3 * j + a] - d->x[3 * i + a]) *
				     (d->x[3 * j + a] - d->x[3 * i + a]);
			dist = sqrt(q);
			ov = d->r[i] + d->r[j] - dist;
			if (ov < -d->skin)
				continue;
			c = &p->c[nc++];
			c->i = i;
			c->j = j;
			tw_dem_contact_k(d, d->r[i], d->r[j], &kn, &ks);
			c->fn = ov > 0 ? kn * ov : 0;
			c->gap = -ov;
			for (int a = 0; a < 3; a++)
				c->ft[a] = d->nb_ft[(size_t)a * d->nb_n + k];
		}
		for (int w = 0; w < 6; w++) {
			int ax = w >> 1, hi = w & 1;
			double pen, kn, ks;
			struct tw_pcontact *c;

			pen = hi ? d->x[3 * i + ax] + d->r[i] - d->hi[ax]
				 : d->lo[ax] - (d->x[3 * i + ax] - d->r[i]);
			if (pen < -d->skin)
				continue;
			c = &p->c[nc++];
			c->i = i;
			c->j = -(w + 1);
			tw_dem_contact_k(d, d->r[i], 0, &kn, &ks);
			c->fn = pen > 0 ? kn * pen : 0;
			c->gap = -pen;
			memcpy(c->ft, d->wall_ft + 18 * i + 3 * w, sizeof(c->ft));
		}
	}
	p->nc = nc;
	return 0;
}

/* One attempt at the layer: nsolid of spheres' volume made dense in the mould L × W (its lid
 * raised to start); d is left with the layer at the compaction stress, rf its radii. */
static long dense_layer(const struct tw_cfg *c, double L, double W, double H, double vsolid,
			struct tw_dem *d, double **rf, FILE *log)
{
	double lo[3] = {0, 0, 0}, hi[3] = {L, W, 0};
	struct tw_pack_spec s = {.density = tw_sphere_density(c),
				 .stress = c->compaction,
				 .servo = 1u << 5,
				 .mu = c->friction,
				 .mu_wall = c->wall_friction,
				 .g = TW_G};
	int n, rc;
	long cyc;

	rc = tw_gradation_radii(c, vsolid, c->seed, rf, &n);
	if (rc < 0)
		return rc;
	rc = tw_dem_alloc(d, n, c->threads);
	if (rc < 0) {
		free(*rf);
		*rf = NULL;
		return rc;
	}
	/* at full size the spheres fill half of the raised mould */
	hi[2] = vsolid / (0.5 * L * W);
	if (hi[2] < H)
		hi[2] = H;
	log_line(log,
		 "making the gravel packing: %d spheres (%.3g to %.3g mm, size cut %.3g mm, "
		 "fines below %.3g mm: %.0f %% of the mass) in %.0f x %.0f x %.0f mm (once; "
		 "then cached)",
		 n, 2e3 * (*rf)[n - 1], 2e3 * (*rf)[0], c->size_cut * 1e3, tw_fines_size(c) * 1e3,
		 100 * tw_fines_fraction(c), L * 1e3, W * 1e3, H * 1e3);
	d->E = GEN_MODULUS;
	d->kn_ks = c->kn_ks;
	d->damp = c->damping;
	for (int k = 0; k < 3; k++) {
		d->lo[k] = lo[k];
		d->hi[k] = hi[k];
	}
	for (int k = 0; k < 6; k++)
		d->wall_on[k] = 1;
	rc = tw_pack_place(d, *rf, PACK_PLACE_SCALE, lo, hi, c->seed + 1);
	if (rc < 0)
		return rc;
	cyc = tw_pack_dense(d, *rf, &s);
	if (cyc >= 0)
		log_line(log, "  compacted at %.0f kPa: lid at %.2f mm, %ld cycles",
			 c->compaction / 1e3, d->hi[2] * 1e3, cyc);
	return cyc;
}

/* The lid let up slowly from the compaction stress to the beam's weight (a ramp of its
 * target), then held there until the layer is at rest: the beam is laid on the compacted
 * layer, as in the lab. */
static long unload(struct tw_dem *d, double from, double to, double step)
{
	const long ramp = 8000;
	long k;

	/* the servo's move is relative to its target: at a lower stress, a smaller step keeps
	 * its gain (the lid's stiffness over the target) what it was at the compaction stress */
	for (k = 0; k < ramp; k++) {
		double target = from + (to - from) * (double)k / ramp;

		servo_walls(d, 1u << 5, target, step * target / from);
		if (!isfinite(tw_dem_step(d)))
			return tc_err(-EIO, "twin: the packing's cycling failed");
	}
	k = servo_to_rest(d, 1u << 5, to, step * to / from, 1000, PACK_MAX_CYCLES, "unloading");
	return k < 0 ? k : ramp + k;
}

int tw_packing_generate(const struct tw_cfg *c, double L, double W, double H, double porosity,
			struct tw_packing *p, FILE *log)
{
	double *rf = NULL, w0, vs = 0, vsolid = (1 - porosity) * L * W * H, rmin;
	struct tw_dem d;
	int n, rc;
	long cyc = 0, k;

	memset(p, 0, sizeof(*p));
	memset(&d, 0, sizeof(d));
	w0 = tc_wall_now();
	/* the count of spheres: a first guess from porosity, corrected once if the compacted
	 * layer is more than 1 % off the mould's height */
	for (int pass = 0;; pass++) {
		k = dense_layer(c, L, W, H, vsolid, &d, &rf, log);
		if (k < 0) {
			rc = (int)k;
			goto fail;
		}
		cyc += k;
		if (pass == 1 || fabs(d.hi[2] - H) <= 0.01 * H)
			break;
		vsolid *= H / d.hi[2];
		tw_dem_free(&d);
		free(rf);
		rf = NULL;
	}
	n = d.n;
	rmin = rf[n - 1];
	k = unload(&d, c->compaction, c->lid_stress, PACK_SERVO_STEP * rmin);
	if (k < 0) {
		rc = (int)k;
		goto fail;
	}
	cyc += k;
	log_line(log, "  under the beam's weight (%.0f Pa): lid at %.2f mm, %.0f Pa", c->lid_stress,
		 d.hi[2] * 1e3, d.wall_force[5] / wall_area(&d, 5));
	p->H = d.hi[2]; /* the beam's bottom face */
	for (int i = 0; i < n; i++) {
		memset(d.v + 3 * i, 0, 3 * sizeof(double));
		vs += 4.0 / 3 * M_PI * d.r[i] * d.r[i] * d.r[i];
	}
	p->n = n;
	p->L = L;
	p->W = W;
	p->porosity = 1 - vs / (L * W * p->H);
	p->x = malloc((size_t)n * 3 * sizeof(double));
	p->r = malloc((size_t)n * sizeof(double));
	if (!p->x || !p->r) {
		rc = tc_err(-ENOMEM, "twin: out of memory");
		goto fail;
	}
	/* the list of now (it may renumber the particles), then the particles as it left them */
	rc = tw_dem_neighbours(&d);
	if (rc < 0)
		goto fail;
	memcpy(p->x, d.x, (size_t)n * 3 * sizeof(double));
	memcpy(p->r, d.r, (size_t)n * sizeof(double));
	rc = record_contacts(&d, p);
	if (rc == 0)
		rc = tw_packing_sort(p);
	if (rc < 0)
		goto fail;
	tw_packing_measure(p, c);
	p->gen_wall_s = tc_wall_now() - w0;
	log_line(log,
		 "  settled: top at %.2f mm, skeleton porosity %.3f in the interior (%.3f in "
		 "the whole mould), the layer with the fines %.3f; coordination %.2f (%.2f "
		 "without %d rattlers); %d contacts, %ld cycles in all, %.1f s",
		 p->H * 1e3, p->fig.n_interior, p->fig.n_whole,
		 tw_layer_porosity(p->fig.n_interior, p->fig.fines_frac), p->fig.coord,
		 p->fig.coord_mech, p->fig.rattlers, p->nc, cyc, p->gen_wall_s);
	tw_dem_free(&d);
	free(rf);
	return 0;
fail:
	tw_dem_free(&d);
	free(rf);
	tw_packing_free(p);
	return rc;
}

void tw_packing_free(struct tw_packing *p)
{
	free(p->x);
	free(p->r);
	free(p->c);
	p->x = p->r = NULL;
	p->c = NULL;
	p->n = p->nc = 0;
}

/* The place of a contact in its particle's list: pairs by j, then the walls in order. */
static int contact_key(const struct tw_pcontact *c, int n)
{
	return c->j >= 0 ? c->j : n - (c->j + 1);
}

/* The contacts in place by i, then contact_key (a counting sort by i; an insertion sort of each
 * particle's few). */
static int order_contacts(struct tw_packing *p)
{
	struct tw_pcontact *out = malloc((size_t)(p->nc + 1) * sizeof(*out));
	int *start = calloc((size_t)p->n + 2, sizeof(int));

	if (!out || !start) {
		free(out), free(start);
		return tc_err(-ENOMEM, "twin: out of memory");
	}
	for (int k = 0; k < p->nc; k++)
		start[p->c[k].i + 2]++;
	for (int i = 0; i < p->n; i++)
		start[i + 2] += start[i + 1];
	for (int k = 0; k < p->nc; k++)
		out[start[p->c[k].i + 1]++] = p->c[k];
	for (int i = 0; i < p->n; i++)
		for (int a = start[i] + 1; a < start[i + 1]; a++) {
			struct tw_pcontact v = out[a];
			int b = a - 1;

			while (b >= start[i] &&
			       contact_key(&out[b], p->n) > contact_key(&v, p->n)) {
				out[b + 1] = out[b];
				b--;
			}
			out[b + 1] = v;
		}
	free(p->c);
	free(start);
	p->c = out;
	return 0;
}

int tw_packing_sort(struct tw_packing *p)
{
	int n = p->n, *perm = malloc((size_t)n * sizeof(int) + 8), *inv;
	double *x = malloc(3 * (size_t)n * sizeof(double) + 8), *r;
	int rc;

	inv = malloc((size_t)n * sizeof(int) + 8);
	r = malloc((size_t)n * sizeof(double) + 8);
	if (!perm || !inv || !x || !r) {
		free(perm), free(inv), free(x), free(r);
		return tc_err(-ENOMEM, "twin: out of memory");
	}
	rc = tw_spatial_order(p->x, p->r, n, perm);
	if (rc < 0) {
		free(perm), free(inv), free(x), free(r);
		return rc;
	}
	for (int q = 0; q < n; q++) {
		inv[perm[q]] = q;
		memcpy(x + 3 * (size_t)q, p->x + 3 * (size_t)perm[q], 3 * sizeof(double));
		r[q] = p->r[perm[q]];
	}
	free(p->x), free(p->r);
	p->x = x, p->r = r;
	/* a pair whose ends change places keeps its force as the force on its new j */
	for (int k = 0; k < p->nc; k++) {
		struct tw_pcontact *c = &p->c[k];

		c->i = inv[c->i];
		if (c->j >= 0) {
			c->j = inv[c->j];
			if (c->i > c->j) {
				int t = c->i;

				c->i = c->j, c->j = t;
				for (int a = 0; a < 3; a++)
					c->ft[a] = -c->ft[a];
			}
		}
	}
	free(perm), free(inv);
	return order_contacts(p);
}

/* ---- the cache ------------------------------------------------------------------------------- */

static void cache_key(const struct tw_cfg *c, double L, double W, double H, char *key, size_t n)
{
	size_t len =
	    (size_t)snprintf(key, n,
			     "v9;L=%.6g;W=%.6g;H=%.6g;cut=%.6g;fines=%.6g;n0=%.6g;"
			     "kn_ks=%.6g;mu=%.6g;wall=%.6g;comp=%.6g;lid=%.6g;rho=%.6g;"
			     "damp=%.6g;seed=%llu;Egen=%.6g;sieves=",
			     L, W, H, c->size_cut, tw_fines_size(c), PACK_FIRST_GUESS, c->kn_ks,
			     c->friction, c->wall_friction, c->compaction, c->lid_stress,
			     c->dem_density, c->damping, (unsigned long long)c->seed, GEN_MODULUS);
	for (int i = 0; i < c->nsieve && len < n; i++)
		len += (size_t)snprintf(key + len, n - len, "%.6g:%.6g,", c->sieve[i], c->passing[i]);
}

static uint64_t fnv1a(const char *s)
{
	uint64_t h = 1469598103934665603ULL;

	for (; *s; s++) {
		h ^= (unsigned char)*s;
		h *= 1099511628211ULL;
	}
	return h;
}

static int mkdir_p(const char *path)
{
	char tmp[TC_PATH_LEN];

	if (tc_strlcpy(tmp, path, sizeof(tmp)) < 0)
		return -ENAMETOOLONG;
	for (char *s = tmp + 1; *s; s++)
		if (*s == '/') {
			*s = '\0';
			if (mkdir(tmp, 0777) < 0 && errno != EEXIST)
				return -errno;
			*s = '/';
		}
	if (mkdir(tmp, 0777) < 0 && errno != EEXIST)
		return -errno;
	return 0;
}

static int cache_read(const char *path, const char *key, struct tw_packing *p)
{
	FILE *f = fopen(path, "rb");
	char magic[8], kbuf[2048];
	uint32_t klen;
	int ok = 0;

	if (!f)
		return 0;
	memset(p, 0, sizeof(*p));
	if (fread(magic, 1, 8, f) == 8 && memcmp(magic, PACK_MAGIC, 8) == 0 &&
	    fread(&klen, 4, 1, f) == 1 && klen < sizeof(kbuf) && fread(kbuf, 1, klen, f) == klen) {
		kbuf[klen] = '\0';
		if (strcmp(kbuf, key) == 0 && fread(&p->n, sizeof(int), 1, f) == 1 &&
		    fread(&p->nc, sizeof(int), 1, f) == 1 && p->n > 0 && p->n < 50000000 &&
		    p->nc >= 0 && p->nc < 500000000 && fread(&p->L, sizeof(double), 1, f) == 1 &&
		    fread(&p->W, sizeof(double), 1, f) == 1 &&
		    fread(&p->H, sizeof(double), 1, f) == 1 &&
		    fread(&p->porosity, sizeof(double), 1, f) == 1) {
			p->x = malloc((size_t)p->n * 3 * sizeof(double));
			p->r = malloc((size_t)p->n * sizeof(double));
			p->c = malloc((size_t)(p->nc + 1) * sizeof(*p->c));
			ok = p->x && p->r && p->c &&
			     fread(p->r, sizeof(double), (size_t)p->n, f) == (size_t)p->n &&
			     fread(p->x, sizeof(double), 3 * (size_t)p->n, f) == 3 * (size_t)p->n &&
			     fread(p->c, sizeof(*p->c), (size_t)p->nc, f) == (size_t)p->nc;
		}
	}
	fclose(f);
	if (!ok) {
		tw_packing_free(p);
		return 0;
	}
	for (int k = 0; k < p->nc; k++)
		if (p->c[k].i < 0 || p->c[k].i >= p->n || p->c[k].j >= p->n || p->c[k].j < -6) {
			tw_packing_free(p);
			return 0;
		}
	return 1;
}

static int cache_write(const char *path, const char *key, const struct tw_packing *p)
{
	char tmp[TC_PATH_LEN * 2 + 32];
	FILE *f;
	uint32_t klen = (uint32_t)strlen(key);
	int ok;

	snprintf(tmp, sizeof(tmp), "%s.%d.tmp", path, (int)getpid());
	f = fopen(tmp, "wb");
	if (!f)
		return -errno;
	ok = fwrite(PACK_MAGIC, 1, 8, f) == 8 && fwrite(&klen, 4, 1, f) == 1 &&
	     fwrite(key, 1, klen, f) == klen && fwrite(&p->n, sizeof(int), 1, f) == 1 &&
	     fwrite(&p->nc, sizeof(int), 1, f) == 1 && fwrite(&p->L, sizeof(double), 1, f) == 1 &&
	     fwrite(&p->W, sizeof(double), 1, f) == 1 && fwrite(&p->H, sizeof(double), 1, f) == 1 &&
	     fwrite(&p->porosity, sizeof(double), 1, f) == 1 &&
	     fwrite(p->r, sizeof(double), (size_t)p->n, f) == (size_t)p->n &&
	     fwrite(p->x, sizeof(double), 3 * (size_t)p->n, f) == 3 * (size_t)p->n &&
	     fwrite(p->c, sizeof(*p->c), (size_t)p->nc, f) == (size_t)p->nc;
	if (fclose(f) != 0)
		ok = 0;
	if (!ok || rename(tmp, path) < 0) {
		unlink(tmp);
		return -EIO;
	}
	return 0;
}

int tw_packing_get(const struct tw_cfg *c, double L, double W, double H, struct tw_packing *p)
{
	char key[2048], path[TC_PATH_LEN * 2];
	int rc;

	cache_key(c, L, W, H, key, sizeof(key));
	snprintf(path, sizeof(path), "%s/packing-%016llx.bin", c->cache_dir,
		 (unsigned long long)fnv1a(key));
	if (cache_read(path, key, p)) {
		/* a packing from elsewhere (another code's, in its order) too: in spatial order */
		rc = tw_packing_sort(p);
		if (rc < 0) {
			tw_packing_free(p);
			return rc;
		}
		tw_packing_measure(p, c);
		p->from_cache = 1;
		tc_strlcpy(p->path, path, sizeof(p->path));
		return 0;
	}
	rc = tw_packing_generate(c, L, W, H, PACK_FIRST_GUESS, p, c->quiet ? NULL : stderr);
	if (rc < 0)
		return rc;
	tc_strlcpy(p->path, path, sizeof(p->path));
	if (mkdir_p(c->cache_dir) < 0 || cache_write(path, key, p) < 0)
		tc_warn("twin: cannot write the packing cache %s (it will be made again next time)",
			path);
	return 0;
}
