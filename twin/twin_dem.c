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
 * when a particle has moved half the skin; at each build the particles are renumbered in the
 * order of the grid's cells (renumber_particles), so that neighbours are near in memory and a
 * bed gives the same bits whatever order it came in. A step goes through the particles in
 * blocks: a block's pairs (a vectorised loop, each pair on its own, into a per-pair record),
 * then its particles, each of which sums its pairs' records in a fixed order (that of a loop
 * over the rows), so that the figures do not depend on the number of threads and no force is
 * written twice. Two threads part the particles where their work is even (a cost model), the second
 * a worker that lives as long as the model; the first moves the band of the second's
 * particles that its own pairs reach, once both threads' pairs of those are in, so that
 * neither waits for the other at the end of a step but for the imbalance. They hand work over
 * through counters they spin on a while before sleeping (a futex); the list's rows are
 * collected by both threads too.
 */
#include "twin_internal.h"

#include <sched.h>
#include <sys/resource.h>
#ifdef __linux__
#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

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

#define TW_BLK 256 /* particles whose diagnostics are summed together (fixed: thread-proof) */

struct pool;
struct rows;
static void pool_stop(struct tw_dem *d);
static void pool_run_rows(struct pool *p, struct rows *rw);
static void pool_wait_done(struct pool *p);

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
	free(d->nb_i);
	free(d->nb_out);
	free(d->nb_fix);
	free(d->in_start);
	free(d->in_k);
	free(d->blk);
	free(d->wall_k);
	free(d->wall_fn);
	free(d->xlist);
	free(d->wall_ft);
	free(d->wall_kn);
	free(d->id);
	free(d->slot);
	memset(d, 0, sizeof(*d));
}

int tw_dem_alloc(struct tw_dem *d, int n, int nthreads)
{
	size_t N = (size_t)n;

	memset(d, 0, sizeof(*d));
	d->n = n;
	d->x = calloc(3 * N + 4, sizeof(double)); /* + 4: read as rows of four */
	d->v = calloc(3 * N + 4, sizeof(double)); /* + 4: read as rows of four */
	d->f = calloc(3 * N, sizeof(double));
	d->w = calloc(3 * N + 4, sizeof(double)); /* + 4: read as rows of four */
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
	d->blk = calloc(4 * (N / 256 + 1), sizeof(double));
	d->wall_k = malloc(6 * N * sizeof(int) + 8);
	d->wall_fn = malloc(6 * N * sizeof(double) + 8);
	d->wall_kn = malloc(2 * N * sizeof(double) + 8);
	d->id = malloc(N * sizeof(int) + 8);
	d->slot = malloc(N * sizeof(int) + 8);
	d->nthreads = nthreads < 1 ? 1 : nthreads > 2 ? 2 : nthreads;
	d->kn_ks = 1.4;
	d->damp = 0.7;
	if (!d->x || !d->v || !d->f || !d->w || !d->tq || !d->r || !d->m || !d->minv || !d->Iinv ||
	    !d->nb_start || !d->xlist || !d->wall_ft || !d->near_wall || !d->wall_hist || !d->blk ||
	    !d->wall_k || !d->wall_fn || !d->wall_kn || !d->id || !d->slot) {
		tw_dem_free(d);
		return tc_err(-ENOMEM, "twin: out of memory for %d particles", n);
	}
	for (int i = 0; i < n; i++)
		d->id[i] = d->slot[i] = i;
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

/*
 * Where the two threads part a step: the caller takes the rows and particles [0, split), the
 * worker the rest, but for the band [split, band_end) of the worker's particles that the
 * caller's rows reach, which the caller moves once both parts' pairs are in. The split evens
 * the two parts' work by a cost model (relative costs measured with perf on the bench's
 * packing: a pair's contact, a particle's sum and update, the wall contacts of one that held
 * some at the list's build), each thread's scaled by how long its part took per unit of cost
 * since the last split (update_split_bias); it moves no figure, only which thread computes it.
 */
#define TW_COST_PAIR	 1.0
#define TW_COST_PARTICLE 2.9
#define TW_COST_WALL	 4.1

/* The measured ratio of the two parts' times per unit of cost since the last split (the
 * band the first thread moves costs it more than the model says: those particles' pairs from
 * the second's rows are in the other core's cache), folded into the bias the next split
 * takes, half old, half new, within [0.7, 1.4]. A few steps (or none) leave it as it was. */
static void update_split_bias(struct tw_dem *d)
{
	double b = d->split_bias > 0 ? d->split_bias : 1.0, m;

	if (d->part_steps >= 20 && d->part_cost[0] > 0 && d->part_cost[1] > 0 &&
	    d->part_time[0] > 0 && d->part_time[1] > 0) {
		m = (d->part_time[0] / d->part_cost[0]) / (d->part_time[1] / d->part_cost[1]);
		b = 0.5 * b + 0.5 * m;
		b = b < 0.7 ? 0.7 : b > 1.4 ? 1.4 : b;
	}
	d->split_bias = b;
	d->part_time[0] = d->part_time[1] = 0;
	d->part_steps = 0;
}

static void choose_split(struct tw_dem *d)
{
	const int n = d->n, nb = (n + TW_BLK - 1) / TW_BLK;
	double *P = malloc(2 * ((size_t)nb + 1) * sizeof(double)), *Q = P ? P + nb + 1 : NULL;
	double best = INFINITY, bias;
	int reach = 0;

	update_split_bias(d);
	bias = d->split_bias;
	d->split = d->band_end = n;
	d->part_cost[0] = d->part_cost[1] = 0;
	if (!P || nb < 2) {
		free(P);
		return;
	}
	P[0] = Q[0] = 0;
	for (int b = 0; b < nb; b++) {
		const int i0 = b * TW_BLK, i1 = i0 + TW_BLK < n ? i0 + TW_BLK : n;
		double q = 0;

		for (int i = i0; i < i1; i++)
			q += TW_COST_PARTICLE + TW_COST_WALL * (d->wall_hist[i] != 0);
		P[b + 1] = P[b] + TW_COST_PAIR * (d->nb_start[i1] - d->nb_start[i0]);
		Q[b + 1] = Q[b] + q;
	}
	for (int sb = 1; sb < nb; sb++) {
		double first, second;
		int eb;

		/* the rows of block sb - 1 (each row's j increase: its last is its farthest) */
		for (int i = (sb - 1) * TW_BLK; i < sb * TW_BLK; i++)
			if (d->nb_start[i + 1] > d->nb_start[i] &&
			    d->nb_j[d->nb_start[i + 1] - 1] + 1 > reach)
				reach = d->nb_j[d->nb_start[i + 1] - 1] + 1;
		eb = reach > sb * TW_BLK ? (reach + TW_BLK - 1) / TW_BLK : sb;
		first = P[sb] + Q[eb];
		second = P[nb] - P[sb] + Q[nb] - Q[eb];
		if ((bias * first > second ? bias * first : second) < best) {
			best = bias * first > second ? bias * first : second;
			d->split = sb * TW_BLK;
			d->band_end = eb * TW_BLK < n ? eb * TW_BLK : n;
			d->part_cost[0] = first, d->part_cost[1] = second;
		}
	}
	free(P);
}

/* The list's row of each pair (nb_i), its transpose (in_start, in_k: the pairs in which each
 * particle is j, by i) and room for each pair's contact (nb_out, a cache line each). */
static int index_pairs(struct tw_dem *d)
{
	int n = d->n, m = d->nb_n, *cur = malloc((size_t)n * sizeof(int) + 8);
	size_t out_bytes = ((size_t)m * 8 * sizeof(double) + 63) / 64 * 64 + 64;
	int *pi = malloc((size_t)m * sizeof(int) + 8), *ik = malloc((size_t)m * sizeof(int) + 8);
	int *is = calloc((size_t)n + 1, sizeof(int));
	double *out = aligned_alloc(64, out_bytes);

	if (!cur || !pi || !ik || !is || !out) {
		free(cur), free(pi), free(ik), free(is), free(out);
		return tc_err(-ENOMEM, "twin: out of memory for the neighbour list");
	}
	for (int i = 0; i < n; i++)
		for (int k = d->nb_start[i]; k < d->nb_start[i + 1]; k++) {
			pi[k] = i;
			is[d->nb_j[k] + 1]++;
		}
	for (int i = 0; i < n; i++) {
		is[i + 1] += is[i];
		cur[i] = is[i];
	}
	for (int k = 0; k < m; k++) /* by k: each particle's pairs come in the order of i */
		ik[cur[d->nb_j[k]]++] = k;
	free(cur);
	choose_split(d);
	free(d->nb_i), free(d->in_k), free(d->in_start), free(d->nb_out), free(d->nb_fix);
	d->nb_i = pi, d->in_k = ik, d->in_start = is, d->nb_out = out;
	d->nb_fix = NULL; /* made at the next step that needs it (tw_dem_step) */
	return 0;
}

/* ---- neighbour list ------------------------------------------------------------------------ */

/* The cell grid the list is made from: cells of 2 rmax + skin, x fastest; the particles
 * sorted by cell (each cell's in increasing index: idx from start[cell]), with their
 * positions and radii in that order (p: x, y, z, r), so that a row's candidates are read
 * from three runs of memory per layer of cells (the three cells along x are contiguous). */
struct cells {
	int nc[3];
	double lo[3], cs;
	int *start, *idx;
	double *p;
};

/* A range of the list's rows being made (one thread's): its pairs in nj (by row, then j), the
 * offset of each row's first pair in ns (relative to nj). */
struct rows {
	const struct cells *c;
	int i0, i1;
	int *ns, *nj, m, cap;
	int rc;
};

static void cell_of(const struct cells *c, const double *xi, int *ci)
{
	for (int k = 0; k < 3; k++) {
		ci[k] = (int)((xi[k] - c->lo[k]) / c->cs);
		if (ci[k] >= c->nc[k])
			ci[k] = c->nc[k] - 1;
	}
}

/* The rows [i0, i1): for each i, the j > i closer than r_i + r_j + skin, in increasing j. The
 * candidates are appended without a branch (the test decides whether the next one overwrites
 * it), room for a whole layer's made first. */
static void collect_rows(const struct tw_dem *d, struct rows *rw)
{
	const struct cells *c = rw->c;
	const int nx = c->nc[0], ny = c->nc[1], nz = c->nc[2];
	const double skin = d->skin;
	int m = 0, cap = rw->cap, *nj = rw->nj;

	for (int i = rw->i0; i < rw->i1; i++) {
		int ci[3], first = m;
		const double *xi = d->x + 3 * i, ri = d->r[i];
		const double x0 = xi[0], x1 = xi[1], x2 = xi[2];

		rw->ns[i] = m;
		cell_of(c, xi, ci);
		for (int e = ci[2] - 1; e <= ci[2] + 1; e++)
			for (int b = ci[1] - 1; b <= ci[1] + 1; b++) {
				int a0 = ci[0] > 0 ? ci[0] - 1 : 0;
				int a1 = ci[0] + 1 < nx ? ci[0] + 1 : nx - 1, q0, q1;

				if (e < 0 || b < 0 || e >= nz || b >= ny)
					continue;
				q0 = c->start[a0 + nx * (b + ny * e)];
				q1 = c->start[a1 + 1 + nx * (b + ny * e)];
				if (m + (q1 - q0) > cap) {
					int grow =
					    cap * 2 > m + (q1 - q0) ? cap * 2 : m + (q1 - q0);
					int *t = realloc(nj, (size_t)grow * sizeof(int));
					if (!t) {
						rw->nj = nj, rw->m = m;
						rw->rc = -ENOMEM;
						return;
					}
					nj = t;
					cap = grow;
				}
				for (int q = q0; q < q1; q++) {
					const double *pj = c->p + 4 * (size_t)q;
					const double e0 = pj[0] - x0, e1 = pj[1] - x1,
						     e2 = pj[2] - x2;
					const double r2 = e0 * e0 + e1 * e1 + e2 * e2;
					const double cut = ri + pj[3] + skin;
					const int j = c->idx[q];

					nj[m] = j;
					m += (j > i) & !(r2 >= cut * cut);
				}
			}
		/* the cells' runs in increasing j each: sort the row (small insertion sort) */
		for (int a = first + 1; a < m; a++) {
			int v = nj[a], b = a - 1;
			while (b >= first && nj[b] > v) {
				nj[b + 1] = nj[b];
				b--;
			}
			nj[b + 1] = v;
		}
	}
	rw->nj = nj, rw->m = m, rw->cap = cap, rw->rc = 0;
}

static void rows_job(struct tw_dem *d, struct rows *rw)
{
	collect_rows(d, rw);
}

/* All the rows into ns, *nj (by both threads when there are two); returns the number of pairs
 * or a negative errno. */
static int collect_all_rows(struct tw_dem *d, const struct cells *c, int *ns, int **nj_out)
{
	int n = d->n, cap = d->nb_cap > 0 ? d->nb_cap : 8 * n + 16;
	int h = d->pool ? n / 2 : n, m;
	struct rows r0 = {c, 0, h, ns, NULL, 0, cap / 2 + 16, 0};
	struct rows r1 = {c, h, n, ns, NULL, 0, cap / 2 + 16, 0};
	struct pool *p = d->pool;

	r0.nj = malloc((size_t)r0.cap * sizeof(int));
	r1.nj = malloc((size_t)r1.cap * sizeof(int));
	if (!r0.nj || !r1.nj) {
		free(r0.nj), free(r1.nj);
		return -ENOMEM;
	}
	if (p && h < n) {
		pool_run_rows(p, &r1);
		collect_rows(d, &r0);
		pool_wait_done(p);
	} else {
		collect_rows(d, &r0);
	}
	if (r0.rc < 0 || r1.rc < 0) {
		free(r0.nj), free(r1.nj);
		return -ENOMEM;
	}
	m = r0.m + r1.m;
	if (m > r0.cap) {
		int *t = realloc(r0.nj, (size_t)m * sizeof(int) + 8);
		if (!t) {
			free(r0.nj), free(r1.nj);
			return -ENOMEM;
		}
		r0.nj = t;
	}
	memcpy(r0.nj + r0.m, r1.nj, (size_t)r1.m * sizeof(int));
	for (int i = h; i < n; i++)
		ns[i] += r0.m;
	ns[n] = m;
	free(r1.nj);
	d->nb_cap = m > cap ? m + m / 4 : cap;
	*nj_out = r0.nj;
	return m;
}

/* ---- particle order ------------------------------------------------------------------------ */

/*
 * At each list build the particles are renumbered in the order of the grid's cells (z slowest,
 * x fastest), and in a cell by x, then y, then z, as established DEM codes keep theirs: a row's
 * candidates are then near it in memory, and the rows the first thread's pairs reach among the
 * second's particles (the shared band) are one layer of cells instead of most of them. The
 * order is a function of the positions alone (two particles at one point aside), so that a bed
 * gives the same bits whatever order it was loaded in: from the first list build on, every
 * array is the same. Every per-particle array moves with its particle; the tangential springs
 * of the old list are renumbered with them (renumber_springs); id and slot keep each
 * particle's stable id.
 */

/* Whether a comes before b in a cell: by x, then y, then z. */
static int comes_before(const double *a, const double *b)
{
	return a[0] < b[0] || (a[0] == b[0] && (a[1] < b[1] || (a[1] == b[1] && a[2] < b[2])));
}

/* Each cell's run idx[start[k] .. start[k + 1]) put in comes_before's order (an insertion
 * sort: a cell holds a few particles). */
static void order_in_cells(const int *start, int ncell, const double *x, int *idx)
{
	for (int k = 0; k < ncell; k++)
		for (int a = start[k] + 1; a < start[k + 1]; a++) {
			int v = idx[a], b = a - 1;

			while (b >= start[k] &&
			       comes_before(x + 3 * (size_t)v, x + 3 * (size_t)idx[b])) {
				idx[b + 1] = idx[b];
				b--;
			}
			idx[b + 1] = v;
		}
}

/* The particles of a grid: start[k] .. start[k + 1] the cell k's places (start: ncell + 2
 * zeroed), idx[q] the particle at place q; cell (n) each one's cell. A counting sort. */
static void sort_into_cells(const int nc[3], const double lo[3], double cs, const double *x, int n,
			    int *cell, int *start, int *idx)
{
	const int ncell = nc[0] * nc[1] * nc[2];

	for (int i = 0; i < n; i++) {
		int ci[3];

		for (int k = 0; k < 3; k++) {
			ci[k] = (int)((x[3 * i + k] - lo[k]) / cs);
			ci[k] = ci[k] < 0 ? 0 : ci[k] >= nc[k] ? nc[k] - 1 : ci[k];
		}
		cell[i] = ci[0] + nc[0] * (ci[1] + nc[1] * ci[2]);
		start[cell[i] + 2]++;
	}
	for (int k = 0; k < ncell; k++)
		start[k + 2] += start[k + 1];
	for (int i = 0; i < n; i++)
		idx[start[cell[i] + 1]++] = i;
}

int tw_spatial_order(const double *x, const double *r, int n, int *perm)
{
	double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
	double rmax = 0, cs;
	int nc[3], *start, *cell;

	for (int i = 0; i < n; i++) {
		for (int k = 0; k < 3; k++) {
			lo[k] = x[3 * i + k] < lo[k] ? x[3 * i + k] : lo[k];
			hi[k] = x[3 * i + k] > hi[k] ? x[3 * i + k] : hi[k];
		}
		rmax = r[i] > rmax ? r[i] : rmax;
	}
	cs = rmax > 0 ? 2 * rmax : 1;
	for (int k = 0; k < 3; k++) {
		nc[k] = n > 0 ? (int)((hi[k] - lo[k]) / cs) + 1 : 1;
		nc[k] = nc[k] > 1000 ? 1000 : nc[k];
	}
	start = calloc((size_t)nc[0] * nc[1] * nc[2] + 2, sizeof(int));
	cell = malloc((size_t)n * sizeof(int) + 8);
	if (!start || !cell) {
		free(start), free(cell);
		return tc_err(-ENOMEM, "twin: out of memory for the particles' order");
	}
	sort_into_cells(nc, lo, cs, x, n, cell, start, perm);
	order_in_cells(start, nc[0] * nc[1] * nc[2], x, perm);
	free(start), free(cell);
	return 0;
}

/* Array a of `width` values per particle put in the order perm (a[q] := a[perm[q]]), through
 * buf (room for width n). */
static void gather(void *a, size_t width, const int *perm, int n, void *buf)
{
	unsigned char *src = a, *dst = buf;

	for (int q = 0; q < n; q++)
		memcpy(dst + width * (size_t)q, src + width * (size_t)perm[q], width);
	memcpy(a, buf, width * (size_t)n);
}

/*
 * The pairs' history of the list *start, *nj, *ft (m pairs, rows by the old numbering; TW_HCOLS
 * columns of m at *ft) in the new one (inv[o]: the new index of old particle o): each pair in
 * the row of its end with the smaller new index, the rows' pairs by j, as the list is made. A
 * pair whose ends change places keeps its spring and its rolling moment as those on its new j:
 * the old ones negated (exact); its bond as it was. The arrays are replaced; -ENOMEM leaves
 * them.
 */
static int renumber_springs(int n, const int *inv, int **start, int **nj, double **ft, int m)
{
	int *os = *start, *oj = *nj, *ns = calloc((size_t)n + 2, sizeof(int));
	int *rj = malloc((size_t)m * sizeof(int) + 8);
	double *of = *ft, *rf = malloc(TW_HCOLS * (size_t)m * sizeof(double) + 8);

	if (!ns || !rj || !rf) {
		free(ns), free(rj), free(rf);
		return -ENOMEM;
	}
	for (int o = 0; o < n; o++)
		for (int k = os[o]; k < os[o + 1]; k++) {
			int a = inv[o], b = inv[oj[k]];
			ns[(a < b ? a : b) + 2]++;
		}
	for (int i = 0; i < n; i++)
		ns[i + 2] += ns[i + 1];
	for (int o = 0; o < n; o++)
		for (int k = os[o]; k < os[o + 1]; k++) {
			int a = inv[o], b = inv[oj[k]], q = ns[(a < b ? a : b) + 1]++;

			rj[q] = a < b ? b : a;
			for (int c = 0; c < TW_HCOLS; c++) /* the bond (c = 6) has no direction */
				rf[(size_t)c * m + q] = a < b || c == 6 ? of[(size_t)c * m + k]
								       : -of[(size_t)c * m + k];
		}
	/* ns[i] .. ns[i + 1]: row i; each row by j (a few pairs: an insertion sort) */
	for (int i = 0; i < n; i++)
		for (int a = ns[i] + 1; a < ns[i + 1]; a++) {
			int v = rj[a], b = a - 1;
			double h[TW_HCOLS];

			for (int c = 0; c < TW_HCOLS; c++)
				h[c] = rf[(size_t)c * m + a];
			while (b >= ns[i] && rj[b] > v) {
				rj[b + 1] = rj[b];
				for (int c = 0; c < TW_HCOLS; c++)
					rf[(size_t)c * m + b + 1] = rf[(size_t)c * m + b];
				b--;
			}
			rj[b + 1] = v;
			for (int c = 0; c < TW_HCOLS; c++)
				rf[(size_t)c * m + b + 1] = h[c];
		}
	free(os), free(oj), free(of);
	*start = ns, *nj = rj, *ft = rf;
	return 0;
}

/*
 * Renumbers the particles in the order perm (perm[q]: the particle to be at q), unless it is
 * the order they are in: every per-particle array, the ids, and the springs of the list last
 * made (*start, *nj, *ft, m pairs: renumbered in place). Returns 1 if it renumbered, 0 if not,
 * -ENOMEM.
 */
static int renumber_particles(struct tw_dem *d, const int *perm, int **start, int **nj, double **ft,
			      int m)
{
	const int n = d->n;
	int moved = 0, *inv;
	void *buf;

	for (int q = 0; q < n; q++)
		moved += perm[q] != q;
	if (!moved)
		return 0;
	buf = malloc(18 * (size_t)n * sizeof(double) + 8);
	inv = malloc((size_t)n * sizeof(int) + 8);
	if (!buf || !inv) {
		free(buf), free(inv);
		return -ENOMEM;
	}
	for (int q = 0; q < n; q++)
		inv[perm[q]] = q;
	if (*start && *nj && *ft && m > 0 && renumber_springs(n, inv, start, nj, ft, m) < 0) {
		free(buf), free(inv);
		return -ENOMEM;
	}
	gather(d->x, 3 * sizeof(double), perm, n, buf);
	gather(d->v, 3 * sizeof(double), perm, n, buf);
	gather(d->f, 3 * sizeof(double), perm, n, buf);
	gather(d->w, 3 * sizeof(double), perm, n, buf);
	gather(d->tq, 3 * sizeof(double), perm, n, buf);
	gather(d->r, sizeof(double), perm, n, buf);
	gather(d->m, sizeof(double), perm, n, buf);
	gather(d->minv, sizeof(double), perm, n, buf);
	gather(d->Iinv, sizeof(double), perm, n, buf);
	gather(d->wall_ft, 18 * sizeof(double), perm, n, buf);
	gather(d->wall_kn, 2 * sizeof(double), perm, n, buf);
	gather(d->xlist, 3 * sizeof(double), perm, n, buf);
	gather(d->wall_hist, 1, perm, n, buf);
	gather(d->near_wall, 1, perm, n, buf);
	gather(d->id, sizeof(int), perm, n, buf);
	for (int i = 0; i < n; i++)
		d->slot[d->id[i]] = i;
	d->reorders++;
	d->reordered += moved;
	free(buf), free(inv);
	return 1;
}

void tw_dem_by_id(const struct tw_dem *d, const double *a, int width, double *out)
{
	for (int e = 0; e < d->n; e++)
		memcpy(out + (size_t)width * e, a + (size_t)width * d->slot[e],
		       (size_t)width * sizeof(double));
}

int tw_dem_neighbours(struct tw_dem *d)
{
	int n = d->n, ncell;
	double hi[3] = {-INFINITY, -INFINITY, -INFINITY}, rmax = 0;
	int *old_start = d->nb_start, *old_j = d->nb_j, old_n = d->nb_n;
	double *old_ft = d->nb_ft;
	int *ns = NULL, *nj = NULL, *cell, m;
	double *nft = NULL;
	struct cells c = {.lo = {INFINITY, INFINITY, INFINITY}};

	for (int i = 0; i < n; i++) {
		for (int k = 0; k < 3; k++) {
			if (d->x[3 * i + k] < c.lo[k])
				c.lo[k] = d->x[3 * i + k];
			if (d->x[3 * i + k] > hi[k])
				hi[k] = d->x[3 * i + k];
		}
		if (d->r[i] > rmax)
			rmax = d->r[i];
	}
	d->rmax = rmax;
	if (d->skin <= 0)
		d->skin = 0.1 * rmax;
	c.cs = 2 * rmax + d->skin;
	for (int k = 0; k < 3; k++) {
		c.nc[k] = (int)((hi[k] - c.lo[k]) / c.cs) + 1;
		if (c.nc[k] > 1000)
			c.nc[k] = 1000;
	}
	ncell = c.nc[0] * c.nc[1] * c.nc[2];
	c.start = calloc((size_t)ncell + 2, sizeof(int));
	c.idx = malloc((size_t)n * sizeof(int) + 8);
	c.p = malloc(4 * (size_t)n * sizeof(double) + 8);
	cell = malloc((size_t)n * sizeof(int) + 8);
	ns = calloc((size_t)n + 1, sizeof(int));
	if (!c.start || !c.idx || !c.p || !cell || !ns) {
		free(c.start), free(c.idx), free(c.p), free(cell), free(ns);
		return tc_err(-ENOMEM, "twin: out of memory for the neighbour list");
	}
	/* a counting sort by cell; then, unless the order as loaded is kept, the particles are
	 * renumbered in that order (each cell's by position), else each cell's in increasing
	 * index */
	sort_into_cells(c.nc, c.lo, c.cs, d->x, n, cell, c.start, c.idx);
	free(cell);
	if (!d->keep_order) {
		order_in_cells(c.start, ncell, d->x, c.idx);
		if (renumber_particles(d, c.idx, &old_start, &old_j, &old_ft, old_n) < 0) {
			free(c.start), free(c.idx), free(c.p), free(ns);
			return tc_err(-ENOMEM, "twin: out of memory for the particles' order");
		}
		d->nb_start = old_start, d->nb_j = old_j, d->nb_ft = old_ft;
		for (int q = 0; q < n; q++)
			c.idx[q] = q;
	}
	for (int q = 0; q < n; q++) {
		memcpy(c.p + 4 * (size_t)q, d->x + 3 * (size_t)c.idx[q], 3 * sizeof(double));
		c.p[4 * (size_t)q + 3] = d->r[c.idx[q]];
	}
	m = collect_all_rows(d, &c, ns, &nj);
	free(c.start);
	free(c.idx);
	free(c.p);
	if (m >= 0)
		nft = calloc((size_t)m * TW_HCOLS + TW_HCOLS, sizeof(double));
	if (m < 0 || !nft) {
		free(ns), free(m >= 0 ? nj : NULL);
		return tc_err(-ENOMEM, "twin: out of memory for the neighbour list");
	}
	/* carry the history (spring, rolling moment, bond) of pairs that stay listed */
	if (old_start && old_j && old_ft && old_n > 0) {
		for (int i = 0; i < n; i++) {
			int a = old_start[i], ae = old_start[i + 1], b = ns[i], be = ns[i + 1];
			while (a < ae && b < be) {
				if (old_j[a] == nj[b]) {
					for (int c = 0; c < TW_HCOLS; c++)
						nft[(size_t)c * m + b] =
						    old_ft[(size_t)c * old_n + a];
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
	d->nb_kn = malloc(2 * (size_t)m * sizeof(double) + 8); /* kn, then R̄ (the richer law) */
	if (!d->nb_kn) {
		free(ns), free(nj), free(nft);
		d->nb_start = NULL, d->nb_j = NULL, d->nb_ft = NULL;
		return tc_err(-ENOMEM, "twin: out of memory for the neighbour list");
	}
	for (int i = 0; i < n; i++)
		for (int k = ns[i]; k < ns[i + 1]; k++) {
			double ks;
			tw_dem_contact_k(d, d->r[i], d->r[nj[k]], &d->nb_kn[k], &ks);
			d->nb_kn[(size_t)m + k] = d->r[i] * d->r[nj[k]] / (d->r[i] + d->r[nj[k]]);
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
		tw_dem_contact_k(d, d->r[i], 0, &d->wall_kn[2 * i], &d->wall_kn[2 * i + 1]);
	}
	d->nb_start = ns;
	d->nb_j = nj;
	d->nb_ft = nft;
	d->nb_n = m;
	memcpy(d->xlist, d->x, (size_t)n * 3 * sizeof(double));
	d->moved = 0;
	d->rebuilds++;
	return index_pairs(d);
}

/* ---- forces and integration ------------------------------------------------------------------ */

/*
 * A step has two phases. The pair phase computes each listed pair's contact on its own (the
 * force on j, the tangent-plane cross product that gives both torques, its normal force) into
 * nb_out, and updates the pair's tangential spring: pairs are independent, so that any range
 * of them can go to a thread and the loop is vectorised (no branch: a pair out of contact
 * yields zeros). The particle phase sums each particle's contacts in the order the pairs are
 * listed (first the pairs where it is j, by i, then its own row, as one loop over the rows
 * did), adds gravity and the walls, damps and moves it. Every particle is summed by one
 * thread in one order, so that the figures are the same bit for bit on one thread and two.
 */

/* The pairs [k0, k1): the contact law term by term. */
static inline __attribute__((always_inline)) void
pair_loop(int k0, int k1, const int *restrict pi, const int *restrict pj, const double *restrict x,
	  const double *restrict v, const double *restrict w, const double *restrict r,
	  const double *restrict knl, double *restrict fta, double *restrict ftb,
	  double *restrict ftc, double *restrict out, double dt, double kr, double mu)
{
	for (int k = k0; k < k1; k++) {
		const int i = pi[k], j = pj[k];
		const double ri = r[i], rj = r[j], rs = ri + rj;
		const double dx = x[3 * j] - x[3 * i], dy = x[3 * j + 1] - x[3 * i + 1],
			     dz = x[3 * j + 2] - x[3 * i + 2];
		const double d2 = dx * dx + dy * dy + dz * dz;
		const int on = !(d2 >= rs * rs);
		const double inv = 1.0 / sqrt(d2), dist = d2 * inv;
		const double nx = dx * inv, ny = dy * inv, nz = dz * inv;
		const double kn = knl[k], ks = kn * kr, fn = kn * (rs - dist);
		const double wix = w[3 * i], wiy = w[3 * i + 1], wiz = w[3 * i + 2];
		const double wjx = w[3 * j], wjy = w[3 * j + 1], wjz = w[3 * j + 2];
		double vcx, vcy, vcz, vn, ft0, ft1, ft2, fdot, ftm, lim, sc, slip, fo;

		/* velocity of j's contact point relative to i's, its tangential part */
		vcx = v[3 * j] - v[3 * i] - rj * (wjy * nz - wjz * ny) - ri * (wiy * nz - wiz * ny);
		vcy = v[3 * j + 1] - v[3 * i + 1] - rj * (wjz * nx - wjx * nz) -
		      ri * (wiz * nx - wix * nz);
		vcz = v[3 * j + 2] - v[3 * i + 2] - rj * (wjx * ny - wjy * nx) -
		      ri * (wix * ny - wiy * nx);
		vn = vcx * nx + vcy * ny + vcz * nz;
		vcx -= vn * nx, vcy -= vn * ny, vcz -= vn * nz;
		/* the spring in the current tangent plane, incremented, capped (the scale is
		 * computed always and used when it slips: a select, not a branch) */
		ft0 = fta[k], ft1 = ftb[k], ft2 = ftc[k];
		fdot = ft0 * nx + ft1 * ny + ft2 * nz;
		ft0 -= fdot * nx + ks * vcx * dt;
		ft1 -= fdot * ny + ks * vcy * dt;
		ft2 -= fdot * nz + ks * vcz * dt;
		ftm = ft0 * ft0 + ft1 * ft1 + ft2 * ft2;
		lim = mu * fn;
		slip = lim / sqrt(ftm);
		sc = ftm > lim * lim ? slip : 1.0;
		ft0 = on ? ft0 * sc : 0.0;
		ft1 = on ? ft1 * sc : 0.0;
		ft2 = on ? ft2 * sc : 0.0;
		fo = on ? fn : 0.0;
		fta[k] = ft0, ftb[k] = ft1, ftc[k] = ft2;
		/* force on j (-F on i); n × ft, which gives the torques -ri n × ft on i and
		 * -rj n × ft on j */
		out[8 * k] = fo * nx + ft0;
		out[8 * k + 1] = fo * ny + ft1;
		out[8 * k + 2] = fo * nz + ft2;
		out[8 * k + 3] = ny * ft2 - nz * ft1;
		out[8 * k + 4] = nz * ft0 - nx * ft2;
		out[8 * k + 5] = nx * ft1 - ny * ft0;
		out[8 * k + 6] = fo;
		out[8 * k + 7] = on ? 1.0 : 0.0;
	}
}

/* The same loop for any x86-64 and for AVX2, vectorised (the Makefile compiles this file at
 * -O3 with -fno-math-errno): the same arithmetic lane by lane, without fused multiply-adds, so
 * that both give the same bits; tw_dem_step picks one by the CPU. */

static void pairs_any(struct tw_dem *d, int k0, int k1)
{
	pair_loop(k0, k1, d->nb_i, d->nb_j, d->x, d->v, d->w, d->r, d->nb_kn, d->nb_ft,
		  d->nb_ft + d->nb_n, d->nb_ft + 2 * (size_t)d->nb_n, d->nb_out, d->dt,
		  1.0 / d->kn_ks, d->mu);
}

/*
 * The richer law, pair by pair, as pair_loop with two more terms (struct tw_dem: roll_mu,
 * bond_sn, bond_ss), on the pair history's columns (nb_ft: the spring fta-ftc, the rolling
 * moment mra-mrc, the bond bnd):
 *  - a linear contact bond (bnd): while intact the pair is in contact at any distance
 *    (fn = kn (r1 + r2 - d), negative in tension) and does not slide (the spring is not
 *    capped); it breaks for good at the step where the tension -fn exceeds bond_sn π r̄² or
 *    the spring's trial force bond_ss π r̄², and that step's force is already the frictional
 *    contact's (none if apart, the spring capped at μ fn if pressed);
 *  - rolling resistance (PFC's rrlinear, mra-mrc): the moment on j, in the current contact
 *    plane, less kr = ks R̄² (R̄ = ri rj / (ri + rj), Rbl: at the list's build) times the
 *    increment of j's rotation relative to i's in that plane ((ωj − ωi) dt less its twist),
 *    capped at roll_mu R̄ max(fn, 0); j takes +M, i −M (the particle phase sums mra-mrc).
 * Two passes: the first, without a branch, takes every pair as if neither its spring nor its
 * moment were at its cap and marks those that are (fix); GCC vectorises it for each target
 * (pairs_rich_*). The second scales the few marked pairs' spring and moment to their caps and
 * writes their records again (rich_cap), as pairs_avx2 skips the division of a group where no
 * pair slips: in a packing at rest most are below their caps. Compiled without fused
 * multiply-adds, every path gives the same bits.
 */
static inline __attribute__((always_inline)) void
pair_loop_rich(int k0, int k1, const int *restrict pi, const int *restrict pj,
	       const double *restrict x, const double *restrict v, const double *restrict w,
	       const double *restrict r, const double *restrict knl, const double *restrict Rbl,
	       double *restrict fta, double *restrict ftb, double *restrict ftc,
	       double *restrict mra, double *restrict mrb, double *restrict mrc,
	       double *restrict bnd, double *restrict out, double *restrict fix, double dt,
	       double kr, double mu, double mur, double sn, double ss)
{
	for (int k = k0; k < k1; k++) {
		const int i = pi[k], j = pj[k];
		const double ri = r[i], rj = r[j], rs = ri + rj, rb = ri < rj ? ri : rj;
		const double dx = x[3 * j] - x[3 * i], dy = x[3 * j + 1] - x[3 * i + 1],
			     dz = x[3 * j + 2] - x[3 * i + 2];
		const double d2 = dx * dx + dy * dy + dz * dz;
		const int touch = !(d2 >= rs * rs), was = bnd[k] != 0.0;
		const double inv = 1.0 / sqrt(d2), dist = d2 * inv;
		const double nx = dx * inv, ny = dy * inv, nz = dz * inv;
		const double kn = knl[k], ks = kn * kr, fn = kn * (rs - dist);
		const double area = M_PI * rb * rb, tsn = sn * area, tss = ss * area;
		const double Rb = Rbl[k], krr = ks * Rb * Rb;
		const double wix = w[3 * i], wiy = w[3 * i + 1], wiz = w[3 * i + 2];
		const double wjx = w[3 * j], wjy = w[3 * j + 1], wjz = w[3 * j + 2];
		double vcx, vcy, vcz, vn, ft0, ft1, ft2, fdot, ftm, lim, fo;
		double tx, ty, tz, tn, m0, m1, m2, mdot, mm, mlim;
		int bond, on;

		vcx = v[3 * j] - v[3 * i] - rj * (wjy * nz - wjz * ny) - ri * (wiy * nz - wiz * ny);
		vcy = v[3 * j + 1] - v[3 * i + 1] - rj * (wjz * nx - wjx * nz) -
		      ri * (wiz * nx - wix * nz);
		vcz = v[3 * j + 2] - v[3 * i + 2] - rj * (wjx * ny - wjy * nx) -
		      ri * (wix * ny - wiy * nx);
		vn = vcx * nx + vcy * ny + vcz * nz;
		vcx -= vn * nx, vcy -= vn * ny, vcz -= vn * nz;
		ft0 = fta[k], ft1 = ftb[k], ft2 = ftc[k];
		fdot = ft0 * nx + ft1 * ny + ft2 * nz;
		ft0 -= fdot * nx + ks * vcx * dt;
		ft1 -= fdot * ny + ks * vcy * dt;
		ft2 -= fdot * nz + ks * vcz * dt;
		ftm = ft0 * ft0 + ft1 * ft1 + ft2 * ft2;
		/* the bond holds unless this step's tension or shear exceeds its strength */
		bond = was & !(-fn > tsn) & !(ftm > tss * tss);
		on = bond | touch;
		lim = mu * fn;
		ft0 = on ? ft0 : 0.0;
		ft1 = on ? ft1 : 0.0;
		ft2 = on ? ft2 : 0.0;
		fo = on ? fn : 0.0;
		fta[k] = ft0, ftb[k] = ft1, ftc[k] = ft2;
		bnd[k] = (double)bond; /* (bond ? 1.0 : 0.0 is not vectorised by GCC 12) */
		/* the rolling moment: j's rotation relative to i's this step, less its twist */
		tx = (wjx - wix) * dt, ty = (wjy - wiy) * dt, tz = (wjz - wiz) * dt;
		tn = tx * nx + ty * ny + tz * nz;
		tx -= tn * nx, ty -= tn * ny, tz -= tn * nz;
		m0 = mra[k], m1 = mrb[k], m2 = mrc[k];
		mdot = m0 * nx + m1 * ny + m2 * nz;
		m0 -= mdot * nx + krr * tx;
		m1 -= mdot * ny + krr * ty;
		m2 -= mdot * nz + krr * tz;
		mm = m0 * m0 + m1 * m1 + m2 * m2;
		mlim = mur * Rb * (fn > 0 ? fn : 0.0);
		m0 = on ? m0 : 0.0;
		m1 = on ? m1 : 0.0;
		m2 = on ? m2 : 0.0;
		mra[k] = m0, mrb[k] = m1, mrc[k] = m2;
		fix[k] = (double)(on & ((!bond & (ftm > lim * lim)) | (mm > mlim * mlim)));
		out[8 * k] = fo * nx + ft0;
		out[8 * k + 1] = fo * ny + ft1;
		out[8 * k + 2] = fo * nz + ft2;
		out[8 * k + 3] = ny * ft2 - nz * ft1;
		out[8 * k + 4] = nz * ft0 - nx * ft2;
		out[8 * k + 5] = nx * ft1 - ny * ft0;
		out[8 * k + 6] = fo;
		out[8 * k + 7] = on ? 1.0 : 0.0;
	}
}

/* The second pass on pair k: its spring (if it slides: unbonded, above μ fn) and its moment
 * (above μr R̄ fn) scaled to their caps, its record and moment written again; the normal, the
 * force and the caps as the first pass computed them, operation by operation. */
static void rich_cap(const struct tw_dem *d, int k, double *restrict h, size_t m,
		     double *restrict out)
{
	const int i = d->nb_i[k], j = d->nb_j[k];
	const double *x = d->x, ri = d->r[i], rj = d->r[j], rs = ri + rj;
	const double dx = x[3 * j] - x[3 * i], dy = x[3 * j + 1] - x[3 * i + 1],
		     dz = x[3 * j + 2] - x[3 * i + 2];
	const double d2 = dx * dx + dy * dy + dz * dz;
	const double inv = 1.0 / sqrt(d2), dist = d2 * inv;
	const double nx = dx * inv, ny = dy * inv, nz = dz * inv;
	const double fn = d->nb_kn[k] * (rs - dist), lim = d->mu * fn;
	const double mlim = d->roll_mu * d->nb_kn[m + k] * (fn > 0 ? fn : 0.0);
	double ft0 = h[k], ft1 = h[m + k], ft2 = h[2 * m + k];
	double m0 = h[3 * m + k], m1 = h[4 * m + k], m2 = h[5 * m + k];
	const double ftm = ft0 * ft0 + ft1 * ft1 + ft2 * ft2, mm = m0 * m0 + m1 * m1 + m2 * m2;

	if (h[6 * m + k] == 0.0 && ftm > lim * lim) {
		const double sc = lim / sqrt(ftm);

		ft0 *= sc, ft1 *= sc, ft2 *= sc;
		h[k] = ft0, h[m + k] = ft1, h[2 * m + k] = ft2;
		out[8 * k] = fn * nx + ft0;
		out[8 * k + 1] = fn * ny + ft1;
		out[8 * k + 2] = fn * nz + ft2;
		out[8 * k + 3] = ny * ft2 - nz * ft1;
		out[8 * k + 4] = nz * ft0 - nx * ft2;
		out[8 * k + 5] = nx * ft1 - ny * ft0;
	}
	if (mm > mlim * mlim) {
		const double msc = mlim / sqrt(mm);

		m0 *= msc, m1 *= msc, m2 *= msc;
		h[3 * m + k] = m0, h[4 * m + k] = m1, h[5 * m + k] = m2;
	}
}

/* The history's columns as parameters of their own: restrict pointers derived inside the loop
 * leave GCC unsure they do not alias, and it does not vectorise. */
#define HCOL(d, c) (d->nb_ft + (size_t)(c) * d->nb_n)
#define RICH_ARGS(d)                                                                               \
	d->nb_i, d->nb_j, d->x, d->v, d->w, d->r, d->nb_kn, d->nb_kn + d->nb_n, HCOL(d, 0),        \
	    HCOL(d, 1), HCOL(d, 2), HCOL(d, 3), HCOL(d, 4), HCOL(d, 5), HCOL(d, 6), d->nb_out,     \
	    d->nb_fix, d->dt, 1.0 / d->kn_ks, d->mu, d->roll_mu, d->bond_sn, d->bond_ss

/* The pairs the first pass marked, scaled to their caps. */
static void rich_caps(struct tw_dem *d, int k0, int k1)
{
	const double *fix = d->nb_fix;

	for (int k = k0; k < k1; k++)
		if (fix[k] != 0.0)
			rich_cap(d, k, d->nb_ft, (size_t)d->nb_n, d->nb_out);
}

static void pairs_rich_any(struct tw_dem *d, int k0, int k1)
{
	pair_loop_rich(k0, k1, RICH_ARGS(d));
	rich_caps(d, k0, k1);
}

#if defined(__x86_64__) && defined(__GNUC__)
/* The same loop compiled for AVX2 (GCC vectorises it four pairs at a time; no fused
 * multiply-add is written, and ISO C does not contract): the same bits. */
static __attribute__((target("avx2"))) void rich_loop_avx2(struct tw_dem *d, int k0, int k1)
{
	pair_loop_rich(k0, k1, RICH_ARGS(d));
}

static __attribute__((target("avx2"))) void pairs_rich_avx2(struct tw_dem *d, int k0, int k1)
{
	rich_loop_avx2(d, k0, k1);
	rich_caps(d, k0, k1);
}
#endif
#undef RICH_ARGS
#undef HCOL

#if defined(__x86_64__) && defined(__GNUC__)
/*
 * The pair loop by hand for AVX2, four pairs at a time: each pair's particles are read as rows
 * of (x, y, z, ·) and turned into columns (two unpacks and a lane permutation per three
 * columns), the records written back as rows the same way. The arithmetic is pair_loop's,
 * operation by operation (no fused multiply-add: the target has none), so that the bits are
 * the same; the rest of a range (fewer than four pairs) goes through pair_loop.
 */
#define V __m256d

/* Columns x, y, z of the rows p + 3 id[0..3] (each row read as four doubles: the arrays
 * have room for one more). */
static inline __attribute__((always_inline, target("avx2"))) void
columns3(const double *p, const int *id, V *cx, V *cy, V *cz)
{
	V a0 = _mm256_loadu_pd(p + 3 * id[0]), a1 = _mm256_loadu_pd(p + 3 * id[1]);
	V a2 = _mm256_loadu_pd(p + 3 * id[2]), a3 = _mm256_loadu_pd(p + 3 * id[3]);
	V t0 = _mm256_unpacklo_pd(a0, a1), t1 = _mm256_unpackhi_pd(a0, a1);
	V t2 = _mm256_unpacklo_pd(a2, a3), t3 = _mm256_unpackhi_pd(a2, a3);

	*cx = _mm256_permute2f128_pd(t0, t2, 0x20);
	*cy = _mm256_permute2f128_pd(t1, t3, 0x20);
	*cz = _mm256_permute2f128_pd(t0, t2, 0x31);
}

/* Rows of four columns, stored at o, o + 8, o + 16, o + 24 (aligned). */
static inline __attribute__((always_inline, target("avx2"))) void rows4(double *o, V c0, V c1, V c2,
									V c3)
{
	V t0 = _mm256_unpacklo_pd(c0, c1), t1 = _mm256_unpackhi_pd(c0, c1);
	V t2 = _mm256_unpacklo_pd(c2, c3), t3 = _mm256_unpackhi_pd(c2, c3);

	_mm256_store_pd(o, _mm256_permute2f128_pd(t0, t2, 0x20));
	_mm256_store_pd(o + 8, _mm256_permute2f128_pd(t1, t3, 0x20));
	_mm256_store_pd(o + 16, _mm256_permute2f128_pd(t0, t2, 0x31));
	_mm256_store_pd(o + 24, _mm256_permute2f128_pd(t1, t3, 0x31));
}

static __attribute__((target("avx2"))) void pairs_avx2(struct tw_dem *d, int k0, int k1)
{
	const double *x = d->x, *v = d->v, *w = d->w, *r = d->r, *knl = d->nb_kn;
	const int *pi = d->nb_i, *pj = d->nb_j;
	double *fta = d->nb_ft, *ftb = fta + d->nb_n, *ftc = ftb + d->nb_n, *out = d->nb_out;
	const V dt = _mm256_set1_pd(d->dt), kr = _mm256_set1_pd(1.0 / d->kn_ks),
		mu = _mm256_set1_pd(d->mu), one = _mm256_set1_pd(1.0);
	int k = k0;

	for (; k + 4 <= k1; k += 4) {
		const int *ii = pi + k, *jj = pj + k;
		V xi, yi, zi, xj, yj, zj, vix, viy, viz, vjx, vjy, vjz, wix, wiy, wiz, wjx, wjy,
		    wjz;
		V ri, rj, rs, dx, dy, dz, d2, on, inv, dist, nx, ny, nz, kn, ks, fn, vcx, vcy, vcz,
		    vn;
		V ft0, ft1, ft2, fdot, ftm, lim, slip, sc, fo, sl;

		columns3(x, ii, &xi, &yi, &zi);
		columns3(x, jj, &xj, &yj, &zj);
		ri = _mm256_set_pd(r[ii[3]], r[ii[2]], r[ii[1]], r[ii[0]]);
		rj = _mm256_set_pd(r[jj[3]], r[jj[2]], r[jj[1]], r[jj[0]]);
		rs = _mm256_add_pd(ri, rj);
		dx = _mm256_sub_pd(xj, xi);
		dy = _mm256_sub_pd(yj, yi);
		dz = _mm256_sub_pd(zj, zi);
		d2 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
				   _mm256_mul_pd(dz, dz));
		on = _mm256_cmp_pd(d2, _mm256_mul_pd(rs, rs), _CMP_NGE_UQ); /* !(d2 >= rs²) */
		inv = _mm256_div_pd(one, _mm256_sqrt_pd(d2));
		dist = _mm256_mul_pd(d2, inv);
		nx = _mm256_mul_pd(dx, inv);
		ny = _mm256_mul_pd(dy, inv);
		nz = _mm256_mul_pd(dz, inv);
		kn = _mm256_loadu_pd(knl + k);
		ks = _mm256_mul_pd(kn, kr);
		fn = _mm256_mul_pd(kn, _mm256_sub_pd(rs, dist));
		columns3(v, ii, &vix, &viy, &viz);
		columns3(v, jj, &vjx, &vjy, &vjz);
		columns3(w, ii, &wix, &wiy, &wiz);
		columns3(w, jj, &wjx, &wjy, &wjz);
#define CROSS(a, b, c, e) _mm256_sub_pd(_mm256_mul_pd(a, b), _mm256_mul_pd(c, e))
		vcx = _mm256_sub_pd(_mm256_sub_pd(_mm256_sub_pd(vjx, vix),
						  _mm256_mul_pd(rj, CROSS(wjy, nz, wjz, ny))),
				    _mm256_mul_pd(ri, CROSS(wiy, nz, wiz, ny)));
		vcy = _mm256_sub_pd(_mm256_sub_pd(_mm256_sub_pd(vjy, viy),
						  _mm256_mul_pd(rj, CROSS(wjz, nx, wjx, nz))),
				    _mm256_mul_pd(ri, CROSS(wiz, nx, wix, nz)));
		vcz = _mm256_sub_pd(_mm256_sub_pd(_mm256_sub_pd(vjz, viz),
						  _mm256_mul_pd(rj, CROSS(wjx, ny, wjy, nx))),
				    _mm256_mul_pd(ri, CROSS(wix, ny, wiy, nx)));
		vn = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(vcx, nx), _mm256_mul_pd(vcy, ny)),
				   _mm256_mul_pd(vcz, nz));
		vcx = _mm256_sub_pd(vcx, _mm256_mul_pd(vn, nx));
		vcy = _mm256_sub_pd(vcy, _mm256_mul_pd(vn, ny));
		vcz = _mm256_sub_pd(vcz, _mm256_mul_pd(vn, nz));
		ft0 = _mm256_loadu_pd(fta + k);
		ft1 = _mm256_loadu_pd(ftb + k);
		ft2 = _mm256_loadu_pd(ftc + k);
		fdot = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(ft0, nx), _mm256_mul_pd(ft1, ny)),
				     _mm256_mul_pd(ft2, nz));
		ft0 = _mm256_sub_pd(ft0, _mm256_add_pd(_mm256_mul_pd(fdot, nx),
						       _mm256_mul_pd(_mm256_mul_pd(ks, vcx), dt)));
		ft1 = _mm256_sub_pd(ft1, _mm256_add_pd(_mm256_mul_pd(fdot, ny),
						       _mm256_mul_pd(_mm256_mul_pd(ks, vcy), dt)));
		ft2 = _mm256_sub_pd(ft2, _mm256_add_pd(_mm256_mul_pd(fdot, nz),
						       _mm256_mul_pd(_mm256_mul_pd(ks, vcz), dt)));
		ftm = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(ft0, ft0), _mm256_mul_pd(ft1, ft1)),
				    _mm256_mul_pd(ft2, ft2));
		lim = _mm256_mul_pd(mu, fn);
		/* the lanes in contact that slip; where none does (most groups of four, in a
		 * packing at rest) the scale is 1 in every lane that counts and is skipped, a
		 * square root and a division saved: the same bits (ft · 1 is ft, and a lane out
		 * of contact is zeroed whatever its scale) */
		sl = _mm256_and_pd(on, _mm256_cmp_pd(ftm, _mm256_mul_pd(lim, lim), _CMP_GT_OQ));
		if (_mm256_movemask_pd(sl)) {
			slip = _mm256_div_pd(lim, _mm256_sqrt_pd(ftm));
			sc = _mm256_blendv_pd(one, slip, sl);
			ft0 = _mm256_mul_pd(ft0, sc);
			ft1 = _mm256_mul_pd(ft1, sc);
			ft2 = _mm256_mul_pd(ft2, sc);
		}
		ft0 = _mm256_and_pd(on, ft0);
		ft1 = _mm256_and_pd(on, ft1);
		ft2 = _mm256_and_pd(on, ft2);
		fo = _mm256_and_pd(on, fn);
		_mm256_storeu_pd(fta + k, ft0);
		_mm256_storeu_pd(ftb + k, ft1);
		_mm256_storeu_pd(ftc + k, ft2);
		rows4(out + 8 * (size_t)k, _mm256_add_pd(_mm256_mul_pd(fo, nx), ft0),
		      _mm256_add_pd(_mm256_mul_pd(fo, ny), ft1),
		      _mm256_add_pd(_mm256_mul_pd(fo, nz), ft2), CROSS(ny, ft2, nz, ft1));
		rows4(out + 8 * (size_t)k + 4, CROSS(nz, ft0, nx, ft2), CROSS(nx, ft1, ny, ft0), fo,
		      _mm256_and_pd(on, one));
#undef CROSS
	}
	pairs_any(d, k, k1);
}
#undef V

/*
 * The pair loop for AVX-512, eight pairs at a time: the rows of eight particles are read as
 * four pairs of rows (x, y, z, ·) in 512-bit registers and turned into columns (two unpacks
 * and a two-table permutation per three columns), the radii gathered, and the eight records
 * (a cache line each) written back as rows by an 8 × 8 transpose. The arithmetic is
 * pair_loop's, operation by operation and without fused multiply-adds (the file is compiled
 * as ISO C, which does not contract, and none is written here), the lane selects masks where
 * pairs_avx2 has blends: the same bits. The rest of a range (fewer than eight pairs) goes
 * through pairs_avx2.
 */
#define Z __m512d

static inline __attribute__((always_inline, target("avx512f"))) void
columns3_8(const double *p, const int *id, Z *cx, Z *cy, Z *cz)
{
	const __m512i lo = _mm512_set_epi64(13, 12, 5, 4, 9, 8, 1, 0);
	const __m512i hi = _mm512_set_epi64(15, 14, 7, 6, 11, 10, 3, 2);
	Z z0 = _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_loadu_pd(p + 3 * id[0])),
				  _mm256_loadu_pd(p + 3 * id[4]), 1);
	Z z1 = _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_loadu_pd(p + 3 * id[1])),
				  _mm256_loadu_pd(p + 3 * id[5]), 1);
	Z z2 = _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_loadu_pd(p + 3 * id[2])),
				  _mm256_loadu_pd(p + 3 * id[6]), 1);
	Z z3 = _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_loadu_pd(p + 3 * id[3])),
				  _mm256_loadu_pd(p + 3 * id[7]), 1);
	/* t0: x0 x1 z0 z1 x4 x5 z4 z5, t1: y0 y1 · · y4 y5 · ·, t2 and t3 the same of 2 3 6 7 */
	Z t0 = _mm512_unpacklo_pd(z0, z1), t1 = _mm512_unpackhi_pd(z0, z1);
	Z t2 = _mm512_unpacklo_pd(z2, z3), t3 = _mm512_unpackhi_pd(z2, z3);

	*cx = _mm512_permutex2var_pd(t0, lo, t2);
	*cy = _mm512_permutex2var_pd(t1, lo, t3);
	*cz = _mm512_permutex2var_pd(t0, hi, t2);
}

/* Rows of the eight columns c[0..7], stored at o, o + 8, ..., o + 56 (aligned). */
static inline __attribute__((always_inline, target("avx512f"))) void rows8(double *o, const Z *c)
{
	const __m512i lo = _mm512_set_epi64(13, 12, 5, 4, 9, 8, 1, 0);
	const __m512i hi = _mm512_set_epi64(15, 14, 7, 6, 11, 10, 3, 2);
	Z u[8], a[4], b[4];

	for (int q = 0; q < 4; q++) {
		u[2 * q] = _mm512_unpacklo_pd(c[2 * q], c[2 * q + 1]);
		u[2 * q + 1] = _mm512_unpackhi_pd(c[2 * q], c[2 * q + 1]);
	}
	/* a[0]: rows 0 and 4 of columns 0-3, a[1]: rows 2 and 6, a[2]: 1 and 5, a[3]: 3 and 7;
	 * b the same of columns 4-7 */
	a[0] = _mm512_permutex2var_pd(u[0], lo, u[2]);
	a[1] = _mm512_permutex2var_pd(u[0], hi, u[2]);
	a[2] = _mm512_permutex2var_pd(u[1], lo, u[3]);
	a[3] = _mm512_permutex2var_pd(u[1], hi, u[3]);
	b[0] = _mm512_permutex2var_pd(u[4], lo, u[6]);
	b[1] = _mm512_permutex2var_pd(u[4], hi, u[6]);
	b[2] = _mm512_permutex2var_pd(u[5], lo, u[7]);
	b[3] = _mm512_permutex2var_pd(u[5], hi, u[7]);
	_mm512_store_pd(o, _mm512_shuffle_f64x2(a[0], b[0], 0x44));
	_mm512_store_pd(o + 32, _mm512_shuffle_f64x2(a[0], b[0], 0xee));
	_mm512_store_pd(o + 16, _mm512_shuffle_f64x2(a[1], b[1], 0x44));
	_mm512_store_pd(o + 48, _mm512_shuffle_f64x2(a[1], b[1], 0xee));
	_mm512_store_pd(o + 8, _mm512_shuffle_f64x2(a[2], b[2], 0x44));
	_mm512_store_pd(o + 40, _mm512_shuffle_f64x2(a[2], b[2], 0xee));
	_mm512_store_pd(o + 24, _mm512_shuffle_f64x2(a[3], b[3], 0x44));
	_mm512_store_pd(o + 56, _mm512_shuffle_f64x2(a[3], b[3], 0xee));
}

static __attribute__((target("avx512f"))) void pairs_avx512(struct tw_dem *d, int k0, int k1)
{
	const double *x = d->x, *v = d->v, *w = d->w, *r = d->r, *knl = d->nb_kn;
	const int *pi = d->nb_i, *pj = d->nb_j;
	double *fta = d->nb_ft, *ftb = fta + d->nb_n, *ftc = ftb + d->nb_n, *out = d->nb_out;
	const Z dt = _mm512_set1_pd(d->dt), kr = _mm512_set1_pd(1.0 / d->kn_ks),
		mu = _mm512_set1_pd(d->mu), one = _mm512_set1_pd(1.0);
	int k = k0;

	for (; k + 8 <= k1; k += 8) {
		const int *ii = pi + k, *jj = pj + k;
		Z xi, yi, zi, xj, yj, zj, vix, viy, viz, vjx, vjy, vjz, wix, wiy, wiz, wjx, wjy,
		    wjz;
		Z ri, rj, rs, dx, dy, dz, d2, inv, dist, nx, ny, nz, kn, ks, fn, vcx, vcy, vcz, vn;
		Z ft0, ft1, ft2, fdot, ftm, lim, fo, c[8];
		__mmask8 on, sl;

		columns3_8(x, ii, &xi, &yi, &zi);
		columns3_8(x, jj, &xj, &yj, &zj);
		ri = _mm512_i32gather_pd(_mm256_loadu_si256((const __m256i *)ii), r, 8);
		rj = _mm512_i32gather_pd(_mm256_loadu_si256((const __m256i *)jj), r, 8);
		rs = _mm512_add_pd(ri, rj);
		dx = _mm512_sub_pd(xj, xi);
		dy = _mm512_sub_pd(yj, yi);
		dz = _mm512_sub_pd(zj, zi);
		d2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
				   _mm512_mul_pd(dz, dz));
		on = _mm512_cmp_pd_mask(d2, _mm512_mul_pd(rs, rs), _CMP_NGE_UQ); /* !(d2 >= rs²) */
		inv = _mm512_div_pd(one, _mm512_sqrt_pd(d2));
		dist = _mm512_mul_pd(d2, inv);
		nx = _mm512_mul_pd(dx, inv);
		ny = _mm512_mul_pd(dy, inv);
		nz = _mm512_mul_pd(dz, inv);
		kn = _mm512_loadu_pd(knl + k);
		ks = _mm512_mul_pd(kn, kr);
		fn = _mm512_mul_pd(kn, _mm512_sub_pd(rs, dist));
		columns3_8(v, ii, &vix, &viy, &viz);
		columns3_8(v, jj, &vjx, &vjy, &vjz);
		columns3_8(w, ii, &wix, &wiy, &wiz);
		columns3_8(w, jj, &wjx, &wjy, &wjz);
#define CROSS(a, b, c, e) _mm512_sub_pd(_mm512_mul_pd(a, b), _mm512_mul_pd(c, e))
		vcx = _mm512_sub_pd(_mm512_sub_pd(_mm512_sub_pd(vjx, vix),
						  _mm512_mul_pd(rj, CROSS(wjy, nz, wjz, ny))),
				    _mm512_mul_pd(ri, CROSS(wiy, nz, wiz, ny)));
		vcy = _mm512_sub_pd(_mm512_sub_pd(_mm512_sub_pd(vjy, viy),
						  _mm512_mul_pd(rj, CROSS(wjz, nx, wjx, nz))),
				    _mm512_mul_pd(ri, CROSS(wiz, nx, wix, nz)));
		vcz = _mm512_sub_pd(_mm512_sub_pd(_mm512_sub_pd(vjz, viz),
						  _mm512_mul_pd(rj, CROSS(wjx, ny, wjy, nx))),
				    _mm512_mul_pd(ri, CROSS(wix, ny, wiy, nx)));
		vn = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(vcx, nx), _mm512_mul_pd(vcy, ny)),
				   _mm512_mul_pd(vcz, nz));
		vcx = _mm512_sub_pd(vcx, _mm512_mul_pd(vn, nx));
		vcy = _mm512_sub_pd(vcy, _mm512_mul_pd(vn, ny));
		vcz = _mm512_sub_pd(vcz, _mm512_mul_pd(vn, nz));
		ft0 = _mm512_loadu_pd(fta + k);
		ft1 = _mm512_loadu_pd(ftb + k);
		ft2 = _mm512_loadu_pd(ftc + k);
		fdot = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(ft0, nx), _mm512_mul_pd(ft1, ny)),
				     _mm512_mul_pd(ft2, nz));
		ft0 = _mm512_sub_pd(ft0, _mm512_add_pd(_mm512_mul_pd(fdot, nx),
						       _mm512_mul_pd(_mm512_mul_pd(ks, vcx), dt)));
		ft1 = _mm512_sub_pd(ft1, _mm512_add_pd(_mm512_mul_pd(fdot, ny),
						       _mm512_mul_pd(_mm512_mul_pd(ks, vcy), dt)));
		ft2 = _mm512_sub_pd(ft2, _mm512_add_pd(_mm512_mul_pd(fdot, nz),
						       _mm512_mul_pd(_mm512_mul_pd(ks, vcz), dt)));
		ftm = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(ft0, ft0), _mm512_mul_pd(ft1, ft1)),
				    _mm512_mul_pd(ft2, ft2));
		lim = _mm512_mul_pd(mu, fn);
		/* the lanes in contact that slip are scaled (the others keep ft, as ft · 1) */
		sl = _mm512_mask_cmp_pd_mask(on, ftm, _mm512_mul_pd(lim, lim), _CMP_GT_OQ);
		if (sl) {
			const Z slip = _mm512_div_pd(lim, _mm512_sqrt_pd(ftm));
			ft0 = _mm512_mask_mul_pd(ft0, sl, ft0, slip);
			ft1 = _mm512_mask_mul_pd(ft1, sl, ft1, slip);
			ft2 = _mm512_mask_mul_pd(ft2, sl, ft2, slip);
		}
		ft0 = _mm512_maskz_mov_pd(on, ft0);
		ft1 = _mm512_maskz_mov_pd(on, ft1);
		ft2 = _mm512_maskz_mov_pd(on, ft2);
		fo = _mm512_maskz_mov_pd(on, fn);
		_mm512_storeu_pd(fta + k, ft0);
		_mm512_storeu_pd(ftb + k, ft1);
		_mm512_storeu_pd(ftc + k, ft2);
		c[0] = _mm512_add_pd(_mm512_mul_pd(fo, nx), ft0);
		c[1] = _mm512_add_pd(_mm512_mul_pd(fo, ny), ft1);
		c[2] = _mm512_add_pd(_mm512_mul_pd(fo, nz), ft2);
		c[3] = CROSS(ny, ft2, nz, ft1);
		c[4] = CROSS(nz, ft0, nx, ft2);
		c[5] = CROSS(nx, ft1, ny, ft0);
		c[6] = fo;
		c[7] = _mm512_maskz_mov_pd(on, one);
		rows8(out + 8 * (size_t)k, c);
#undef CROSS
	}
	pairs_avx2(d, k, k1);
}

/*
 * The richer law by hand for AVX-512, eight pairs at a time (GCC's vectorisation of
 * pair_loop_rich loads each pair's particles a double at a time): the particles' rows read
 * and the records written as pairs_avx512 does, the history's columns loaded and stored
 * whole. The arithmetic is pair_loop_rich's, operation by operation, its selects masks: the
 * same bits. The rest of a range goes through pair_loop_rich (for AVX2), the caps through
 * rich_caps.
 */
static __attribute__((target("avx512f,avx512vl,avx512dq"))) void
pairs_rich_avx512(struct tw_dem *d, int k0, int k1)
{
	const double *x = d->x, *v = d->v, *w = d->w, *r = d->r, *knl = d->nb_kn;
	const size_t m = (size_t)d->nb_n;
	const double *Rbl = d->nb_kn + m;
	const int *pi = d->nb_i, *pj = d->nb_j;
	double *fta = d->nb_ft, *ftb = fta + m, *ftc = ftb + m, *mra = ftc + m, *mrb = mra + m;
	double *mrc = mrb + m, *bnd = mrc + m, *out = d->nb_out, *fix = d->nb_fix;
	const Z dt = _mm512_set1_pd(d->dt), kr = _mm512_set1_pd(1.0 / d->kn_ks),
		mu = _mm512_set1_pd(d->mu), mur = _mm512_set1_pd(d->roll_mu),
		sn = _mm512_set1_pd(d->bond_sn), ss = _mm512_set1_pd(d->bond_ss),
		pi_ = _mm512_set1_pd(M_PI), one = _mm512_set1_pd(1.0), zero = _mm512_setzero_pd();
	int k = k0;

	for (; k + 8 <= k1; k += 8) {
		const int *ii = pi + k, *jj = pj + k;
		Z xi, yi, zi, xj, yj, zj, vix, viy, viz, vjx, vjy, vjz, wix, wiy, wiz, wjx, wjy,
		    wjz;
		Z ri, rj, rs, rb, dx, dy, dz, d2, inv, dist, nx, ny, nz, kn, ks, fn, area, tsn, tss;
		Z Rb, krr, vcx, vcy, vcz, vn, ft0, ft1, ft2, fdot, ftm, lim, fo, c[8];
		Z tx, ty, tz, tn, m0, m1, m2, mdot, mm, mlim;
		__mmask8 touch, was, bond, on, slip, roll;

		columns3_8(x, ii, &xi, &yi, &zi);
		columns3_8(x, jj, &xj, &yj, &zj);
		ri = _mm512_i32gather_pd(_mm256_loadu_si256((const __m256i *)ii), r, 8);
		rj = _mm512_i32gather_pd(_mm256_loadu_si256((const __m256i *)jj), r, 8);
		rs = _mm512_add_pd(ri, rj);
		rb = _mm512_min_pd(ri, rj); /* ri < rj ? ri : rj */
		dx = _mm512_sub_pd(xj, xi);
		dy = _mm512_sub_pd(yj, yi);
		dz = _mm512_sub_pd(zj, zi);
		d2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
				   _mm512_mul_pd(dz, dz));
		touch = _mm512_cmp_pd_mask(d2, _mm512_mul_pd(rs, rs), _CMP_NGE_UQ);
		was = _mm512_cmp_pd_mask(_mm512_loadu_pd(bnd + k), zero, _CMP_NEQ_UQ);
		inv = _mm512_div_pd(one, _mm512_sqrt_pd(d2));
		dist = _mm512_mul_pd(d2, inv);
		nx = _mm512_mul_pd(dx, inv);
		ny = _mm512_mul_pd(dy, inv);
		nz = _mm512_mul_pd(dz, inv);
		kn = _mm512_loadu_pd(knl + k);
		ks = _mm512_mul_pd(kn, kr);
		fn = _mm512_mul_pd(kn, _mm512_sub_pd(rs, dist));
		area = _mm512_mul_pd(_mm512_mul_pd(pi_, rb), rb);
		tsn = _mm512_mul_pd(sn, area);
		tss = _mm512_mul_pd(ss, area);
		Rb = _mm512_loadu_pd(Rbl + k);
		krr = _mm512_mul_pd(_mm512_mul_pd(ks, Rb), Rb);
		columns3_8(v, ii, &vix, &viy, &viz);
		columns3_8(v, jj, &vjx, &vjy, &vjz);
		columns3_8(w, ii, &wix, &wiy, &wiz);
		columns3_8(w, jj, &wjx, &wjy, &wjz);
#define CROSS(a, b, c, e) _mm512_sub_pd(_mm512_mul_pd(a, b), _mm512_mul_pd(c, e))
		vcx = _mm512_sub_pd(_mm512_sub_pd(_mm512_sub_pd(vjx, vix),
						  _mm512_mul_pd(rj, CROSS(wjy, nz, wjz, ny))),
				    _mm512_mul_pd(ri, CROSS(wiy, nz, wiz, ny)));
		vcy = _mm512_sub_pd(_mm512_sub_pd(_mm512_sub_pd(vjy, viy),
						  _mm512_mul_pd(rj, CROSS(wjz, nx, wjx, nz))),
				    _mm512_mul_pd(ri, CROSS(wiz, nx, wix, nz)));
		vcz = _mm512_sub_pd(_mm512_sub_pd(_mm512_sub_pd(vjz, viz),
						  _mm512_mul_pd(rj, CROSS(wjx, ny, wjy, nx))),
				    _mm512_mul_pd(ri, CROSS(wix, ny, wiy, nx)));
		vn = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(vcx, nx), _mm512_mul_pd(vcy, ny)),
				   _mm512_mul_pd(vcz, nz));
		vcx = _mm512_sub_pd(vcx, _mm512_mul_pd(vn, nx));
		vcy = _mm512_sub_pd(vcy, _mm512_mul_pd(vn, ny));
		vcz = _mm512_sub_pd(vcz, _mm512_mul_pd(vn, nz));
		ft0 = _mm512_loadu_pd(fta + k);
		ft1 = _mm512_loadu_pd(ftb + k);
		ft2 = _mm512_loadu_pd(ftc + k);
		fdot = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(ft0, nx), _mm512_mul_pd(ft1, ny)),
				     _mm512_mul_pd(ft2, nz));
		ft0 = _mm512_sub_pd(ft0, _mm512_add_pd(_mm512_mul_pd(fdot, nx),
						       _mm512_mul_pd(_mm512_mul_pd(ks, vcx), dt)));
		ft1 = _mm512_sub_pd(ft1, _mm512_add_pd(_mm512_mul_pd(fdot, ny),
						       _mm512_mul_pd(_mm512_mul_pd(ks, vcy), dt)));
		ft2 = _mm512_sub_pd(ft2, _mm512_add_pd(_mm512_mul_pd(fdot, nz),
						       _mm512_mul_pd(_mm512_mul_pd(ks, vcz), dt)));
		ftm = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(ft0, ft0), _mm512_mul_pd(ft1, ft1)),
				    _mm512_mul_pd(ft2, ft2));
		/* was & !(-fn > tsn) & !(ftm > tss²) */
		bond = _mm512_mask_cmp_pd_mask(was, _mm512_sub_pd(zero, fn), tsn, _CMP_NGT_UQ);
		bond = _mm512_mask_cmp_pd_mask(bond, ftm, _mm512_mul_pd(tss, tss), _CMP_NGT_UQ);
		on = bond | touch;
		lim = _mm512_mul_pd(mu, fn);
		slip = _mm512_cmp_pd_mask(ftm, _mm512_mul_pd(lim, lim), _CMP_GT_OQ);
		ft0 = _mm512_maskz_mov_pd(on, ft0);
		ft1 = _mm512_maskz_mov_pd(on, ft1);
		ft2 = _mm512_maskz_mov_pd(on, ft2);
		fo = _mm512_maskz_mov_pd(on, fn);
		_mm512_storeu_pd(fta + k, ft0);
		_mm512_storeu_pd(ftb + k, ft1);
		_mm512_storeu_pd(ftc + k, ft2);
		_mm512_storeu_pd(bnd + k, _mm512_maskz_mov_pd(bond, one));
		tx = _mm512_mul_pd(_mm512_sub_pd(wjx, wix), dt);
		ty = _mm512_mul_pd(_mm512_sub_pd(wjy, wiy), dt);
		tz = _mm512_mul_pd(_mm512_sub_pd(wjz, wiz), dt);
		tn = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(tx, nx), _mm512_mul_pd(ty, ny)),
				   _mm512_mul_pd(tz, nz));
		tx = _mm512_sub_pd(tx, _mm512_mul_pd(tn, nx));
		ty = _mm512_sub_pd(ty, _mm512_mul_pd(tn, ny));
		tz = _mm512_sub_pd(tz, _mm512_mul_pd(tn, nz));
		m0 = _mm512_loadu_pd(mra + k);
		m1 = _mm512_loadu_pd(mrb + k);
		m2 = _mm512_loadu_pd(mrc + k);
		mdot = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(m0, nx), _mm512_mul_pd(m1, ny)),
				     _mm512_mul_pd(m2, nz));
		m0 = _mm512_sub_pd(m0,
				   _mm512_add_pd(_mm512_mul_pd(mdot, nx), _mm512_mul_pd(krr, tx)));
		m1 = _mm512_sub_pd(m1,
				   _mm512_add_pd(_mm512_mul_pd(mdot, ny), _mm512_mul_pd(krr, ty)));
		m2 = _mm512_sub_pd(m2,
				   _mm512_add_pd(_mm512_mul_pd(mdot, nz), _mm512_mul_pd(krr, tz)));
		mm = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(m0, m0), _mm512_mul_pd(m1, m1)),
				   _mm512_mul_pd(m2, m2));
		mlim = _mm512_mul_pd(
		    _mm512_mul_pd(mur, Rb),
		    _mm512_maskz_mov_pd(_mm512_cmp_pd_mask(fn, zero, _CMP_GT_OQ), fn));
		roll = _mm512_cmp_pd_mask(mm, _mm512_mul_pd(mlim, mlim), _CMP_GT_OQ);
		_mm512_storeu_pd(mra + k, _mm512_maskz_mov_pd(on, m0));
		_mm512_storeu_pd(mrb + k, _mm512_maskz_mov_pd(on, m1));
		_mm512_storeu_pd(mrc + k, _mm512_maskz_mov_pd(on, m2));
		_mm512_storeu_pd(fix + k, _mm512_maskz_mov_pd(on & ((~bond & slip) | roll), one));
		c[0] = _mm512_add_pd(_mm512_mul_pd(fo, nx), ft0);
		c[1] = _mm512_add_pd(_mm512_mul_pd(fo, ny), ft1);
		c[2] = _mm512_add_pd(_mm512_mul_pd(fo, nz), ft2);
		c[3] = CROSS(ny, ft2, nz, ft1);
		c[4] = CROSS(nz, ft0, nx, ft2);
		c[5] = CROSS(nx, ft1, ny, ft0);
		c[6] = fo;
		c[7] = _mm512_maskz_mov_pd(on, one);
		rows8(out + 8 * (size_t)k, c);
#undef CROSS
	}
	rich_loop_avx2(d, k, k1);
	rich_caps(d, k0, k1);
}
#undef Z
#endif

/* The pair loops by name, widest first; a CPU that lacks one's instructions skips it. */
static const struct pair_path {
	const char *name;
	void (*fn)(struct tw_dem *d, int k0, int k1);
	void (*rich)(struct tw_dem *d, int k0, int k1); /* the richer law on the same target */
	const char *needs; /* what __builtin_cpu_supports must say, or NULL */
} pair_paths[] = {
#if defined(__x86_64__) && defined(__GNUC__)
	{"avx512", pairs_avx512, pairs_rich_avx512, "avx512f"},
	{"avx2", pairs_avx2, pairs_rich_avx2, "avx2"},
#endif
	{"generic", pairs_any, pairs_rich_any, NULL},
};

/* The pair loop a step runs: the path's own, or, with rolling resistance or bonds, the richer
 * law compiled for the same target. */
static void (*pair_law(const struct tw_dem *d))(struct tw_dem *, int, int)
{
	if (!(d->roll_mu > 0) && !d->bonded)
		return d->pairs;
	for (size_t k = 0; k < sizeof(pair_paths) / sizeof(pair_paths[0]); k++)
		if (pair_paths[k].fn == d->pairs)
			return pair_paths[k].rich;
	return pairs_rich_any;
}

/* The richer law's marks of the pairs at a cap (one per pair), made after each list build;
 * none for the plain law (the particle phase sums the rolling moments where they are). 0 or
 * -ENOMEM. */
static int cap_marks(struct tw_dem *d)
{
	size_t bytes = ((size_t)d->nb_n * sizeof(double) + 63) / 64 * 64 + 64;

	if (d->law == d->pairs) {
		free(d->nb_fix);
		d->nb_fix = NULL;
		return 0;
	}
	if (!d->nb_fix && !(d->nb_fix = aligned_alloc(64, bytes)))
		return tc_err(-ENOMEM, "twin: out of memory for the contacts' marks");
	return 0;
}

int tw_dem_bond_contacts(struct tw_dem *d)
{
	double *bnd, stretch = 0;
	int nb = 0;

	if (!(d->bond_sn > 0) && !(d->bond_ss > 0))
		return 0;
	for (int i = 0; i < d->n; i++) { /* at its tensile strength a bond is this long */
		const double s = 2 * d->r[i] * d->bond_sn / d->E;

		stretch = s > stretch ? s : stretch;
	}
	if (!d->nb_j || d->moved || d->skin < 1.25 * stretch) {
		if (d->skin < 1.25 * stretch)
			d->skin = 1.25 * stretch;
		if (tw_dem_neighbours(d) < 0)
			return -ENOMEM;
	}
	bnd = d->nb_ft + 6 * (size_t)d->nb_n;
	for (int k = 0; k < d->nb_n; k++) {
		const int i = d->nb_i[k], j = d->nb_j[k];
		double q = 0, rs = d->r[i] + d->r[j];

		for (int c = 0; c < 3; c++)
			q += (d->x[3 * j + c] - d->x[3 * i + c]) *
			     (d->x[3 * j + c] - d->x[3 * i + c]);
		if (q <= rs * rs) {
			bnd[k] = 1.0;
			nb++;
		}
	}
	d->bonded += nb;
	return nb;
}

int tw_dem_count_bonds(const struct tw_dem *d)
{
	int nb = 0;

	for (int k = 0; d->nb_ft && k < d->nb_n; k++)
		nb += d->nb_ft[6 * (size_t)d->nb_n + k] != 0.0;
	return nb;
}

static int path_runs_here(const struct pair_path *p)
{
#if defined(__x86_64__) && defined(__GNUC__)
	__builtin_cpu_init();
	if (p->needs && !strcmp(p->needs, "avx512f"))
		return __builtin_cpu_supports("avx512f");
	if (p->needs && !strcmp(p->needs, "avx2"))
		return __builtin_cpu_supports("avx2");
#endif
	return p->needs == NULL;
}

static void (*pick_pairs(void))(struct tw_dem *, int, int)
{
	for (size_t k = 0; k < sizeof(pair_paths) / sizeof(pair_paths[0]); k++)
		if (path_runs_here(&pair_paths[k]))
			return pair_paths[k].fn;
	return pairs_any;
}

int tw_dem_set_path(struct tw_dem *d, const char *name)
{
	for (size_t k = 0; k < sizeof(pair_paths) / sizeof(pair_paths[0]); k++)
		if (!strcmp(pair_paths[k].name, name)) {
			if (!path_runs_here(&pair_paths[k]))
				return tc_err(-ENOTSUP,
					      "twin: this CPU cannot run the DEM kernel's %s path",
					      name);
			d->pairs = pair_paths[k].fn;
			return 0;
		}
	return tc_err(-EINVAL, "twin: no DEM kernel path '%s' (avx512, avx2, generic)", name);
}

/* A particle's contacts with the walls of `walls` (a bit each: those it presses on and those
 * whose springs it held, wall_touch); returns the walls it presses on, whose tangential
 * springs may hold a force: the others' are zero, so that a particle that touches no wall and
 * held none need not come here. The walls in increasing order, as a loop over the six. */
static unsigned char wall_forces(const struct tw_dem *d, int i, unsigned walls, double *fi,
				 double *ti, const double *vi, const double *wi, const double *xi,
				 struct tw_wall_log *wl)
{
	const double ri = d->r[i], dt = d->dt, kn = d->wall_kn[2 * i], ks = d->wall_kn[2 * i + 1];
	/* the particle's force and torque, its velocities, in registers (the same operations
	 * in the same order as through memory, without the stores and reloads between) */
	double F0 = fi[0], F1 = fi[1], F2 = fi[2], T0 = ti[0], T1 = ti[1], T2 = ti[2];
	const double v0 = vi[0], v1 = vi[1], v2 = vi[2], w0 = wi[0], w1 = wi[1], w2 = wi[2];
	unsigned char held = 0, was = d->wall_hist[i];

	for (; walls; walls &= walls - 1) {
		const int k = __builtin_ctz(walls), ax = k >> 1, hi = k & 1;
		const double nrm = hi ? -1.0 : 1.0;
		double pen, *ft, fn, ftm, lim, rc0, rc1, rc2, wv0, wv1, wv2, t0, t1, t2, f0, f1, f2;

		if (!d->wall_on[k])
			continue;
		pen = hi ? xi[ax] + ri - d->hi[ax] : d->lo[ax] - (xi[ax] - ri);
		ft = d->wall_ft + 18 * i + 3 * k;
		if (pen <= 0) {
			if (was & (1u << k)) /* the others are zero already */
				ft[0] = ft[1] = ft[2] = 0;
			continue;
		}
		held |= (unsigned char)(1u << k);
		fn = kn * pen; /* kn, ks: at the list's build */
		F0 = ax == 0 ? F0 + nrm * fn : F0;
		F1 = ax == 1 ? F1 + nrm * fn : F1;
		F2 = ax == 2 ? F2 + nrm * fn : F2;
		wl->k[wl->n] = k;
		wl->fn[wl->n++] = fn;
		/* contact point velocity: the point is at centre - nrm ri e_ax (rc) */
		rc0 = ax == 0 ? -nrm * ri : 0.0;
		rc1 = ax == 1 ? -nrm * ri : 0.0;
		rc2 = ax == 2 ? -nrm * ri : 0.0;
		wv0 = w1 * rc2 - w2 * rc1;
		wv1 = w2 * rc0 - w0 * rc2;
		wv2 = w0 * rc1 - w1 * rc0;
		/* tangential: the axis's component of the velocity and the spring are 0 */
		t0 = ax == 0 ? 0.0 : v0 + wv0;
		t1 = ax == 1 ? 0.0 : v1 + wv1;
		t2 = ax == 2 ? 0.0 : v2 + wv2;
		f0 = ax == 0 ? 0.0 : ft[0];
		f1 = ax == 1 ? 0.0 : ft[1];
		f2 = ax == 2 ? 0.0 : ft[2];
		f0 -= ks * t0 * dt;
		f1 -= ks * t1 * dt;
		f2 -= ks * t2 * dt;
		ftm = f0 * f0 + f1 * f1 + f2 * f2;
		lim = d->mu_wall * fn;
		if (ftm > lim * lim) {
			double sc = lim / sqrt(ftm);
			f0 *= sc, f1 *= sc, f2 *= sc;
		}
		ft[0] = f0, ft[1] = f1, ft[2] = f2;
		F0 += f0, F1 += f1, F2 += f2;
		T0 += rc1 * f2 - rc2 * f1;
		T1 += rc2 * f0 - rc0 * f2;
		T2 += rc0 * f1 - rc1 * f0;
	}
	fi[0] = F0, fi[1] = F1, fi[2] = F2;
	ti[0] = T0, ti[1] = T1, ti[2] = T2;
	return held;
}

typedef double v4d __attribute__((vector_size(32))); /* GCC's generic vectors */
typedef long long v4l __attribute__((vector_size(32)));

/* Cundall's local damping, F − α|F| sgn v lane by lane, as F − (α|F| with the sign of v) where
 * v > 0 or v < 0 and F − 0 elsewhere: the same bits as with sgn v (α|F| · (−1) is −α|F|
 * exactly), without a branch or a conversion from an integer. */
static inline __attribute__((always_inline)) void damp(v4d *F, double a, const v4d *v)
{
	const v4l sign = {INT64_MIN, INT64_MIN, INT64_MIN, INT64_MIN};
	v4l s = (v4l)(a * (v4d)((v4l)*F & ~sign)) | ((v4l)*v & sign);

	*F -= (v4d)(s & ((*v > 0) | (*v < 0))); /* NaN: no damping, as sgn gave 0 */
}

/* The walls (a bit each, in the order -x +x -y +y -z +z) that a particle at X of radius ri
 * presses on among those of `on`: the penetrations lo - (x - r) and x + r - hi that
 * wall_forces computes, three axes at a time. */
static inline __attribute__((always_inline)) unsigned
wall_touch(const v4d *X, double ri, const v4d *lo, const v4d *hi, unsigned on)
{
	const v4d R = {ri, ri, ri, ri};
	const v4l pl = (v4l)(*lo - (*X - R) > 0), ph = (v4l)(*X + R - *hi > 0);

	return on & (unsigned)((pl[0] & 1) | (ph[0] & 2) | (pl[1] & 4) | (ph[1] & 8) |
			       (pl[2] & 16) | (ph[2] & 32));
}

/* Particles [i0, i1) (i0 a multiple of TW_BLK): their contacts summed (rich: with the richer
 * law's rolling moments, in the same loops), walls, gravity, damping, the update; the blocks'
 * diagnostics (normal force, contacts, unbalanced force). */
static inline __attribute__((always_inline)) void particles_body(struct tw_dem *d, int i0, int i1,
								 struct tw_wall_log *wl,
								 const int rich)
{
	double *restrict f = d->f, *restrict tq = d->tq, *restrict v = d->v, *restrict w = d->w;
	double *restrict x = d->x;
	const double *restrict m = d->m, *restrict minv = d->minv, *restrict Iinv = d->Iinv;
	const double *restrict r = d->r, *restrict out = d->nb_out;
	const size_t nm = (size_t)d->nb_n;
	const double *restrict mra = d->nb_ft + 3 * nm, *restrict mrb = d->nb_ft + 4 * nm,
			       *restrict mrc = d->nb_ft + 5 * nm;
	const int *restrict start = d->nb_start, *restrict in_start = d->in_start,
			    *restrict in_k = d->in_k;
	const unsigned char *restrict near = d->near_wall;
	unsigned char *restrict whist = d->wall_hist;
	const double *restrict xl = d->xlist;
	const double dt = d->dt, a = d->damp, g = d->g, lim = 0.25 * d->skin * d->skin;
	const v4d lo = {d->lo[0], d->lo[1], d->lo[2], 0}, hi = {d->hi[0], d->hi[1], d->hi[2], 0};
	unsigned on = 0;

	for (int k = 0; k < 6; k++)
		on |= d->wall_on[k] ? 1u << k : 0;

	for (int b0 = i0; b0 < i1; b0 += TW_BLK) {
		const int b1 = b0 + TW_BLK < i1 ? b0 + TW_BLK : i1;
		double csum = 0, ncon = 0, usum = 0, moved = 0;

		for (int i = b0; i < b1; i++) {
			double *fi = f + 3 * i, *ti = tq + 3 * i, *vi = v + 3 * i, *wi = w + 3 * i;
			double *xi = x + 3 * i;
			const double ri = r[i], mi = minv[i], Ii = Iinv[i];
			/* the sums of the pairs where i is j: the force on j (+F, written as
			 * − (−1) F) and −ri n × ft; of its own row: −F, −ri n × ft, and the
			 * block's normal forces and contacts (− (−1) fn): four lanes at a time,
			 * each lane the sum a loop of scalars would make */
			const v4d m_in1 = {-1, -1, -1, ri}, m_in2 = {ri, ri, 0, 0};
			const v4d m_own1 = {1, 1, 1, ri}, m_own2 = {ri, ri, -1, -1};
			v4d in1 = {0, 0, 0, 0}, in2 = {0, 0, 0, 0}, own1 = {0, 0, 0, 0};
			v4d own2 = {0, 0, csum, ncon}, M = {0, 0, 0, 0};

			for (int q = in_start[i]; q < in_start[i + 1]; q++) {
				const v4d *o = (const v4d *)(out + 8 * (size_t)in_k[q]);
				in1 -= o[0] * m_in1;
				in2 -= o[1] * m_in2;
				if (rich) { /* the rolling moments: +M on j, −M on i */
					const int kq = in_k[q];
					const v4d mq = {mra[kq], mrb[kq], mrc[kq], 0};
					M += mq;
				}
			}
			for (int k = start[i]; k < start[i + 1]; k++) {
				const v4d *o = (const v4d *)(out + 8 * (size_t)k);
				own1 -= o[0] * m_own1;
				own2 -= o[1] * m_own2;
				if (rich) {
					const v4d mk = {mra[k], mrb[k], mrc[k], 0};
					M -= mk;
				}
			}
			csum = own2[2], ncon = own2[3];
			if (rich)
				in1[3] += M[0], in2[0] += M[1], in2[1] += M[2];
			fi[0] = in1[0] + own1[0], fi[1] = in1[1] + own1[1],
			fi[2] = in1[2] + own1[2];
			ti[0] = in1[3] + own1[3], ti[1] = in2[0] + own2[0],
			ti[2] = in2[1] + own2[1];
			fi[2] -= m[i] * g;
			if (near[i]) {
				const v4d X = {xi[0], xi[1], xi[2], 0};
				const unsigned walls = whist[i] | wall_touch(&X, ri, &lo, &hi, on);

				if (walls)
					whist[i] = wall_forces(d, i, walls, fi, ti, vi, wi, xi, wl);
			}
			usum += fabs(fi[0]) + fabs(fi[1]) + fabs(fi[2]);
			{
				v4d F = {fi[0], fi[1], fi[2], 0}, T = {ti[0], ti[1], ti[2], 0};
				v4d V = {vi[0], vi[1], vi[2], 0}, W = {wi[0], wi[1], wi[2], 0};

				damp(&F, a, &V);
				damp(&T, a, &W);
				V += F * mi * dt;
				W += T * Ii * dt;
				for (int c = 0; c < 3; c++) {
					vi[c] = V[c];
					wi[c] = W[c];
					xi[c] += V[c] * dt;
				}
			}
			{
				const double ex = xi[0] - xl[3 * i], ey = xi[1] - xl[3 * i + 1],
					     ez = xi[2] - xl[3 * i + 2],
					     e2 = ex * ex + ey * ey + ez * ez;
				moved = e2 > moved ? e2 : moved;
			}
		}
		d->blk[4 * (b0 / TW_BLK)] = csum;
		d->blk[4 * (b0 / TW_BLK) + 1] = ncon;
		d->blk[4 * (b0 / TW_BLK) + 2] = usum;
		d->blk[4 * (b0 / TW_BLK) + 3] = moved > lim;
	}
}

static void particles_any(struct tw_dem *d, int i0, int i1, struct tw_wall_log *wl)
{
	if (d->nb_fix)
		particles_body(d, i0, i1, wl, 1);
	else
		particles_body(d, i0, i1, wl, 0);
}

#if defined(__x86_64__) && defined(__GNUC__)
static __attribute__((target("avx2"))) void particles_avx2(struct tw_dem *d, int i0, int i1,
							   struct tw_wall_log *wl)
{
	if (d->nb_fix)
		particles_body(d, i0, i1, wl, 1);
	else
		particles_body(d, i0, i1, wl, 0);
}

/* The same for AVX-512 (its 32 vector registers: fewer spills; the vectors are still four
 * doubles), chosen with the AVX-512 pair loop. */
static __attribute__((target("avx512f,avx512vl,avx512dq"))) void
particles_avx512(struct tw_dem *d, int i0, int i1, struct tw_wall_log *wl)
{
	if (d->nb_fix)
		particles_body(d, i0, i1, wl, 1);
	else
		particles_body(d, i0, i1, wl, 0);
}
#endif

static void particles(struct tw_dem *d, int i0, int i1, struct tw_wall_log *wl)
{
#if defined(__x86_64__) && defined(__GNUC__)
	if (d->pairs == pairs_avx512) {
		particles_avx512(d, i0, i1, wl);
		return;
	}
	if (d->pairs != pairs_any) {
		particles_avx2(d, i0, i1, wl);
		return;
	}
#endif
	particles_any(d, i0, i1, wl);
}

/* ---- two threads ------------------------------------------------------------------------------
 */

/*
 * The second thread is a worker that lives as long as the model: started at its first step of
 * more than 2000 particles, stopped by tw_dem_free. The two hand work over through counters,
 * each on a cache line of its own: `go` (the caller has posted a job), `band` (the worker's
 * rows that reach the caller's band are in), `done` (the worker's part is finished). A waiter
 * spins a while (when the parts are balanced they end within microseconds of each other) and
 * then sleeps on the counter (a futex), which a poster wakes only when someone sleeps on it:
 * a step costs no system call when both threads keep their cores. How long it spins adapts,
 * as an adaptive mutex does: grown by a quarter each time the spin caught the post; when it
 * ended in a sleep, halved if the sleep was long (other work holds a core: spinning takes the
 * time the other thread needs; or the caller was away between steps) and doubled if the post
 * came soon (under a millisecond: a wake costs 70-600 µs here, a VM's idle core woken, and
 * halving then, as before, shrank the spin for good: the worker slept at every step). While
 * the waiter is being preempted (other programs want the cores) it spins less and halves on
 * every sleep, as before.
 */
struct handoff {
	_Alignas(64) atomic_uint seq;
	atomic_int sleeping;
	int spins;     /* the waiter's (one thread waits on each counter) */
	double work_s; /* done: the wall time the worker's part took */
	int waits, loaded; /* the waiter's: its waits; whether others took its core lately */
	long ivcsw;	   /* its involuntary context switches at the last look */
};

#define TW_SPINS	    20000 /* at most, pauses before a waiter sleeps (12 ns each: 240 µs) */
#define TW_SPINS_LOADED 4000  /* at most while other work takes the cores (48 µs) */
#define TW_SPINS_MIN	    64	  /* at least */
#define TW_SLEEP_SHORT 1e-3 /* s: a sleep shorter than this was a wait worth spinning through */

static inline void cpu_relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
	__builtin_ia32_pause();
#endif
}

static void handoff_post(struct handoff *h)
{
	atomic_fetch_add(&h->seq, 1);
	if (atomic_load(&h->sleeping)) {
#ifdef __linux__
		syscall(SYS_futex, (void *)&h->seq, FUTEX_WAKE_PRIVATE, 1, NULL, NULL, 0);
#endif
	}
}

/* Every 32 waits, whether the waiting thread was preempted twice or more since the last look
 * (other work wants the cores: spinning then holds a core another program could use, and
 * the thread waited for may be the one preempted). */
static void handoff_look_at_load(struct handoff *h)
{
#ifdef RUSAGE_THREAD
	struct rusage ru;

	if (++h->waits % 32 == 0 && getrusage(RUSAGE_THREAD, &ru) == 0) {
		h->loaded = ru.ru_nivcsw - h->ivcsw >= 2;
		h->ivcsw = ru.ru_nivcsw;
	}
#endif
}

/* Waits until the counter has moved from `seen`; returns its new value. */
static unsigned handoff_wait(struct handoff *h, unsigned seen)
{
	const int most = h->loaded ? TW_SPINS_LOADED : TW_SPINS;
	unsigned s;
	double t0;

	handoff_look_at_load(h);
	for (int k = 0; k < h->spins; k++) {
		s = atomic_load_explicit(&h->seq, memory_order_acquire);
		if (s != seen) {
			h->spins += h->spins / 4 + 1;
			h->spins = h->spins < most ? h->spins : most;
			return s;
		}
		cpu_relax();
	}
	atomic_store(&h->sleeping, 1);
	t0 = tc_wall_now();
	while ((s = atomic_load(&h->seq)) == seen) {
#ifdef __linux__
		syscall(SYS_futex, (void *)&h->seq, FUTEX_WAIT_PRIVATE, seen, NULL, NULL, 0);
#else
		sched_yield();
#endif
	}
	atomic_store(&h->sleeping, 0);
	t0 = tc_wall_now() - t0;
	/* woken soon: spinning longer would have caught it (doubled); a long wait (the other
	 * thread lost its core, or the caller was away between steps): give the core up sooner */
	if (t0 < TW_SLEEP_SHORT && !h->loaded)
		h->spins = 2 * h->spins < most ? 2 * h->spins : most;
	else
		h->spins = h->spins / 2 > TW_SPINS_MIN ? h->spins / 2 : TW_SPINS_MIN;
	return s;
}

enum pool_job { JOB_STEP = 1, JOB_ROWS, JOB_QUIT };

struct pool {
	struct handoff go, band, done;
	unsigned go_seen, band_seen, done_seen; /* the caller's */
	pthread_t th;
	struct tw_dem *d;
	enum pool_job job;
	struct rows *rows; /* JOB_ROWS: the worker's part of the neighbour list */
	int running;
};

static void wall_log_at(struct tw_dem *d, struct tw_wall_log *wl, int i0)
{
	wl->k = d->wall_k + 6 * (size_t)i0;
	wl->fn = d->wall_fn + 6 * (size_t)i0;
	wl->n = 0;
}

/* Rows and particles [i0, i1) block by block: a block's pairs, then its particles, while the
 * pairs' contacts are still in the cache. A particle's contacts are all in once the rows up to
 * its own are (its pairs are (i, j) with i <= j), and no later row reads it: it can move at
 * once. Particles below `hold` are left to be moved later; `band`, when given, is posted once
 * the rows up to `hold` are in. */
static void sweep(struct tw_dem *d, int i0, int i1, int hold, struct tw_wall_log *wl,
		  struct handoff *band)
{
	if (band && hold <= i0)
		handoff_post(band);
	for (int b0 = i0; b0 < i1; b0 += TW_BLK) {
		const int b1 = b0 + TW_BLK < i1 ? b0 + TW_BLK : i1;

		d->law(d, d->nb_start[b0], d->nb_start[b1]);
		if (b0 >= hold)
			particles(d, b0, b1, wl);
		if (band && b0 < hold && b1 >= hold)
			handoff_post(band);
	}
}

/* The worker's part of a step: the rows and particles [split, n), but for the band
 * [split, band_end), which the first part's rows also reach: the caller moves those once
 * both parts' pairs are in. Its wall log is kept on its own stack (the logs' counts are
 * written at every wall contact, and the two threads' would share a cache line in d). */
static void step_second(struct tw_dem *d, struct pool *p)
{
	struct tw_wall_log wl;

	const double t0 = tc_wall_now();

	wall_log_at(d, &wl, d->band_end);
	sweep(d, d->split, d->n, d->band_end, &wl, &p->band);
	d->wlog[2] = wl;
	p->done.work_s = tc_wall_now() - t0;
}

static void rows_job(struct tw_dem *d, struct rows *rw);

static void *pool_main(void *arg)
{
	struct pool *p = arg;
	unsigned seen = 0;

	for (;;) {
		seen = handoff_wait(&p->go, seen);
		if (p->job == JOB_QUIT)
			break;
		if (p->job == JOB_STEP)
			step_second(p->d, p);
		else
			rows_job(p->d, p->rows);
		handoff_post(&p->done);
	}
	return NULL;
}

static void pool_post(struct pool *p, enum pool_job job)
{
	p->job = job;
	handoff_post(&p->go);
}

static void pool_run_rows(struct pool *p, struct rows *rw)
{
	p->rows = rw;
	pool_post(p, JOB_ROWS);
}

static void pool_wait_done(struct pool *p)
{
	p->done_seen = handoff_wait(&p->done, p->done_seen);
}

static int pool_start(struct tw_dem *d)
{
	struct pool *p = aligned_alloc(64, (sizeof(*p) + 63) / 64 * 64);

	if (!p)
		return -ENOMEM;
	memset(p, 0, sizeof(*p));
	p->d = d;
	p->go.spins = p->band.spins = p->done.spins = TW_SPINS;
	if (pthread_create(&p->th, NULL, pool_main, p) != 0) {
		free(p);
		return -EAGAIN;
	}
	p->running = 1;
	d->pool = p;
	return 0;
}

static void pool_stop(struct tw_dem *d)
{
	struct pool *p = d->pool;

	if (!p)
		return;
	if (p->running) {
		pool_post(p, JOB_QUIT);
		pthread_join(p->th, NULL);
	}
	free(p);
	d->pool = NULL;
}

double tw_dem_step(struct tw_dem *d)
{
	double unb = 0, con = 0, ncon = 0, wf[6] = {0};
	struct pool *p;

	if (!d->pairs)
		d->pairs = pick_pairs();
	if (d->nthreads > 1 && !d->pool && d->n > 2000)
		pool_start(d);
	/* a particle has moved half the skin since the list was made (the last step saw it) */
	if (!d->nb_j || d->moved)
		if (tw_dem_neighbours(d) < 0)
			return NAN;
	d->law = pair_law(d);
	if (cap_marks(d) < 0)
		return NAN;
	p = d->pool;
	if (p) {
		struct tw_wall_log w0, w1;
		double t = tc_wall_now(), t0;

		pool_post(p, JOB_STEP);
		wall_log_at(d, &w0, 0);
		wall_log_at(d, &w1, d->split);
		sweep(d, 0, d->split, 0, &w0, NULL);
		t0 = tc_wall_now() - t; /* this part's time, not its waits */
		p->band_seen = handoff_wait(&p->band, p->band_seen);
		t = tc_wall_now();
		particles(d, d->split, d->band_end, &w1);
		t0 += tc_wall_now() - t;
		pool_wait_done(p);
		/* for the next split; not a step where one part took twice the other's time (a
		 * thread preempted: milliseconds) */
		if (t0 < 2 * p->done.work_s && p->done.work_s < 2 * t0) {
			d->part_time[0] += t0;
			d->part_time[1] += p->done.work_s;
			d->part_steps++;
		}
		d->wlog[0] = w0;
		d->wlog[1] = w1;
	} else {
		wall_log_at(d, &d->wlog[0], 0);
		d->wlog[1].n = d->wlog[2].n = 0;
		sweep(d, 0, d->n, 0, &d->wlog[0], NULL);
	}
	/* the sums in a fixed order: the walls' in particle order, the rest by blocks */
	for (int t = 0; t < 3; t++)
		for (int e = 0; e < d->wlog[t].n; e++)
			wf[d->wlog[t].k[e]] += d->wlog[t].fn[e];
	for (int b = 0; b < (d->n + TW_BLK - 1) / TW_BLK; b++) {
		con += d->blk[4 * b];
		ncon += d->blk[4 * b + 1];
		unb += d->blk[4 * b + 2];
		d->moved |= d->blk[4 * b + 3] > 0;
	}
	memcpy(d->wall_force, wf, sizeof(wf));
	d->steps++;
	d->ncontacts = (int)ncon;
	d->mean_unbal = unb / (3.0 * d->n);
	d->mean_contact = ncon > 0 ? con / ncon : 0;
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
