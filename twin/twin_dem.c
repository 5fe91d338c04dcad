/*
 * twin_dem.c - the explicit discrete-element kernel: spheres with PFC's linear contact model
 * (deformability method: kn = E* π r̄² / (r1 + r2), r̄ = min(r1, r2), ks = kn / κ), a Coulomb
 * friction limit on a tangential spring that remembers each contact's history, Cundall's local
 * damping (F − α|F| sgn v per component), box walls with friction, gravity, velocity-Verlet
 * steps. It makes and checks the gravel packing (twin_dem_pack.c), runs the triaxial test, and
 * is what bench/bench_twin_dem.c measures.
 *
 * Contacts are found through a neighbour list with a skin: a cell grid sorts the particles in
 * O(N), pairs closer than r1 + r2 + skin are listed (i < j, CSR), and the list is rebuilt only
 * when a particle has moved half the skin. Two threads share a step: particles are split in
 * two ranges with equal pair counts; the first range's forces on the second go to a buffer that
 * is added before the integration, so that no force is written by two threads and a step needs
 * three barriers (start, forces in, integrated). The loops read the arrays through restrict
 * locals and damp without branches.
 */
#include "twin_internal.h"

#include <stdlib.h>
#include <string.h>

struct pool {
	pthread_t th;
	pthread_barrier_t start, done;
	struct tw_dem *d;
	int quit, split;
	double *ghost; /* forces and torques of range 0 on range 1: 6 (n - split) */
	double unb[2], con[2];
	int ncon[2];
	int running;
};

void tw_dem_contact_k(const struct tw_dem *d, double r1, double r2, double *kn, double *ks)
{
	double rb, L;

	if (r2 > 0) {
		rb = r1 < r2 ? r1 : r2;
		L = r1 + r2;
	} else { /* ball-facet: L = r */
		rb = r1;
		L = r1;
	}
	*kn = d->E * M_PI * rb * rb / L;
	*ks = *kn / d->kn_ks;
}

static void pool_stop(struct tw_dem *d);

void tw_dem_free(struct tw_dem *d)
{
	pool_stop(d);
	free(d->x);
	free(d->v);
	free(d->f);
	free(d->w);
	free(d->tq);
	free(d->r);
	free(d->m);
	free(d->minv);
	free(d->Iinv);
	free(d->nb_start);
	free(d->nb_j);
	free(d->nb_ft);
	free(d->nb_kn);
	free(d->near_wall);
	free(d->wall_hist);
	free(d->xlist);
	free(d->wall_ft);
	memset(d, 0, sizeof(*d));
}

int tw_dem_alloc(struct tw_dem *d, int n, int nthreads)
{
	size_t N = (size_t)n;

	memset(d, 0, sizeof(*d));
	d->n = n;
	d->x = calloc(3 * N, sizeof(double));
	d->v = calloc(3 * N, sizeof(double));
	d->f = calloc(3 * N, sizeof(double));
	d->w = calloc(3 * N, sizeof(double));
	d->tq = calloc(3 * N, sizeof(double));
	d->r = calloc(N, sizeof(double));
	d->m = calloc(N, sizeof(double));
	d->minv = calloc(N, sizeof(double));
	d->Iinv = calloc(N, sizeof(double));
	d->nb_start = calloc(N + 1, sizeof(int));
	d->xlist = calloc(3 * N, sizeof(double));
	d->wall_ft = calloc(18 * N, sizeof(double));
	d->near_wall = calloc(N, 1);
	d->wall_hist = calloc(N, 1);
	d->nthreads = nthreads < 1 ? 1 : nthreads > 2 ? 2 : nthreads;
	d->kn_ks = 1.4;
	d->damp = 0.7;
	if (!d->x || !d->v || !d->f || !d->w || !d->tq || !d->r || !d->m || !d->minv || !d->Iinv ||
	    !d->nb_start || !d->xlist || !d->wall_ft || !d->near_wall || !d->wall_hist) {
		tw_dem_free(d);
		return tc_err(-ENOMEM, "twin: out of memory for %d particles", n);
	}
	return 0;
}

void tw_dem_masses(struct tw_dem *d, double density, int scale_inertia)
{
	double rmin = INFINITY, kmax = 0, mmin;

	for (int i = 0; i < d->n; i++) {
		d->m[i] = density * 4.0 / 3.0 * M_PI * d->r[i] * d->r[i] * d->r[i];
		if (d->r[i] < rmin)
			rmin = d->r[i];
	}
	mmin = density * 4.0 / 3.0 * M_PI * rmin * rmin * rmin;
	for (int i = 0; i < d->n; i++) {
		/* density scaling: inertia ∝ r so that every particle has the smallest one's
		 * natural period under its contact stiffness (∝ r) */
		double mi = scale_inertia ? mmin * d->r[i] / rmin : d->m[i];
		double kn, ks;

		d->minv[i] = 1.0 / mi;
		d->Iinv[i] = 1.0 / (0.4 * mi * d->r[i] * d->r[i]);
		tw_dem_contact_k(d, d->r[i], 0, &kn, &ks);
		if (kn / mi > kmax)
			kmax = kn / mi;
	}
	/* a particle in a dense packing has ~6-10 contacts: the critical step of the stiffest
	 * mass-spring, with a margin */
	d->dt = 0.25 * 2.0 / sqrt(8.0 * kmax);
}

/* ---- neighbour list ------------------------------------------------------------------------ */

int tw_dem_neighbours(struct tw_dem *d)
{
	int n = d->n, nc[3], ncell, *head = NULL, *next = NULL, *cnt = NULL;
	double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
	double cs, rmax = 0;
	int *old_start = d->nb_start, *old_j = d->nb_j, old_n = d->nb_n;
	double *old_ft = d->nb_ft;
	int *ns = NULL, *nj = NULL, cap, m = 0;
	double *nft = NULL;

	for (int i = 0; i < n; i++) {
		for (int c = 0; c < 3; c++) {
			if (d->x[3 * i + c] < lo[c])
				lo[c] = d->x[3 * i + c];
			if (d->x[3 * i + c] > hi[c])
				hi[c] = d->x[3 * i + c];
		}
		if (d->r[i] > rmax)
			rmax = d->r[i];
	}
	d->rmax = rmax;
	if (d->skin <= 0)
		d->skin = 0.1 * rmax;
	cs = 2 * rmax + d->skin;
	for (int c = 0; c < 3; c++) {
		nc[c] = (int)((hi[c] - lo[c]) / cs) + 1;
		if (nc[c] > 1000)
			nc[c] = 1000;
	}
	ncell = nc[0] * nc[1] * nc[2];
	head = malloc((size_t)ncell * sizeof(int));
	next = malloc((size_t)n * sizeof(int));
	cnt = calloc((size_t)n + 1, sizeof(int));
	ns = calloc((size_t)n + 1, sizeof(int));
	cap = d->nb_cap > 0 ? d->nb_cap : 8 * n + 16;
	nj = malloc((size_t)cap * sizeof(int));
	if (!head || !next || !cnt || !ns || !nj) {
		free(head), free(next), free(cnt), free(ns), free(nj);
		return tc_err(-ENOMEM, "twin: out of memory for the neighbour list");
	}
	for (int i = 0; i < ncell; i++)
		head[i] = -1;
	/* cells in reverse so that each cell's list is in increasing index */
	for (int i = n - 1; i >= 0; i--) {
		int ci[3], k;
		for (int c = 0; c < 3; c++) {
			ci[c] = (int)((d->x[3 * i + c] - lo[c]) / cs);
			if (ci[c] >= nc[c])
				ci[c] = nc[c] - 1;
		}
		k = ci[0] + nc[0] * (ci[1] + nc[1] * ci[2]);
		next[i] = head[k];
		head[k] = i;
	}
	for (int i = 0; i < n; i++) {
		int ci[3];
		const double *xi = d->x + 3 * i;

		ns[i] = m;
		for (int c = 0; c < 3; c++) {
			ci[c] = (int)((xi[c] - lo[c]) / cs);
			if (ci[c] >= nc[c])
				ci[c] = nc[c] - 1;
		}
		/* collect j > i from the 27 cells, then sort (small insertion sort) */
		int start = m;
		for (int dz = -1; dz <= 1; dz++)
			for (int dy = -1; dy <= 1; dy++)
				for (int dx = -1; dx <= 1; dx++) {
					int a = ci[0] + dx, b = ci[1] + dy, e = ci[2] + dz;
					if (a < 0 || b < 0 || e < 0 || a >= nc[0] || b >= nc[1] ||
					    e >= nc[2])
						continue;
					for (int j = head[a + nc[0] * (b + nc[1] * e)]; j >= 0;
					     j = next[j]) {
						double r2, cut;
						if (j <= i)
							continue;
						r2 = 0;
						for (int c = 0; c < 3; c++) {
							double q = d->x[3 * j + c] - xi[c];
							r2 += q * q;
						}
						cut = d->r[i] + d->r[j] + d->skin;
						if (r2 >= cut * cut)
							continue;
						if (m == cap) {
							int *t = realloc(nj, (size_t)cap * 2 *
										 sizeof(int));
							if (!t) {
								free(head), free(next), free(cnt),
								    free(ns), free(nj);
								return tc_err(-ENOMEM,
									      "twin: out of memory "
									      "for the neighbour "
									      "list");
							}
							nj = t;
							cap *= 2;
						}
						nj[m++] = j;
					}
				}
		for (int a = start + 1; a < m; a++) {
			int v = nj[a], b = a - 1;
			while (b >= start && nj[b] > v) {
				nj[b + 1] = nj[b];
				b--;
			}
			nj[b + 1] = v;
		}
	}
	ns[n] = m;
	nft = calloc((size_t)m * 3 + 3, sizeof(double));
	if (!nft) {
		free(head), free(next), free(cnt), free(ns), free(nj);
		return tc_err(-ENOMEM, "twin: out of memory for the neighbour list");
	}
	/* carry the tangential history of pairs that stay listed */
	if (old_start && old_j && old_ft && old_n > 0) {
		for (int i = 0; i < n; i++) {
			int a = old_start[i], ae = old_start[i + 1], b = ns[i], be = ns[i + 1];
			while (a < ae && b < be) {
				if (old_j[a] == nj[b]) {
					memcpy(nft + 3 * b, old_ft + 3 * a, 3 * sizeof(double));
					a++, b++;
				} else if (old_j[a] < nj[b]) {
					a++;
				} else {
					b++;
				}
			}
		}
	}
	free(old_start);
	free(old_j);
	free(old_ft);
	free(d->nb_kn);
	d->nb_kn = malloc((size_t)m * sizeof(double) + 8);
	if (!d->nb_kn) {
		free(head), free(next), free(cnt), free(ns), free(nj), free(nft);
		d->nb_start = NULL, d->nb_j = NULL, d->nb_ft = NULL;
		return tc_err(-ENOMEM, "twin: out of memory for the neighbour list");
	}
	for (int i = 0; i < n; i++)
		for (int k = ns[i]; k < ns[i + 1]; k++) {
			double ks;
			tw_dem_contact_k(d, d->r[i], d->r[nj[k]], &d->nb_kn[k], &ks);
		}
	for (int i = 0; i < n; i++) {
		int near = 0;
		for (int k = 0; k < 6 && !near; k++) {
			int ax = k >> 1;
			double g = (k & 1) ? d->hi[ax] - (d->x[3 * i + ax] + d->r[i])
					   : (d->x[3 * i + ax] - d->r[i]) - d->lo[ax];
			near = d->wall_on[k] && g < d->skin;
		}
		/* a moving wall (a platen) may come closer: keep the top wall's neighbours near */
		d->near_wall[i] = (unsigned char)(near || d->wall_on[5]);
	}
	d->nb_start = ns;
	d->nb_j = nj;
	d->nb_ft = nft;
	d->nb_n = m;
	d->nb_cap = cap;
	memcpy(d->xlist, d->x, (size_t)n * 3 * sizeof(double));
	d->rebuilds++;
	free(head);
	free(next);
	free(cnt);
	if (d->pool) {
		struct pool *p = d->pool;
		int half = m / 2, s = 0;
		while (s < n && ns[s] < half)
			s++;
		if (s != p->split) {
			double *g = realloc(p->ghost, (size_t)(n - s) * 6 * sizeof(double) + 48);
			if (g) {
				p->ghost = g;
				p->split = s;
			}
		}
	}
	return 0;
}

static int need_rebuild(const struct tw_dem *d)
{
	double lim = 0.25 * d->skin * d->skin;

	for (int i = 0; i < d->n; i++) {
		double a = d->x[3 * i] - d->xlist[3 * i], b = d->x[3 * i + 1] - d->xlist[3 * i + 1],
		       c = d->x[3 * i + 2] - d->xlist[3 * i + 2];
		if (a * a + b * b + c * c > lim)
			return 1;
	}
	return 0;
}

/* ---- forces ---------------------------------------------------------------------------------- */

/* Forces of pairs with i in [i0, i1). Forces on particles >= gsplit go to ghost (if not NULL).
 * The arrays are read through restrict locals (a store to a force cannot change a position, a
 * stiffness or the list), so that the loop keeps them in registers; the arithmetic is the
 * contact law's, term by term. */
static void pair_forces(struct tw_dem *d, int i0, int i1, int gsplit, double *ghost, double *con,
			int *ncon)
{
	const double *restrict x = d->x, *restrict v = d->v, *restrict w = d->w, *restrict r = d->r;
	const double *restrict knl = d->nb_kn;
	const int *restrict start = d->nb_start, *restrict nbj = d->nb_j;
	double *restrict f = d->f, *restrict tq = d->tq, *restrict ftl = d->nb_ft;
	const double dt = d->dt, kr = 1.0 / d->kn_ks, mu = d->mu;
	double csum = 0;
	int nc = 0;

	for (int i = i0; i < i1; i++) {
		const double xi = x[3 * i], yi = x[3 * i + 1], zi = x[3 * i + 2], ri = r[i];
		const double vix = v[3 * i], viy = v[3 * i + 1], viz = v[3 * i + 2];
		const double wix = w[3 * i], wiy = w[3 * i + 1], wiz = w[3 * i + 2];
		double fix = 0, fiy = 0, fiz = 0, tix = 0, tiy = 0, tiz = 0;
		const int k1 = start[i + 1];

		for (int k = start[i]; k < k1; k++) {
			const int j = nbj[k];
			const double dx = x[3 * j] - xi, dy = x[3 * j + 1] - yi,
				     dz = x[3 * j + 2] - zi;
			const double rj = r[j], rs = ri + rj, d2 = dx * dx + dy * dy + dz * dz;
			double *ft = ftl + 3 * k;
			double dist, inv, nx, ny, nz, ov, kn, ks, fn, vcx, vcy, vcz, vn, fdot, ftm,
			    lim, ft0, ft1, ft2, Fx, Fy, Fz, tx, ty, tz;
			double *fj, *tj;

			if (d2 >= rs * rs) {
				ft[0] = ft[1] = ft[2] = 0;
				continue;
			}
			inv = 1.0 / sqrt(d2);
			dist = d2 * inv;
			nx = dx * inv, ny = dy * inv, nz = dz * inv;
			ov = rs - dist;
			kn = knl[k];
			ks = kn * kr;
			fn = kn * ov;
			{
				const double wjx = w[3 * j], wjy = w[3 * j + 1], wjz = w[3 * j + 2];

				/* velocity of j's contact point relative to i's */
				vcx = v[3 * j] - vix - rj * (wjy * nz - wjz * ny) -
				      ri * (wiy * nz - wiz * ny);
				vcy = v[3 * j + 1] - viy - rj * (wjz * nx - wjx * nz) -
				      ri * (wiz * nx - wix * nz);
				vcz = v[3 * j + 2] - viz - rj * (wjx * ny - wjy * nx) -
				      ri * (wix * ny - wiy * nx);
			}
			vn = vcx * nx + vcy * ny + vcz * nz;
			vcx -= vn * nx, vcy -= vn * ny, vcz -= vn * nz;
			/* the spring in the current tangent plane, incremented, capped */
			ft0 = ft[0], ft1 = ft[1], ft2 = ft[2];
			fdot = ft0 * nx + ft1 * ny + ft2 * nz;
			ft0 -= fdot * nx + ks * vcx * dt;
			ft1 -= fdot * ny + ks * vcy * dt;
			ft2 -= fdot * nz + ks * vcz * dt;
			ftm = ft0 * ft0 + ft1 * ft1 + ft2 * ft2;
			lim = mu * fn;
			if (ftm > lim * lim) {
				double sc = lim / sqrt(ftm);
				ft0 *= sc, ft1 *= sc, ft2 *= sc;
			}
			ft[0] = ft0, ft[1] = ft1, ft[2] = ft2;
			/* force on j; -F on i */
			Fx = fn * nx + ft0, Fy = fn * ny + ft1, Fz = fn * nz + ft2;
			csum += fn;
			nc++;
			fix -= Fx, fiy -= Fy, fiz -= Fz;
			/* torques: i at +ri n with -ft, j at -rj n with +ft */
			tx = ny * ft2 - nz * ft1;
			ty = nz * ft0 - nx * ft2;
			tz = nx * ft1 - ny * ft0;
			tix -= ri * tx;
			tiy -= ri * ty;
			tiz -= ri * tz;
			if (ghost && j >= gsplit) {
				fj = ghost + 6 * (j - gsplit);
				tj = fj + 3;
			} else {
				fj = f + 3 * j;
				tj = tq + 3 * j;
			}
			fj[0] += Fx, fj[1] += Fy, fj[2] += Fz;
			tj[0] -= rj * tx;
			tj[1] -= rj * ty;
			tj[2] -= rj * tz;
		}
		f[3 * i] += fix, f[3 * i + 1] += fiy, f[3 * i + 2] += fiz;
		tq[3 * i] += tix, tq[3 * i + 1] += tiy, tq[3 * i + 2] += tiz;
	}
	*con = csum;
	*ncon = nc;
}

/* Whether a particle presses on a wall (the test wall_forces makes, wall by wall). */
static int wall_touch(const struct tw_dem *d, const double *xi, double ri)
{
	int touch = 0;

	for (int k = 0; k < 6; k++) {
		int ax = k >> 1;
		double pen = (k & 1) ? xi[ax] + ri - d->hi[ax] : d->lo[ax] - (xi[ax] - ri);

		touch |= d->wall_on[k] && pen > 0;
	}
	return touch;
}

/* A particle's contacts with the walls it is near; returns the walls it presses on (a bit
 * each), whose tangential springs may hold a force: the others' are zero, so that a particle
 * that touches no wall and held none need not come here (wall_touch). */
static unsigned char wall_forces(const struct tw_dem *d, int i, double *fi, double *ti,
				 const double *vi, const double *wi, const double *xi, double *wf)
{
	double ri = d->r[i];
	unsigned char held = 0;

	for (int k = 0; k < 6; k++) {
		int ax = k >> 1, hi = k & 1;
		double pen, kn, ks, *ft, nrm = hi ? -1.0 : 1.0, vt[3], fn, ftm, lim;

		if (!d->wall_on[k])
			continue;
		pen = hi ? xi[ax] + ri - d->hi[ax] : d->lo[ax] - (xi[ax] - ri);
		ft = d->wall_ft + 18 * i + 3 * k;
		if (pen <= 0) {
			ft[0] = ft[1] = ft[2] = 0;
			continue;
		}
		held |= (unsigned char)(1u << k);
		tw_dem_contact_k(d, ri, 0, &kn, &ks);
		fn = kn * pen;
		fi[ax] += nrm * fn;
		wf[k] += fn;
		/* contact point velocity: the point is at centre - nrm ri e_ax */
		{
			double rc[3] = {0, 0, 0}, wv[3];
			rc[ax] = -nrm * ri;
			wv[0] = wi[1] * rc[2] - wi[2] * rc[1];
			wv[1] = wi[2] * rc[0] - wi[0] * rc[2];
			wv[2] = wi[0] * rc[1] - wi[1] * rc[0];
			for (int c = 0; c < 3; c++)
				vt[c] = vi[c] + wv[c];
			vt[ax] = 0;
			ft[ax] = 0;
			for (int c = 0; c < 3; c++)
				ft[c] -= ks * vt[c] * d->dt;
			ftm = ft[0] * ft[0] + ft[1] * ft[1] + ft[2] * ft[2];
			lim = d->mu_wall * fn;
			if (ftm > lim * lim) {
				double s = lim / sqrt(ftm);
				ft[0] *= s, ft[1] *= s, ft[2] *= s;
			}
			for (int c = 0; c < 3; c++)
				fi[c] += ft[c];
			ti[0] += rc[1] * ft[2] - rc[2] * ft[1];
			ti[1] += rc[2] * ft[0] - rc[0] * ft[2];
			ti[2] += rc[0] * ft[1] - rc[1] * ft[0];
		}
	}
	return held;
}

/* sgn(v) as -1, 0, 1 without a branch */
static inline double sgn(double v)
{
	return (double)((v > 0) - (v < 0));
}

/* Walls, gravity, damping and the update of particles [i0, i1). */
static void integrate(struct tw_dem *d, int i0, int i1, double *unb, double *wf)
{
	double *restrict f = d->f, *restrict tq = d->tq, *restrict v = d->v, *restrict w = d->w;
	double *restrict x = d->x;
	const double *restrict m = d->m, *restrict minv = d->minv, *restrict Iinv = d->Iinv;
	const unsigned char *restrict near = d->near_wall;
	unsigned char *restrict whist = d->wall_hist;
	const double *restrict r = d->r;
	const double dt = d->dt, a = d->damp, g = d->g;
	double usum = 0;

	for (int i = i0; i < i1; i++) {
		double *fi = f + 3 * i, *ti = tq + 3 * i, *vi = v + 3 * i, *wi = w + 3 * i;
		double *xi = x + 3 * i;
		const double mi = minv[i], Ii = Iinv[i];

		fi[2] -= m[i] * g;
		if (near[i] && (whist[i] || wall_touch(d, xi, r[i])))
			whist[i] = wall_forces(d, i, fi, ti, vi, wi, xi, wf);
		usum += fabs(fi[0]) + fabs(fi[1]) + fabs(fi[2]);
		for (int c = 0; c < 3; c++) {
			double F = fi[c], T = ti[c];
			F -= a * fabs(F) * sgn(vi[c]);
			T -= a * fabs(T) * sgn(wi[c]);
			vi[c] += F * mi * dt;
			wi[c] += T * Ii * dt;
			xi[c] += vi[c] * dt;
		}
	}
	*unb = usum;
}

static void *pool_main(void *arg)
{
	struct pool *p = arg;

	for (;;) {
		struct tw_dem *d;
		double wf[6] = {0};

		pthread_barrier_wait(&p->start);
		if (p->quit)
			break;
		d = p->d;
		/* each range's forces are written by its own thread only (range 0's on range 1 go
		 * to the ghost buffer): no barrier between zeroing and the pairs */
		memset(d->f + 3 * p->split, 0, (size_t)(d->n - p->split) * 3 * sizeof(double));
		memset(d->tq + 3 * p->split, 0, (size_t)(d->n - p->split) * 3 * sizeof(double));
		pair_forces(d, p->split, d->n, d->n, NULL, &p->con[1], &p->ncon[1]);
		pthread_barrier_wait(&p->done); /* forces of both ranges in */
		for (int i = p->split; i < d->n; i++)
			for (int c = 0; c < 6; c++)
				(c < 3 ? d->f : d->tq)[3 * i + c % 3] +=
				    p->ghost[6 * (i - p->split) + c];
		integrate(d, p->split, d->n, &p->unb[1], wf);
		for (int k = 0; k < 6; k++)
			d->wall_force[k] += 0;	  /* walls of range 1 are summed below */
		memcpy(p->ghost, wf, sizeof(wf)); /* reuse: wall forces of range 1 */
		pthread_barrier_wait(&p->done);
	}
	return NULL;
}

static int pool_start(struct tw_dem *d)
{
	struct pool *p = calloc(1, sizeof(*p));

	if (!p)
		return -ENOMEM;
	p->d = d;
	p->split = -1;
	pthread_barrier_init(&p->start, NULL, 2);
	pthread_barrier_init(&p->done, NULL, 2);
	d->pool = p;
	if (pthread_create(&p->th, NULL, pool_main, p) != 0) {
		pthread_barrier_destroy(&p->start);
		pthread_barrier_destroy(&p->done);
		free(p);
		d->pool = NULL;
		return -EAGAIN;
	}
	p->running = 1;
	return 0;
}

static void pool_stop(struct tw_dem *d)
{
	struct pool *p = d->pool;

	if (!p)
		return;
	if (p->running) {
		p->quit = 1;
		pthread_barrier_wait(&p->start);
		pthread_join(p->th, NULL);
	}
	pthread_barrier_destroy(&p->start);
	pthread_barrier_destroy(&p->done);
	free(p->ghost);
	free(p);
	d->pool = NULL;
}

double tw_dem_step(struct tw_dem *d)
{
	double unb = 0, con = 0, wf[6] = {0};
	int ncon = 0;
	struct pool *p;

	if (!d->nb_j || need_rebuild(d))
		if (tw_dem_neighbours(d) < 0)
			return NAN;
	if (d->nthreads > 1 && !d->pool && d->n > 2000) {
		if (pool_start(d) == 0)
			tw_dem_neighbours(d); /* computes the split */
	}
	p = d->pool;
	if (p && p->split > 0 && p->split < d->n) {
		int s = p->split;

		pthread_barrier_wait(&p->start);
		memset(d->f, 0, (size_t)s * 3 * sizeof(double));
		memset(d->tq, 0, (size_t)s * 3 * sizeof(double));
		memset(p->ghost, 0, (size_t)(d->n - s) * 6 * sizeof(double));
		pair_forces(d, 0, s, s, p->ghost, &p->con[0], &p->ncon[0]);
		pthread_barrier_wait(&p->done);
		integrate(d, 0, s, &p->unb[0], wf);
		pthread_barrier_wait(&p->done);
		for (int k = 0; k < 6; k++)
			wf[k] += p->ghost[k];
		unb = p->unb[0] + p->unb[1];
		con = p->con[0] + p->con[1];
		ncon = p->ncon[0] + p->ncon[1];
	} else {
		memset(d->f, 0, (size_t)d->n * 3 * sizeof(double));
		memset(d->tq, 0, (size_t)d->n * 3 * sizeof(double));
		pair_forces(d, 0, d->n, d->n, NULL, &con, &ncon);
		integrate(d, 0, d->n, &unb, wf);
	}
	memcpy(d->wall_force, wf, sizeof(wf));
	d->steps++;
	d->ncontacts = ncon;
	d->mean_unbal = unb / (3.0 * d->n);
	d->mean_contact = ncon ? con / ncon : 0;
	return d->mean_contact > 0 ? d->mean_unbal / d->mean_contact : (unb > 0 ? 1.0 : 0.0);
}

double tw_dem_kinetic(const struct tw_dem *d)
{
	double e = 0;

	for (int i = 0; i < d->n; i++) {
		double mi = 1.0 / d->minv[i], Ii = 1.0 / d->Iinv[i];
		for (int c = 0; c < 3; c++)
			e += 0.5 * mi * d->v[3 * i + c] * d->v[3 * i + c] +
			     0.5 * Ii * d->w[3 * i + c] * d->w[3 * i + c];
	}
	return e;
}

long tw_dem_cycle(struct tw_dem *d, double tol, long min_cycles, long max_cycles)
{
	long k;

	for (k = 0; k < max_cycles; k++) {
		double ratio = tw_dem_step(d);

		if (!isfinite(ratio))
			return -1;
		if (k + 1 >= min_cycles && ratio < tol)
			return k + 1;
	}
	return k;
}
