/*
 * twin_interlayer.c - the study's interlayer resolved: bonded spheres of 0.5–1.0 mm between the
 * beam's bottom face (a rigid plate) and a gravel particle, and the patch test of the DEM
 * composite's coarse-grained bond (twin_dem_couple.c, tw_demc_coarse_bond) against it.
 *
 * Physics (SI units throughout: m, N, Pa, rad):
 *  - Spheres, each with three translations and three rotations, between two rigid bodies (the
 *    top: the face, a plane; the bottom: the gravel particle, a sphere, or a second plate for
 *    the closed-form tests) whose motions are prescribed.
 *  - Each bond is PFC's linear parallel bond: a parallel bond of radius R̄ (the smaller of the
 *    two radii; a sphere's own on a plate), area A = π R̄², I = π R̄⁴/4, J = π R̄⁴/2, normal
 *    stiffness per area kn̄ = Ē/L and shear ks̄ = kn̄/(kn/ks), L = R1 + R2 for two spheres (the
 *    gravel particle included) and R1 on a plate (PFC's deformability method). It carries the
 *    force kn̄ A δn, ks̄ A δs, the bending moment kn̄ I Δθb and the twist ks̄ J Δθt of the
 *    relative displacement δ of the contact point and relative rotation Δθ. Beside it the linear
 *    contact, kn = E A / L, ks = kn/(kn/ks), acts only while the contact is closed: the layer
 *    at rest carries the beam's weight (about 1 kPa against bonds of 100 MPa), so any tension
 *    opens it, and its shear is frictional with next to no normal force, so it is left out
 *    (a closed contact's normal part is kept; its friction, μ Fn, is not).
 *  - A bond breaks when its largest normal stress F/A + |Mb| R̄/I (tension positive) reaches the
 *    tensile strength or its shear stress |Fs|/A + |Mt| R̄/J the shear strength; a broken bond
 *    leaves its linear contact (compression only, no friction): after the peak in tension or
 *    in shear there is no normal force for friction to act on, so what is dropped is the post-
 *    peak's friction only.
 *  - Solution: small displacements; the stiffness of the bonded network is assembled and
 *    factored with CHOLMOD (twin_sparse.c) for each state of the bonds. Loading is by the
 *    top body's motion, scaled from zero: every bond's stresses are positively homogeneous in
 *    the scale, so the scale at which the next bond breaks is found exactly, the bond broken,
 *    the network refactored, and again (event by event: the quasi-static limit of a
 *    displacement-controlled test); the closed contacts form an active set, iterated to a fixed
 *    point at each state.
 *  - The patch (tw_il_patch_run): one gravel particle of radius R whose top lies a gap g below
 *    the face, under a coat of thickness t (interlayer.thickness_mm). The coat is one sphere
 *    thick (t up to the largest sphere, 1.0 mm): each sphere touches both the face and the
 *    particle, its diameter the local gap there, 0.5 mm to min(t, 1.0 mm); they are placed
 *    greedily from the particle's axis outwards on a fine plan grid, each where it overlaps
 *    none placed, which packs them as densely as non-overlapping spheres go (the study's
 *    porosity 0.01 is that of PFC's overlapping `ball distribute`, which no packing of rigid
 *    spheres reaches). Beyond the particle's reach the coat goes on for two of its largest
 *    spheres, on the face and bonded to it and to their neighbours (a free edge would hold the
 *    edge's spheres less against rotation than the layer does). Neighbours within 10 % of the
 *    smaller radius of each other are bonded (a bond gap tolerance, as PFC's bond
 *    installation has).
 *  - The mean field (tw_il_mean_field, the DEM composite's coarse-grained bond): over the
 *    annulus of the cap where a bridging sphere fits, one sphere at a time, held by its bonds
 *    to the face and the particle and, against rotation, by springs standing for its lateral
 *    neighbours' bonds; summed at the layer's plan cover (IL_COVER) and, for the strengths, as
 *    a bundle of brittle members. tw_il_patch_gaps compares the two.
 *  - Loads: tension and compression (the face's normal motion), shear (tangential), rocking
 *    (the particle's rotation about its top point, and about its centre). Compression gives
 *    the stiffness only: the broken bonds' contacts carry on, and there is no peak.
 */
#include "twin_interlayer.h"

#include "twin_dem_couple.h"

#include <stdlib.h>
#include <string.h>

#define IL_BOND_GAP 0.1	   /* bond installation: gaps up to this fraction of the smaller radius */
#define IL_GRID	    0.01   /* the placement's plan grid, as a fraction of the largest diameter */
#define IL_DMIN	    0.5e-3 /* the coat's spheres: 0.5 to 1.0 mm across */
#define IL_DMAX	    1.0e-3
#define IL_SKIRT    2.0 /* the coat beyond the particle's reach: this many of its largest spheres */
/* The monolayer's fabric in the mean field: the fraction of the plan area of a particle's reach
 * its spheres cover, and a sphere's lateral bonds. Measured on the greedy patch (R 4.75 mm, gap
 * 0.5 mm: 0.80, 3.7 bonds); the cover raised to 0.86, which puts the mean over the gaps of the
 * normal and shear stiffness of both patch particles (9.5 and 19 mm) between −7 % and +4 % of
 * the resolved layer's (docs/twin-dem.md, the interlayer). */
#ifndef IL_COVER
#define IL_COVER 0.86
#endif
#ifndef IL_Z
#define IL_Z 3.7
#endif

void tw_il_init(struct tw_il_net *net, const struct tw_il_mat *mat)
{
	memset(net, 0, sizeof(*net));
	net->mat = *mat;
}

void tw_il_free(struct tw_il_net *net)
{
	if (net->sp) {
		tw_sp_free(net->sp);
		free(net->sp);
	}
	free(net->x);
	free(net->r);
	free(net->b);
	memset(net, 0, sizeof(*net));
}

int tw_il_add_sphere(struct tw_il_net *net, const double x[3], double r)
{
	if (net->n == net->ncap) {
		int cap = net->ncap ? 2 * net->ncap : 64;
		double *nx = realloc(net->x, (size_t)cap * 3 * sizeof(double)), *nr;

		if (!nx)
			return -ENOMEM;
		net->x = nx;
		nr = realloc(net->r, (size_t)cap * sizeof(double));
		if (!nr)
			return -ENOMEM;
		net->r = nr;
		net->ncap = cap;
	}
	memcpy(&net->x[3 * net->n], x, 3 * sizeof(double));
	net->r[net->n] = r;
	return net->n++;
}

int tw_il_add_bond(struct tw_il_net *net, int i, int j, const double n[3], const double xc[3],
		   double rb, double L)
{
	struct tw_il_bond *b;

	if (net->nb == net->bcap) {
		int cap = net->bcap ? 2 * net->bcap : 128;
		struct tw_il_bond *nb = realloc(net->b, (size_t)cap * sizeof(*nb));

		if (!nb)
			return -ENOMEM;
		net->b = nb;
		net->bcap = cap;
	}
	b = &net->b[net->nb];
	memset(b, 0, sizeof(*b));
	b->i = i;
	b->j = j;
	memcpy(b->n, n, sizeof(b->n));
	memcpy(b->xc, xc, sizeof(b->xc));
	b->rb = rb;
	b->L = L;
	b->intact = 1;
	return net->nb++;
}

int tw_il_bond_spheres(struct tw_il_net *net, int i, int j)
{
	double n[3], xc[3], d = 0, gap;
	double ri = net->r[i], rj = net->r[j];

	for (int k = 0; k < 3; k++) {
		n[k] = net->x[3 * j + k] - net->x[3 * i + k];
		d += n[k] * n[k];
	}
	d = sqrt(d);
	gap = d - ri - rj;
	for (int k = 0; k < 3; k++) {
		n[k] /= d;
		xc[k] = net->x[3 * i + k] + (ri + gap / 2) * n[k];
	}
	return tw_il_add_bond(net, i, j, n, xc, ri < rj ? ri : rj, ri + rj);
}

/* ---- one bond's kinematics and stiffness ----------------------------------------------------- */

/* The position an end's motion is about: a sphere's centre or a body's reference point. */
static const double *end_pos(const struct tw_il_net *net, int e)
{
	return e >= 0 ? &net->x[3 * e] : net->ref[e == TW_IL_TOP ? 0 : 1];
}

/* The first of an end's six dofs in the whole vector (spheres', then the top's, the bottom's). */
static int end_dof(const struct tw_il_net *net, int e)
{
	return e >= 0 ? 6 * e : 6 * net->n + (e == TW_IL_TOP ? 0 : 6);
}

/* δ = Bt q and Δθ = Br q over the two ends' twelve dofs q: δ the motion of j's side of the
 * contact point relative to i's, Δθ j's rotation relative to i's. */
static void bond_B(const struct tw_il_net *net, const struct tw_il_bond *b, double Bt[3][12],
		   double Br[3][12])
{
	const double *pi = end_pos(net, b->i), *pj = end_pos(net, b->j);
	double a[2][3];

	memset(Bt, 0, sizeof(double) * 36);
	memset(Br, 0, sizeof(double) * 36);
	for (int k = 0; k < 3; k++) {
		a[0][k] = b->xc[k] - pi[k];
		a[1][k] = b->xc[k] - pj[k];
	}
	for (int e = 0; e < 2; e++) {
		double s = e ? 1 : -1; /* δ = (u + θ × a)_j − (u + θ × a)_i */
		const double *v = a[e];
		int o = 6 * e;

		for (int k = 0; k < 3; k++) {
			Bt[k][o + k] = s;
			Br[k][o + 3 + k] = s;
		}
		/* θ × a = −[a]× θ */
		Bt[0][o + 4] = s * v[2], Bt[0][o + 5] = -s * v[1];
		Bt[1][o + 3] = -s * v[2], Bt[1][o + 5] = s * v[0];
		Bt[2][o + 3] = s * v[1], Bt[2][o + 4] = -s * v[0];
	}
}

struct bond_k {
	double kn, ks, kb, kt;	   /* the tensors' normal and shear parts: force and moment */
	double knb, ksb, kbb, ktb; /* the parallel bond's alone, for its stresses */
	double A, I, J;
};

static void bond_stiffness(const struct tw_il_net *net, const struct tw_il_bond *b,
			   struct bond_k *k)
{
	const struct tw_il_mat *m = &net->mat;
	double r2 = b->rb * b->rb;

	k->A = M_PI * r2;
	k->I = M_PI * r2 * r2 / 4;
	k->J = M_PI * r2 * r2 / 2;
	k->knb = m->Eb * k->A / b->L;
	k->ksb = k->knb / m->kappa;
	k->kbb = m->Eb * k->I / b->L;
	k->ktb = m->Eb / m->kappa * k->J / b->L;
	k->kn = k->ks = k->kb = k->kt = 0;
	if (b->intact) {
		k->kn = k->knb, k->ks = k->ksb, k->kb = k->kbb, k->kt = k->ktb;
	}
	if (b->lin)
		k->kn += m->Ec * k->A / b->L;
}

/* The 12 × 12 stiffness of a bond: Btᵀ Ct Bt + Brᵀ Cr Br, C = k_n n nᵀ + k_s (I − n nᵀ). */
static void bond_K(const struct tw_il_net *net, const struct tw_il_bond *b, double K[12][12])
{
	double Bt[3][12], Br[3][12], Ct[3][3], Cr[3][3];
	struct bond_k k;

	bond_B(net, b, Bt, Br);
	bond_stiffness(net, b, &k);
	for (int p = 0; p < 3; p++)
		for (int q = 0; q < 3; q++) {
			double nn = b->n[p] * b->n[q], d = p == q;
			Ct[p][q] = k.kn * nn + k.ks * (d - nn);
			Cr[p][q] = k.kt * nn + k.kb * (d - nn);
		}
	double CBt[3][12], CBr[3][12];

	for (int a = 0; a < 3; a++)
		for (int q = 0; q < 12; q++) {
			CBt[a][q] = Ct[a][0] * Bt[0][q] + Ct[a][1] * Bt[1][q] + Ct[a][2] * Bt[2][q];
			CBr[a][q] = Cr[a][0] * Br[0][q] + Cr[a][1] * Br[1][q] + Cr[a][2] * Br[2][q];
		}
	for (int p = 0; p < 12; p++)
		for (int q = 0; q < 12; q++)
			K[p][q] = Bt[0][p] * CBt[0][q] + Bt[1][p] * CBt[1][q] +
				  Bt[2][p] * CBt[2][q] + Br[0][p] * CBr[0][q] +
				  Br[1][p] * CBr[1][q] + Br[2][p] * CBr[2][q];
}

/* The whole motion vector: the spheres' dofs from u, the bodies' from the motion. */
static double dof_value(const struct tw_il_net *net, const double *u, const struct tw_il_motion *m,
			int d)
{
	if (d < 6 * net->n)
		return u ? u[d] : 0;
	d -= 6 * net->n;
	return d < 6 ? m->top[d] : m->bot[d - 6];
}

/* A bond's relative motion δ and Δθ. */
static void bond_motion(const struct tw_il_net *net, const struct tw_il_bond *b, const double *u,
			const struct tw_il_motion *m, double dl[3], double dr[3])
{
	double Bt[3][12], Br[3][12], q[12];
	int d0[2] = {end_dof(net, b->i), end_dof(net, b->j)};

	bond_B(net, b, Bt, Br);
	for (int e = 0; e < 2; e++)
		for (int k = 0; k < 6; k++)
			q[6 * e + k] = dof_value(net, u, m, d0[e] + k);
	for (int a = 0; a < 3; a++) {
		dl[a] = dr[a] = 0;
		for (int p = 0; p < 12; p++) {
			dl[a] += Bt[a][p] * q[p];
			dr[a] += Br[a][p] * q[p];
		}
	}
}

static void split(const double v[3], const double n[3], double *vn, double vs[3])
{
	*vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
	for (int k = 0; k < 3; k++)
		vs[k] = v[k] - *vn * n[k];
}

static double norm3(const double v[3])
{
	return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

/* The parallel bond's normal (tension positive) and shear stresses at the motion. */
static void bond_stress(const struct tw_il_net *net, const struct tw_il_bond *b, const double *u,
			const struct tw_il_motion *m, double *sigma, double *tau)
{
	double dl[3], dr[3], dn, ds[3], rn, rs[3];
	struct bond_k k;

	bond_motion(net, b, u, m, dl, dr);
	bond_stiffness(net, b, &k);
	split(dl, b->n, &dn, ds);
	split(dr, b->n, &rn, rs);
	*sigma = k.knb * dn / k.A + k.kbb * norm3(rs) * b->rb / k.I;
	*tau = k.ksb * norm3(ds) / k.A + k.ktb * fabs(rn) * b->rb / k.J;
}

/* ---- the network's solve -----------------------------------------------------------------------
 */

/* Gaussian elimination with partial pivoting of a small dense system (n ≤ 12), in place. */
static int dense_solve(int n, double A[12][12], double *b)
{
	for (int c = 0; c < n; c++) {
		int p = c;
		for (int r = c + 1; r < n; r++)
			if (fabs(A[r][c]) > fabs(A[p][c]))
				p = r;
		if (!(fabs(A[p][c]) > 0))
			return tc_err(-EDOM, "twin: the interlayer's sphere is not held");
		for (int k = 0; k < n; k++) {
			double t = A[c][k];
			A[c][k] = A[p][k], A[p][k] = t;
		}
		{
			double t = b[c];
			b[c] = b[p], b[p] = t;
		}
		for (int r = c + 1; r < n; r++) {
			double f = A[r][c] / A[c][c];
			for (int k = c; k < n; k++)
				A[r][k] -= f * A[c][k];
			b[r] -= f * b[c];
		}
	}
	for (int c = n - 1; c >= 0; c--) {
		for (int k = c + 1; k < n; k++)
			b[c] -= A[c][k] * b[k];
		b[c] /= A[c][c];
	}
	return 0;
}

/* One sphere or two: the dense system, no sparse factor (the mean field's thousands of
 * single-sphere solves). */
static int assemble_solve_dense(struct tw_il_net *net, const struct tw_il_motion *m, double *u)
{
	int nf = 6 * net->n;
	double A[12][12] = {{0}}, rhs[12] = {0};

	for (int e = 0; e < net->nb; e++) {
		double K[12][12];
		int d[12];
		const struct tw_il_bond *b = &net->b[e];

		bond_K(net, b, K);
		for (int k = 0; k < 6; k++) {
			d[k] = end_dof(net, b->i) + k;
			d[6 + k] = end_dof(net, b->j) + k;
		}
		for (int p = 0; p < 12; p++) {
			if (d[p] >= nf)
				continue;
			for (int q = 0; q < 12; q++) {
				if (d[q] >= nf)
					rhs[d[p]] -= K[p][q] * dof_value(net, NULL, m, d[q]);
				else
					A[d[p]][d[q]] += K[p][q];
			}
		}
	}
	for (int i = 0; i < net->n; i++)
		for (int k = 0; k < 3; k++)
			A[6 * i + 3 + k][6 * i + 3 + k] += net->kground[k];
	if (dense_solve(nf, A, rhs) < 0)
		return -EDOM;
	memcpy(u, rhs, (size_t)nf * sizeof(double));
	return 0;
}

/* Factors the network's matrix from its triplets: analysed once for the network's pattern
 * (every bond's entries, a broken one's as zeros), refactored with new values as bonds break. */
static int factor(struct tw_il_net *net, const struct tw_trip *tr)
{
	struct tw_sparse *s = net->sp;
	int nf = 6 * net->n, rc;

	if (s && (net->sp_n != net->n || net->sp_nb != net->nb)) {
		tw_sp_free(s);
		free(s);
		s = net->sp = NULL;
	}
	if (!s) {
		s = net->sp = calloc(1, sizeof(*s));
		if (!s)
			return -ENOMEM;
		rc = tw_sp_init(s);
		if (rc >= 0)
			rc = tw_sp_build(s, nf, tr->r, tr->c, tr->v, tr->n);
		if (rc < 0) {
			tw_sp_free(s);
			free(s);
			net->sp = NULL;
			return rc;
		}
		net->sp_n = net->n;
		net->sp_nb = net->nb;
	} else {
		cholmod_triplet *T = cholmod_allocate_triplet((size_t)nf, (size_t)nf, tr->n, 1,
							      CHOLMOD_REAL, &s->cm);
		if (!T)
			return -ENOMEM;
		memcpy(T->i, tr->r, tr->n * sizeof(int));
		memcpy(T->j, tr->c, tr->n * sizeof(int));
		memcpy(T->x, tr->v, tr->n * sizeof(double));
		T->nnz = tr->n;
		cholmod_free_sparse(&s->A, &s->cm);
		s->A = cholmod_triplet_to_sparse(T, tr->n, &s->cm);
		cholmod_free_triplet(&T, &s->cm);
		if (!s->A)
			return -ENOMEM;
	}
	return tw_sp_factor(s);
}

static int assemble_solve(struct tw_il_net *net, const struct tw_il_motion *m, double *u)
{
	int nf = 6 * net->n, rc = 0;
	struct tw_trip tr = {0};
	double *rhs, kmean = 0;

	if (net->n <= 2)
		return assemble_solve_dense(net, m, u);
	rhs = calloc((size_t)nf + 1, sizeof(double));
	if (!rhs)
		return -ENOMEM;
	for (int e = 0; e < net->nb && rc >= 0; e++) {
		double K[12][12];
		int d[12];
		const struct tw_il_bond *b = &net->b[e];

		bond_K(net, b, K);
		kmean += K[0][0] + K[1][1] + K[2][2];
		for (int k = 0; k < 6; k++) {
			d[k] = end_dof(net, b->i) + k;
			d[6 + k] = end_dof(net, b->j) + k;
		}
		for (int p = 0; p < 12 && rc >= 0; p++) {
			if (d[p] >= nf)
				continue;
			for (int q = 0; q < 12 && rc >= 0; q++) {
				if (d[q] >= nf)
					rhs[d[p]] -= K[p][q] * dof_value(net, NULL, m, d[q]);
				else if (d[q] >= d[p])
					rc = tw_trip_add(&tr, d[p], d[q], K[p][q]);
			}
		}
	}
	/* a little on every dof: a sphere whose bonds have all broken stays where it is */
	kmean = 1e-12 * kmean / (3.0 * (net->nb ? net->nb : 1));
	for (int i = 0; i < net->n && rc >= 0; i++)
		for (int k = 0; k < 6 && rc >= 0; k++)
			rc = tw_trip_add(
			    &tr, 6 * i + k, 6 * i + k,
			    k < 3 ? kmean : kmean * net->r[i] * net->r[i] + net->kground[k - 3]);
	if (rc >= 0)
		rc = factor(net, &tr);
	if (rc >= 0)
		rc = tw_sp_solve(net->sp, rhs, u);
	tw_trip_free(&tr);
	free(rhs);
	return rc == -ENOMEM ? tc_err(rc, "twin: out of memory for the interlayer's network") : rc;
}

/* The force and moment (about its reference point) the top body puts on the network. */
static void top_force(const struct tw_il_net *net, const double *u, const struct tw_il_motion *m,
		      double F[6])
{
	memset(F, 0, 6 * sizeof(double));
	for (int e = 0; e < net->nb; e++) {
		const struct tw_il_bond *b = &net->b[e];
		double dl[3], dr[3], dn, ds[3], rn, rs[3], f[3], mo[3], a[3];
		struct bond_k k;

		if (b->j != TW_IL_TOP)
			continue;
		bond_motion(net, b, u, m, dl, dr);
		bond_stiffness(net, b, &k);
		split(dl, b->n, &dn, ds);
		split(dr, b->n, &rn, rs);
		/* the body's force on the network is the bond's resistance to δ, Δθ */
		for (int q = 0; q < 3; q++) {
			f[q] = k.kn * dn * b->n[q] + k.ks * ds[q];
			mo[q] = k.kt * rn * b->n[q] + k.kb * rs[q];
			a[q] = b->xc[q] - net->ref[0][q];
		}
		F[0] += f[0], F[1] += f[1], F[2] += f[2];
		F[3] += mo[0] + a[1] * f[2] - a[2] * f[1];
		F[4] += mo[1] + a[2] * f[0] - a[0] * f[2];
		F[5] += mo[2] + a[0] * f[1] - a[1] * f[0];
	}
}

int tw_il_solve(struct tw_il_net *net, const struct tw_il_motion *m, double *u, double F[6])
{
	double *w = u ? u : calloc((size_t)6 * net->n + 1, sizeof(double));
	int rc = w ? 0 : -ENOMEM;

	/* the closed contacts: an active set, from the last state, to a fixed point */
	for (int it = 0; rc >= 0 && it < 50; it++) {
		int changed = 0;

		rc = assemble_solve(net, m, w);
		for (int e = 0; rc >= 0 && e < net->nb; e++) {
			struct tw_il_bond *b = &net->b[e];
			double dl[3], dr[3], dn;
			int closed;

			bond_motion(net, b, w, m, dl, dr);
			dn = dl[0] * b->n[0] + dl[1] * b->n[1] + dl[2] * b->n[2];
			closed = dn < 0;
			changed += closed != b->lin;
			b->lin = closed;
		}
		if (!changed)
			break;
	}
	if (rc >= 0 && F)
		top_force(net, w, m, F);
	if (!u)
		free(w);
	return rc;
}

int tw_il_load(struct tw_il_net *net, const struct tw_il_motion *m, const double w[6],
	       int max_breaks, struct tw_il_curve *c)
{
	double *u = calloc((size_t)6 * net->n + 1, sizeof(double)), lam = 0, F[6];
	int rc = u ? 0 : -ENOMEM;

	memset(c, 0, sizeof(*c));
	for (int ev = 0; rc >= 0 && ev <= max_breaks; ev++) {
		double f, best = INFINITY;
		int which = -1;

		rc = tw_il_solve(net, m, u, F);
		if (rc < 0)
			break;
		f = w[0] * F[0] + w[1] * F[1] + w[2] * F[2] + w[3] * F[3] + w[4] * F[4] +
		    w[5] * F[5];
		if (ev == 0)
			c->k = f;
		/* the scale at which each intact bond reaches a strength */
		for (int e = 0; e < net->nb; e++) {
			double s, t, l = INFINITY;

			if (!net->b[e].intact)
				continue;
			bond_stress(net, &net->b[e], u, m, &s, &t);
			if (s > 0)
				l = net->mat.sn / s;
			if (t > 0 && net->mat.ss / t < l)
				l = net->mat.ss / t;
			if (l < best)
				best = l, which = e;
		}
		if (which < 0 || ev == max_breaks)
			break;
		if (best > lam)
			lam = best; /* the motion only grows: a break that comes sooner is now */
		if (ev == 0)
			c->first = lam * f;
		if (lam * f > c->peak) {
			c->peak = lam * f;
			c->at_peak = lam;
			c->broken = ev;
		}
		net->b[which].intact = 0;
		if (fabs(f) < 0.1 * fabs(c->k))
			break; /* a tenth of the layer left: its peak is past */
	}
	free(u);
	return rc;
}

/* ---- the patch ------------------------------------------------------------------------------- */

struct cand {
	double p, x, y;
};

static int by_p(const void *a, const void *b)
{
	const struct cand *u = a, *v = b;

	if (u->p != v->p)
		return u->p < v->p ? -1 : 1;
	if (u->x != v->x)
		return u->x < v->x ? -1 : 1;
	return (u->y > v->y) - (u->y < v->y);
}

/* The radius of the sphere at plan distance p from the axis that touches both the face
 * (z = 0) and the particle (centre at depth g + R, radius R). */
static double bridging_radius(double R, double g, double p)
{
	return (p * p + g * g + 2 * g * R) / (2 * (g + 2 * R));
}

/* The annulus of the cap (plan radii, m) where the bridging spheres are 0.5 mm to min(t, 1 mm)
 * across; 0 if there is none. */
static int coat_annulus(double R, double g, double t, double *plo, double *phi)
{
	double dmin = IL_DMIN, dmax = t < IL_DMAX ? t : IL_DMAX;
	double p2lo = dmin * (g + 2 * R) - g * g - 2 * g * R;
	double p2hi = dmax * (g + 2 * R) - g * g - 2 * g * R;

	*plo = p2lo > 0 ? sqrt(p2lo) : 0;
	*phi = p2hi > 0 ? sqrt(p2hi) : 0;
	return dmax >= dmin && *phi > *plo;
}

/* Places the coat's spheres (greedy, densest first from the axis) and bonds them. */
static int build_patch(struct tw_il_net *net, double R, double g, double t, int rigid_gravel)
{
	double C[3] = {0, 0, -(g + R)}, plo, phi, pout, h = IL_GRID * IL_DMAX;
	double dmax = t < IL_DMAX ? t : IL_DMAX;
	int m, nc = 0, rc = 0;
	struct cand *cd;

	if (!coat_annulus(R, g, t, &plo, &phi))
		return tc_err(-EINVAL,
			      "twin: the interlayer patch: no sphere of 0.5-1.0 mm fits "
			      "between a particle %.2f mm below the face and a coat %.2f "
			      "mm thick",
			      g * 1e3, t * 1e3);
	pout = phi + IL_SKIRT * dmax;
	m = (int)ceil(pout / h);
	cd = malloc((size_t)(2 * m + 1) * (2 * m + 1) * sizeof(*cd));
	if (!cd)
		return -ENOMEM;
	for (int a = -m; a <= m; a++)
		for (int b = -m; b <= m; b++) {
			double x = a * h, y = b * h, p = sqrt(x * x + y * y);
			if (p >= plo - 1e-15 && p <= pout)
				cd[nc++] = (struct cand){p, x, y};
		}
	qsort(cd, (size_t)nc, sizeof(*cd), by_p);
	for (int k = 0; k < nc && rc >= 0; k++) {
		double rho = cd[k].p <= phi ? bridging_radius(R, g, cd[k].p) : dmax / 2;
		double x[3] = {cd[k].x, cd[k].y, -rho};
		int free_here = 1;

		/* the last placed are the nearest: most candidates fall to them */
		for (int i = net->n - 1; i >= 0 && free_here; i--) {
			double dx = x[0] - net->x[3 * i], dy = x[1] - net->x[3 * i + 1],
			       dz = x[2] - net->x[3 * i + 2], s = rho + net->r[i];
			free_here = dx * dx + dy * dy + dz * dz >= s * s * (1 - 1e-12);
		}
		if (free_here)
			rc = tw_il_add_sphere(net, x, rho);
	}
	free(cd);
	for (int i = 0; i < net->n; i++) {
		double px = hypot(net->x[3 * i], net->x[3 * i + 1]);
		if (px <= phi)
			net->cover += M_PI * net->r[i] * net->r[i];
	}
	net->cover /= M_PI * (phi * phi - plo * plo);
	/* bonds: the face, the particle, the neighbours */
	for (int i = 0; i < net->n && rc >= 0; i++) {
		const double *x = &net->x[3 * i];
		double ri = net->r[i], up[3] = {0, 0, 1}, xc[3] = {x[0], x[1], 0}, n[3], d = 0;

		rc = tw_il_add_bond(net, i, TW_IL_TOP, up, xc, ri, ri);
		for (int k = 0; k < 3; k++) {
			n[k] = C[k] - x[k];
			d += n[k] * n[k];
		}
		d = sqrt(d);
		for (int k = 0; k < 3; k++) {
			n[k] /= d;
			xc[k] = x[k] + ri * n[k];
		}
		if (rc >= 0 && d - ri - R <= 1e-9 * R)
			rc = tw_il_add_bond(net, i, TW_IL_BOTTOM, n, xc, ri,
					    rigid_gravel ? ri : ri + R);
		for (int j = i + 1; j < net->n && rc >= 0; j++) {
			double dd = 0, rj = net->r[j], rb = ri < rj ? ri : rj;
			for (int k = 0; k < 3; k++)
				dd += (net->x[3 * j + k] - x[k]) * (net->x[3 * j + k] - x[k]);
			if (sqrt(dd) - ri - rj <= IL_BOND_GAP * rb)
				rc = tw_il_bond_spheres(net, i, j);
		}
	}
	/* the face's moments about the particle's top point */
	net->ref[0][0] = net->ref[0][1] = 0;
	net->ref[0][2] = -g;
	memcpy(net->ref[1], C, sizeof(C));
	return rc < 0 ? rc : 0;
}

static void reset_bonds(struct tw_il_net *net)
{
	for (int e = 0; e < net->nb; e++)
		net->b[e].intact = 1, net->b[e].lin = 0;
}

/* The resolved patch's figures: the top's motion in each of the loads. */
static int resolved_patch(struct tw_il_net *net, double R, struct tw_il_patch *p)
{
	static const double wz[6] = {0, 0, 1}, wx[6] = {1};
	struct tw_il_motion m;
	struct tw_il_curve c;
	double th = 1.0, F[6] = {0};
	int rc, nb = net->nb;

	/* tension: the face lifts (the force on the network up) */
	memset(&m, 0, sizeof(m));
	m.top[2] = 1;
	reset_bonds(net);
	rc = tw_il_load(net, &m, wz, nb, &c);
	p->kt[0] = c.k, p->Ft[0] = c.peak;
	/* compression: stiffness only (the broken bonds' contacts carry on: no peak) */
	m.top[2] = -1;
	reset_bonds(net);
	if (rc >= 0)
		rc = tw_il_solve(net, &m, NULL, F);
	p->kc[0] = -F[2];
	/* shear along x */
	memset(&m, 0, sizeof(m));
	m.top[0] = 1;
	reset_bonds(net);
	if (rc >= 0)
		rc = tw_il_load(net, &m, wx, nb, &c);
	p->ks[0] = c.k, p->Fs[0] = c.peak;
	/* rocking: the particle turns about x through its top point (the face's moment about
	 * that point, the reference's, is the particle's to round-off: the spheres are free) */
	memset(&m, 0, sizeof(m));
	m.bot[3] = th;
	m.bot[1] = th * R; /* the top point (0, 0, −g) stays: t = −θ × (P − C) */
	reset_bonds(net);
	if (rc >= 0)
		rc = tw_il_solve(net, &m, NULL, F);
	p->krot_top[0] = fabs(F[3]) / th;
	/* about the particle's centre: the top point moves by R θ */
	m.bot[1] = 0;
	reset_bonds(net);
	if (rc >= 0)
		rc = tw_il_solve(net, &m, NULL, F);
	/* moment about the centre = moment about the top point + (P − C) × F */
	p->krot_c[0] = fabs(F[3] - R * F[1]) / th;
	reset_bonds(net);
	return rc;
}

/* ---- the mean field: the coarse-grained bond ------------------------------------------------- */

#define MF_NP 24 /* radial points over the coat's annulus */
#define MF_NA 12 /* azimuths over half a turn (the other half is the same by symmetry) */

struct mf_point {
	double lam, f; /* the motion's scale at the sphere's first break, its force per unit */
};

static int by_lam(const void *a, const void *b)
{
	const struct mf_point *u = a, *v = b;
	return (u->lam > v->lam) - (u->lam < v->lam);
}

/* The peak of a bundle of brittle parallel members: max over the breaks of the scale times the
 * stiffness of what still holds. */
static double bundle_peak(struct mf_point *pt, int n)
{
	double rest = 0, peak = 0;

	qsort(pt, (size_t)n, sizeof(*pt), by_lam);
	for (int k = 0; k < n; k++)
		rest += pt[k].f;
	for (int k = 0; k < n; k++) {
		if (pt[k].lam * rest > peak)
			peak = pt[k].lam * rest;
		rest -= pt[k].f;
	}
	return peak;
}

/* One sphere of radius rho at (x, y) bridging the face and the particle, its lateral
 * neighbours' restraint against rotation in kground. */
static int mf_sphere(struct tw_il_net *net, double R, double g, double x, double y, double rho)
{
	const struct tw_il_mat *mt = &net->mat;
	double c[3] = {x, y, -rho}, up[3] = {0, 0, 1}, xc[3] = {x, y, 0}, n[3], d = 0;
	double C[3] = {0, 0, -(g + R)}, ks_lat = mt->Eb * M_PI * rho / (2 * mt->kappa);
	int rc;

	net->n = net->nb = 0;
	rc = tw_il_add_sphere(net, c, rho);
	if (rc >= 0)
		rc = tw_il_add_bond(net, 0, TW_IL_TOP, up, xc, rho, rho);
	for (int k = 0; k < 3; k++) {
		n[k] = C[k] - c[k];
		d += n[k] * n[k];
	}
	d = sqrt(d);
	for (int k = 0; k < 3; k++) {
		n[k] /= d;
		xc[k] = c[k] + rho * n[k];
	}
	if (rc >= 0)
		rc = tw_il_add_bond(net, 0, TW_IL_BOTTOM, n, xc, rho, rho + R);
	/* a neighbour turning as this sphere does shears their bond by 2 ρ θ cos β: z of them,
	 * cos² β ½ on average about a horizontal axis, 1 about the vertical */
	net->kground[0] = net->kground[1] = IL_Z * ks_lat * rho * rho;
	net->kground[2] = 2 * IL_Z * ks_lat * rho * rho;
	net->ref[0][0] = net->ref[0][1] = 0;
	net->ref[0][2] = -g;
	memcpy(net->ref[1], C, sizeof(C));
	return rc < 0 ? rc : 0;
}

/* The scale of the motion at which the sphere's first bond breaks (its two bonds and the worst
 * of its lateral ones, sheared by its rotation). */
static double mf_break(struct tw_il_net *net, const double u[6], const struct tw_il_motion *m)
{
	double lam = INFINITY, s, t, th = hypot(u[3], u[4]), rho = net->r[0];

	for (int e = 0; e < net->nb; e++) {
		bond_stress(net, &net->b[e], u, m, &s, &t);
		if (s > 0 && net->mat.sn / s < lam)
			lam = net->mat.sn / s;
		if (t > 0 && net->mat.ss / t < lam)
			lam = net->mat.ss / t;
	}
	/* the lateral bond: ks̄ A (2 ρ θ) over A */
	t = net->mat.Eb / net->mat.kappa / (2 * rho) * 2 * rho * th;
	if (t > 0 && net->mat.ss / t < lam)
		lam = net->mat.ss / t;
	return lam;
}

int tw_il_mean_field(const struct tw_il_mat *mat, double R, double g, double t,
		     struct tw_demc_bond *b)
{
	struct tw_il_net net;
	struct mf_point tp[MF_NP], sp[MF_NP * MF_NA];
	double plo, phi, dp, u[6];
	int rc = 0;

	memset(b, 0, sizeof(*b));
	if (!coat_annulus(R, g, t, &plo, &phi))
		return 0;
	dp = (phi - plo) / MF_NP;
	tw_il_init(&net, mat);
	for (int q = 0; q < MF_NP && rc >= 0; q++) {
		double p = plo + (q + 0.5) * dp, rho = bridging_radius(R, g, p);
		/* spheres per area at the coverage, times the ring's area */
		double w = IL_COVER / (M_PI * rho * rho) * 2 * M_PI * p * dp, F[6] = {0};
		struct tw_il_motion m;

		b->area += IL_COVER * 2 * M_PI * p * dp;
		/* the normal: axisymmetric, one azimuth */
		rc = mf_sphere(&net, R, g, p, 0, rho);
		memset(&m, 0, sizeof(m));
		m.top[2] = 1;
		net.b[0].lin = net.b[1].lin = 0;
		if (rc >= 0)
			rc = tw_il_solve(&net, &m, u, F);
		b->kn_t += w * F[2];
		tp[q] = (struct mf_point){mf_break(&net, u, &m), w * F[2]};
		m.top[2] = -1;
		if (rc >= 0)
			rc = tw_il_solve(&net, &m, u, F);
		b->kn_c -= w * F[2];
		/* rocking about the particle's top point */
		memset(&m, 0, sizeof(m));
		m.bot[3] = 1;
		m.bot[1] = R;
		net.b[0].lin = net.b[1].lin = 0;
		for (int a = 0; a < MF_NA && rc >= 0; a++) {
			double ph = (a + 0.5) * M_PI / MF_NA, wa = w / MF_NA;
			rc = mf_sphere(&net, R, g, p * cos(ph), p * sin(ph), rho);
			if (rc >= 0)
				rc = tw_il_solve(&net, &m, u, F);
			b->kr += wa * fabs(F[3]);
		}
		/* shear along x at every azimuth */
		memset(&m, 0, sizeof(m));
		m.top[0] = 1;
		for (int a = 0; a < MF_NA && rc >= 0; a++) {
			double ph = (a + 0.5) * M_PI / MF_NA, wa = w / MF_NA;
			rc = mf_sphere(&net, R, g, p * cos(ph), p * sin(ph), rho);
			net.b[0].lin = net.b[1].lin = 0;
			if (rc >= 0)
				rc = tw_il_solve(&net, &m, u, F);
			b->ks += wa * F[0];
			sp[q * MF_NA + a] = (struct mf_point){mf_break(&net, u, &m), wa * F[0]};
		}
	}
	tw_il_free(&net);
	if (rc < 0)
		return rc;
	b->Fn_max = bundle_peak(tp, MF_NP);
	b->Fs_max = bundle_peak(sp, MF_NP * MF_NA);
	return 1;
}

/* The figures of one row scaled (the coat's coverage) or summed into another. */
static void patch_axpy(struct tw_il_patch *y, double a, const struct tw_il_patch *x, int side)
{
	double *ys[7] = {y->kt, y->kc, y->ks, y->Ft, y->Fs, y->krot_top, y->krot_c};
	const double *xs[7] = {x->kt, x->kc, x->ks, x->Ft, x->Fs, x->krot_top, x->krot_c};

	for (int k = 0; k < 7; k++)
		ys[k][side] += a * xs[k][side];
}

int tw_il_patch_run(const struct tw_cfg *cf, double R, double g, struct tw_il_patch *p)
{
	struct tw_il_mat mat = {cf->il_modulus, cf->pb_modulus, cf->pb_kn_ks, cf->pb_sn, cf->pb_ss};
	struct tw_il_net net;
	struct tw_il_patch full;
	struct tw_demc_bond cb;
	int rc;

	memset(p, 0, sizeof(*p));
	memset(&full, 0, sizeof(full));
	p->R = R;
	p->gap = g;
	if (cf->il_thickness > IL_DMAX * (1 + 1e-9))
		return tc_err(
		    -EINVAL,
		    "twin: the interlayer patch resolves a coat one sphere thick: "
		    "interlayer.thickness_mm %.2f is more than the largest sphere, 1.0 mm",
		    cf->il_thickness * 1e3);
	tw_il_init(&net, &mat);
	rc = build_patch(&net, R, g, cf->il_thickness, 0);
	if (rc >= 0) {
		p->spheres = net.n;
		p->bonds = net.nb;
		p->cover = net.cover;
		rc = resolved_patch(&net, R, &full);
	}
	tw_il_free(&net);
	if (rc < 0)
		return rc;
	/* a coat over part of the area: that part of the spheres */
	patch_axpy(p, cf->il_coverage, &full, 0);
	rc = tw_demc_coarse_bond(cf, R, g, &cb);
	if (rc < 0)
		return rc;
	if (rc == 0)
		return tc_err(-EINVAL,
			      "twin: the coarse-grained interlayer bonds no particle %.2f "
			      "mm below the face",
			      g * 1e3);
	p->kt[1] = cb.kn_t;
	p->kc[1] = cb.kn_c;
	p->ks[1] = cb.ks;
	p->Ft[1] = cb.Fn_max;
	p->Fs[1] = cb.Fs_max;
	p->krot_top[1] = cb.kr;
	p->krot_c[1] = cb.kr + cb.ks * R * R; /* the point bond at the top, R from the centre */
	return 0;
}

int tw_il_patch_gaps(const struct tw_cfg *cf, double R, int n, struct tw_il_patch *rows,
		     struct tw_il_patch *sum)
{
	memset(sum, 0, sizeof(*sum));
	sum->R = R;
	sum->gap = NAN;
	for (int k = 0; k < n; k++) {
		int rc = tw_il_patch_run(cf, R, (k + 0.5) * cf->il_thickness / n, &rows[k]);

		if (rc < 0)
			return rc;
		patch_axpy(sum, 1.0 / n, &rows[k], 0);
		patch_axpy(sum, 1.0 / n, &rows[k], 1);
		sum->spheres += rows[k].spheres;
		sum->cover += rows[k].cover / n;
		sum->bonds += rows[k].bonds;
	}
	return 0;
}

static void row_from(struct tc_il_row *r, const struct tw_il_patch *p)
{
	const double *f[TC_IL_NFIG] = {p->kt, p->kc, p->ks, p->Ft, p->Fs, p->krot_top, p->krot_c};

	r->R_mm = p->R * 1e3;
	r->gap_mm = p->gap * 1e3;
	r->cover = p->cover;
	r->spheres = p->spheres;
	r->bonds = p->bonds;
	for (int k = 0; k < TC_IL_NFIG; k++)
		r->v[k][0] = f[k][0], r->v[k][1] = f[k][1];
}

int tc_twin_interlayer_patch(const struct tc_config *rig, const struct tc_twin_opts *o,
			     struct tc_il_table *t)
{
	struct tw_cfg c;
	struct tw_il_patch rows[TC_IL_GAPS], mean;
	double w0 = tc_wall_now();
	int rc = tw_cfg_load(&c, rig, o);

	memset(t, 0, sizeof(*t));
	if (rc < 0)
		return rc;
	t->thickness_mm = c.il_thickness * 1e3;
	for (int i = 0; i < 2; i++) {
		double R = c.size_cut / 2 * (i + 1); /* the cut size, and twice it */

		rc = tw_il_patch_gaps(&c, R, TC_IL_GAPS, rows, &mean);
		if (rc < 0)
			return rc;
		for (int k = 0; k < TC_IL_GAPS; k++)
			row_from(&t->row[i][k], &rows[k]);
		row_from(&t->mean[i], &mean);
	}
	t->wall_s = tc_wall_now() - w0;
	return 0;
}
