/*
 * twin_mc_solve.c - equilibrium of the continuum with Mohr–Coulomb gravel (`mc`) by Newton's
 * method on the exact residual: r(u) = f + Σ V Bcᵀ D (ε* + εp(u)) − K u, where εp(u) is the
 * plastic strain the return mapping (twin_mc.c) gives each gravel zone from its committed one
 * and its trial strain, and K the elastic stiffness with the supports in contact. That is the
 * equation the initial-strain iteration (u ← K⁻¹ (f + loads of εp(u)), tw_fd_solve's fixed
 * point) solves, so both converge to the same state; the fixed point contracts by only ~0.95 a
 * solve where the gravel yields along the interface (the sliding of the beam over it is nearly
 * free), Newton by its tangent.
 *
 * The tangent A = K − Σ V Bcᵀ (∂(σtrial − σ)/∂ε) Bc of each yielding zone (the consistent
 * tangent of the return, by differences: unsymmetric, the flow being non-associated) is not
 * factored: each Newton correction A δ = r is solved by GCR (generalised conjugate residuals)
 * preconditioned by the elastic factor, one solve a GCR iteration, and the GCR's search
 * directions are kept from one Newton iteration and one step to the next (their images
 * recomputed for the new tangent, which costs no solve): the slow modes (the interface's
 * sliding) are found once and then removed from each new residual without a solve.
 */
#include "twin_internal.h"

#include <stdlib.h>
#include <string.h>

#define MC_KEEP	 40   /* recycled search directions */
#define MC_INNER 1e-1 /* each Newton correction's GCR: to this fraction of its residual */
#define MC_FD_H	 1e-7 /* the tangent's difference step, relative to the zone's strain */

struct tw_mc_work {
	int n, m;	  /* equations; directions kept */
	double *p, *kp, *q; /* MC_KEEP × n: directions, K times them, A times them (orthonormal) */
	double *T;	  /* per zone: 36, ∂(σtrial − σ)/∂ε of the yielding ones */
	double *ds;	  /* per zone: 6, σtrial − σ */
	unsigned char *yl; /* per zone: yielding at the last residual */
	unsigned char *ty; /* per zone: yielding in the tangent (T) */
	int have_tangent;
	unsigned char *sup0; /* the supports' state before an update */
	double *r, *x, *u0, *rhs0;
	int solves, toggles;
};

void tw_mc_work_free(struct tw_mc_work *w)
{
	if (!w)
		return;
	free(w->p);
	free(w->kp);
	free(w->q);
	free(w->T);
	free(w->ds);
	free(w->yl);
	free(w->ty);
	free(w->sup0);
	free(w->r);
	free(w->x);
	free(w->u0);
	free(w->rhs0);
	free(w);
}

static struct tw_mc_work *work_alloc(const struct tw_fd *fd)
{
	struct tw_mc_work *w = calloc(1, sizeof(*w));
	size_t n = (size_t)fd->neq, nz = (size_t)fd->nzone;

	if (!w)
		return NULL;
	w->n = fd->neq;
	w->p = malloc(MC_KEEP * n * sizeof(double));
	w->kp = malloc(MC_KEEP * n * sizeof(double));
	w->q = malloc(MC_KEEP * n * sizeof(double));
	w->T = calloc(36 * nz, sizeof(double));
	w->ds = calloc(6 * nz, sizeof(double));
	w->yl = calloc(nz, 1);
	w->ty = calloc(nz, 1);
	w->sup0 = calloc((size_t)fd->nsup + 1, 1);
	w->r = malloc(n * sizeof(double));
	w->x = malloc(n * sizeof(double));
	w->u0 = malloc(n * sizeof(double));
	w->rhs0 = malloc(n * sizeof(double));
	if (!w->p || !w->kp || !w->q || !w->T || !w->ds || !w->yl || !w->ty || !w->sup0 || !w->r || !w->x ||
	    !w->u0 || !w->rhs0) {
		tw_mc_work_free(w);
		return NULL;
	}
	return w;
}

static double dot(const double *a, const double *b, int n)
{
	double s = 0;

	for (int i = 0; i < n; i++)
		s += a[i] * b[i];
	return s;
}

static void axpy(double a, const double *x, double *y, int n)
{
	for (int i = 0; i < n; i++)
		y[i] += a * x[i];
}

static double mean_abs(const double *v, int n)
{
	double s = 0;

	for (int i = 0; i < n; i++)
		s += fabs(v[i]);
	return n ? s / n : 0;
}

/* The zone's strain from a displacement vector v (its mean, as tw_fd_zone_strain). */
static void zone_strain_of(const struct tw_fd *fd, int z, const double *v, double e[6])
{
	const struct tw_elastic *el = &fd->el[fd->zmat[z]];
	double ue[24];

	for (int a = 0; a < 24; a++) {
		int ea = fd->eq[3 * fd->zn[z][a / 3] + a % 3];
		ue[a] = ea < 0 ? 0 : v[ea];
	}
	for (int i = 0; i < 6; i++) {
		double s = 0;
		for (int a = 0; a < 24; a++)
			s += el->Bc[i][a] * ue[a];
		e[i] = s;
	}
}

/* f += k V Bcᵀ s: the nodal forces of a stress s (6) over the zone. */
static void zone_force(const struct tw_fd *fd, int z, const double s[6], double k, double *f)
{
	const struct tw_elastic *el = &fd->el[fd->zmat[z]];

	for (int a = 0; a < 24; a++) {
		int ea = fd->eq[3 * fd->zn[z][a / 3] + a % 3];
		double v = 0;

		if (ea < 0)
			continue;
		for (int i = 0; i < 6; i++)
			v += el->Bc[i][a] * s[i];
		f[ea] += k * v * el->V;
	}
}

/* σtrial − σ for an elastic strain e (from the committed plastic strain); 1 if it yields. */
static int stress_drop(const struct tw_fd *fd, const struct tw_elastic *el, const double e[6],
		       double ds[6])
{
	double s[6], st[6];

	for (int i = 0; i < 6; i++) {
		s[i] = 0;
		for (int k = 0; k < 6; k++)
			s[i] += el->D[i][k] * e[k];
		st[i] = s[i];
	}
	if (!tw_mc_return(s, fd->mc_G, fd->mc_K, fd->mc_phi, fd->mc_c, fd->mc_t)) {
		memset(ds, 0, 6 * sizeof(double));
		return 0;
	}
	for (int i = 0; i < 6; i++)
		ds[i] = st[i] - s[i];
	return 1;
}

/* The gravel zones' stress drops at fd->u and, if `tangent`, their derivatives; the number of
 * yielding zones. */
static int zone_returns(struct tw_fd *fd, struct tw_mc_work *w, int tangent)
{
	int ny = 0;

	for (int z = 0; z < fd->nzone; z++) {
		const struct tw_elastic *el = &fd->el[fd->zmat[z]];
		const double *po = fd->ep_old + 6 * z;
		double e[6], scale = 0;

		w->yl[z] = 0;
		if (tangent)
			w->ty[z] = 0;
		if (fd->zmat[z] != 1)
			continue;
		tw_fd_zone_strain(fd, z, e);
		for (int i = 0; i < 6; i++) {
			e[i] -= po[i] + fd->xeig[6 * z + i] + (i < 3 ? fd->eps[z] : 0);
			scale = fmax(scale, fabs(e[i]));
		}
		w->yl[z] = (unsigned char)stress_drop(fd, el, e, w->ds + 6 * z);
		if (!w->yl[z])
			continue;
		ny++;
		if (!tangent)
			continue;
		w->ty[z] = 1;
		for (int j = 0; j < 6; j++) {
			double ej[6], dj[6], h = MC_FD_H * (scale + 1e-9);

			memcpy(ej, e, sizeof(ej));
			ej[j] += h;
			stress_drop(fd, el, ej, dj);
			for (int i = 0; i < 6; i++)
				w->T[36 * z + 6 * i + j] = (dj[i] - w->ds[6 * z + i]) / h;
		}
	}
	return ny;
}

/* y := the yielding zones' part of the tangent times v: Σ V Bcᵀ T Bc v (to subtract from K v). */
static void plastic_apply(const struct tw_fd *fd, const struct tw_mc_work *w, const double *v,
			  double *y)
{
	memset(y, 0, (size_t)fd->neq * sizeof(double));
	for (int z = 0; z < fd->nzone; z++) {
		double e[6], s[6];
		const double *T = w->T + 36 * z;

		if (!w->ty[z])
			continue;
		zone_strain_of(fd, z, v, e);
		for (int i = 0; i < 6; i++) {
			s[i] = 0;
			for (int j = 0; j < 6; j++)
				s[i] += T[6 * i + j] * e[j];
		}
		zone_force(fd, z, s, 1.0, y);
	}
}

/* r := rhs0 + Σ V Bcᵀ (σtrial − σ) − K u at fd->u (zone_returns done). */
static void residual(struct tw_fd *fd, struct tw_mc_work *w)
{
	tw_sp_matvec(&fd->sp, fd->u, w->r);
	for (int n = 0; n < fd->neq; n++)
		w->r[n] = w->rhs0[n] - w->r[n];
	for (int z = 0; z < fd->nzone; z++)
		if (w->yl[z])
			zone_force(fd, z, w->ds + 6 * z, 1.0, w->r);
}

/* The kept directions' images under the new tangent, orthonormalised (modified Gram–Schmidt,
 * carried along to the directions and their K images); those that lost their independence
 * are dropped. */
static void recycle(const struct tw_fd *fd, struct tw_mc_work *w)
{
	int n = w->n, k = 0;

	for (int i = 0; i < w->m; i++) {
		double *p = w->p + (size_t)k * n, *kp = w->kp + (size_t)k * n, *q = w->q + (size_t)k * n;
		double nrm0, nrm;

		if (k != i) {
			memcpy(p, w->p + (size_t)i * n, (size_t)n * sizeof(double));
			memcpy(kp, w->kp + (size_t)i * n, (size_t)n * sizeof(double));
		}
		plastic_apply(fd, w, p, q);
		for (int e = 0; e < n; e++)
			q[e] = kp[e] - q[e];
		nrm0 = sqrt(dot(q, q, n));
		for (int j = 0; j < k; j++) {
			const double *qj = w->q + (size_t)j * n;
			double b = dot(qj, q, n);

			axpy(-b, qj, q, n);
			axpy(-b, w->p + (size_t)j * n, p, n);
			axpy(-b, w->kp + (size_t)j * n, kp, n);
		}
		nrm = sqrt(dot(q, q, n));
		if (!(nrm > 1e-8 * nrm0))
			continue;
		for (int e = 0; e < n; e++) {
			p[e] /= nrm;
			kp[e] /= nrm;
			q[e] /= nrm;
		}
		k++;
	}
	w->m = k;
}

/* The supports' contact from fd->u (rank-one changes of the factor), the kept directions' K
 * images following; 1 if any changed, negative on error. */
static int supports(struct tw_fd *fd, struct tw_mc_work *w)
{
	int ch;

	if (!fd->nsup)
		return 0;
	memcpy(w->sup0, fd->sup_on, (size_t)fd->nsup);
	ch = tw_fd_update_support(fd);
	if (ch <= 0)
		return ch;
	for (int s = 0; s < fd->nsup; s++) {
		double dk;
		int e = fd->sup_eq[s];

		if (fd->sup_on[s] == w->sup0[s])
			continue;
		w->toggles++;
		dk = fd->sup_on[s] ? fd->k_pen : -fd->k_pen;
		for (int i = 0; i < w->m; i++)
			w->kp[(size_t)i * w->n + e] += dk * w->p[(size_t)i * w->n + e];
	}
	return 1;
}

/* δ with A δ ≈ r (GCR, elastic-factor preconditioned, the kept directions first) into w->x;
 * w->r becomes the linear residual. Returns solves or a negative error. */
static int correction(struct tw_fd *fd, struct tw_mc_work *w, double eta, int max_solves)
{
	int n = w->n, solves = 0;
	double r0 = sqrt(dot(w->r, w->r, n));

	memset(w->x, 0, (size_t)n * sizeof(double));
	for (int i = 0; i < w->m; i++) {
		double a = dot(w->q + (size_t)i * n, w->r, n);

		axpy(a, w->p + (size_t)i * n, w->x, n);
		axpy(-a, w->q + (size_t)i * n, w->r, n);
	}
	while (sqrt(dot(w->r, w->r, n)) > eta * r0 && solves < max_solves) {
		double *p, *kp, *q, nrm, a;
		int rc;

		if (w->m == MC_KEEP) {
			/* full: keep the newer half (the older are in the newer's span mostly) */
			int h = MC_KEEP / 2;

			memmove(w->p, w->p + (size_t)h * n, (size_t)(MC_KEEP - h) * n * sizeof(double));
			memmove(w->kp, w->kp + (size_t)h * n,
				(size_t)(MC_KEEP - h) * n * sizeof(double));
			memmove(w->q, w->q + (size_t)h * n, (size_t)(MC_KEEP - h) * n * sizeof(double));
			w->m = MC_KEEP - h;
		}
		p = w->p + (size_t)w->m * n;
		kp = w->kp + (size_t)w->m * n;
		q = w->q + (size_t)w->m * n;
		rc = tw_sp_solve(&fd->sp, w->r, p);
		if (rc < 0)
			return rc;
		solves++;
		tw_sp_matvec(&fd->sp, p, kp);
		plastic_apply(fd, w, p, q);
		for (int e = 0; e < n; e++)
			q[e] = kp[e] - q[e];
		for (int j = 0; j < w->m; j++) {
			const double *qj = w->q + (size_t)j * n;
			double b = dot(qj, q, n);

			axpy(-b, qj, q, n);
			axpy(-b, w->p + (size_t)j * n, p, n);
			axpy(-b, w->kp + (size_t)j * n, kp, n);
		}
		nrm = sqrt(dot(q, q, n));
		if (!(nrm > 0))
			break;
		for (int e = 0; e < n; e++) {
			p[e] /= nrm;
			kp[e] /= nrm;
			q[e] /= nrm;
		}
		a = dot(q, w->r, n);
		axpy(a, p, w->x, n);
		axpy(-a, q, w->r, n);
		w->m++;
	}
	return solves;
}

/* fd->u := u0 + λ x: its residual's 2-norm (zone_returns and residual at it). */
static double trial(struct tw_fd *fd, struct tw_mc_work *w, double lam)
{
	for (int n = 0; n < fd->neq; n++)
		fd->u[n] = w->u0[n] + lam * w->x[n];
	zone_returns(fd, w, 0);
	residual(fd, w);
	return sqrt(dot(w->r, w->r, fd->neq));
}

int tw_mc_solve(struct tw_fd *fd, double tol, int max_iter)
{
	struct tw_mc_work *w = fd->mcw;
	double app, res = 0;
	int rc = 0, solves = 0, it;

	if (!w) {
		w = fd->mcw = work_alloc(fd);
		if (!w)
			return tc_err(-ENOMEM, "twin: out of memory for the Mohr–Coulomb solver");
	}
	/* the load with the committed plastic strains */
	memcpy(fd->ep, fd->ep_old, (size_t)fd->nzone * 6 * sizeof(double));
	tw_fd_rhs(fd);
	memcpy(w->rhs0, fd->rhs, (size_t)fd->neq * sizeof(double));
	app = mean_abs(w->rhs0, fd->neq);
	for (it = 0;; it++) {
		int ch = supports(fd, w), ny;
		double r0, lam = 1;

		if (ch < 0)
			return tc_err(-EDOM, "twin: factor update failed");
		/* the first correction of a step on the last step's tangent: at the new load and
		 * the old displacements the gravel has not yielded yet */
		ny = zone_returns(fd, w, it > 0 || !w->have_tangent);
		w->have_tangent = 1;
		residual(fd, w);
		res = mean_abs(w->r, fd->neq);
		r0 = sqrt(dot(w->r, w->r, fd->neq));
		if (getenv("TCRIG_TWIN_DEBUG"))
			fprintf(stderr, "twin: mc newton %d: %d yielding, ratio %.3g, %d kept, %d toggles\n", it,
				ny, res / app, w->m, w->toggles);
		if ((res <= tol * app && !ch) || solves >= max_iter)
			break;
		recycle(fd, w);
		rc = correction(fd, w, MC_INNER, max_iter - solves);
		if (rc < 0)
			return rc;
		solves += rc;
		/* backtracking on the residual (no solve: the returns and a product with K) */
		memcpy(w->u0, fd->u, (size_t)fd->neq * sizeof(double));
		{
			double rl = 0;
			int k;
			for (k = 0; k < 8; k++, lam *= 0.5)
				if ((rl = trial(fd, w, lam)) < (1 - 1e-4 * lam) * r0)
					break;
			if (getenv("TCRIG_TWIN_DEBUG"))
				fprintf(stderr, "   solves %d lam %g  r %g -> %g  lin %g\n", rc, lam, r0, rl, 0.0);
		}
	}
	/* commit the plastic strains of the state reached */
	fd->nyield = 0;
	for (int z = 0; z < fd->nzone; z++) {
		double *ep = fd->ep + 6 * z;
		const struct tw_elastic *el = &fd->el[fd->zmat[z]];
		const double *ds = w->ds + 6 * z;
		double tr, E = el->E, nu = el->nu, G = E / (2 * (1 + nu));

		fd->yield[z] = w->yl[z];
		if (!w->yl[z])
			continue;
		fd->nyield++;
		tr = ds[0] + ds[1] + ds[2];
		for (int i = 0; i < 3; i++)
			ep[i] += ((1 + nu) * ds[i] - nu * tr) / E;
		for (int i = 3; i < 6; i++)
			ep[i] += ds[i] / G;
	}
	memcpy(fd->ep_old, fd->ep, (size_t)fd->nzone * 6 * sizeof(double));
	w->solves += solves;
	return solves > 0 ? solves : 1;
}
