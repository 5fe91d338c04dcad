/*
 * twin_dem_couple.c - the composite with DEM gravel: the asphalt beam's continuum (box zones,
 * the whole beam) on the gravel packing in its mould, joined by the tack coat, solved
 * quasi-statically for each temperature increment.
 *
 *  - Coupling wall: the beam's bottom face. A particle meets it at the point above its centre;
 *    the wall's displacement there is the bilinear interpolation of the face's four grid points,
 *    and the contact's force goes back to those grid points with the same weights (the
 *    equivalent nodal force system of FLAC3D–PFC's wall-zone coupling).
 *  - Interlayer: a coarse-grained parallel-bond layer. Every particle whose top lies within the
 *    tack coat's reach (interlayer.thickness_mm) of the face is bonded to it by one bond at the
 *    point above its centre (tw_demc_coarse_bond): the mean field of the coat's 0.5–1.0 mm
 *    spheres that bridge the gap between the particle's cap and the face, each held by its
 *    PFC parallel bonds to both (L = ρ on the face, ρ + R on the particle) and by its
 *    neighbours against rotation, summed over the cap (twin_interlayer.c, tw_il_mean_field;
 *    the patch test against the resolved layer: docs/twin-dem.md, the interlayer). Its normal
 *    stiffness is the bonds' own (the contacts beside them open under any tension), no moment
 *    stiffness, its area that of the layer's tensile strength. A broken bond leaves a
 *    frictional contact (interlayer.friction).
 *  - Bound crust (interlayer.penetration_mm): the contacts within that depth of the layer's top
 *    carry a parallel bond of the crust's modulus beside their linear contact (crust_bond).
 *  - Gravel: linear contacts (kn = E* π r̄²/(r1 + r2), ks = kn/κ, friction), the mould's rigid
 *    bottom and side walls with friction; the packing's own contact forces are its state of
 *    stress at rest, kept. Rolling resistance (dem.rolling_friction, PFC's rrlinear) on pairs
 *    and walls: kr = ks R̄² on the relative bend rotation, capped at μr R̄ Fn. Contact bonds
 *    (dem.bond_*, PFC's linear contact bond) on every pair touching at rest: tension carried,
 *    no sliding, broken for good at bond_sn π r̄² in tension or bond_ss π r̄² in shear
 *    (r̄ = min(r1, r2)), frictional after.
 *  - The effects' particle hooks (gravel_contraction, pore_freeze): each particle's radius
 *    changes by ΔR = ε(T) R at the temperature of its centre, as PFC's thermal option does; a
 *    contact's normal force changes by kn times the growth of its particles (ΔR_i + ΔR_j, or
 *    ΔR_i on a wall or the beam's face). The stiffnesses and lever arms stay those at rest
 *    (ΔR/R is 10⁻⁴: the change they would make is of that order against the force's).
 *  - Solution: small displacements about the packing at rest; the unknowns are the particles'
 *    translations and rotations and the beam's grid-point displacements. The residual R(u) is
 *    exact (opening, sliding, rolling at the cap, bond breakage). dem_tangent = 0: the fixed
 *    point u ← u + K⁻¹ R(u) with Anderson mixing, K (CHOLMOD) the stiffness at rest as a run
 *    starts, made again for the contacts' states (open ones at NEAR_K) when a step has not
 *    converged after REFACTOR_AFTER updates or bonds have broken. dem_tangent = 1:
 *    semismooth Newton, K the tangent of the contacts' current states, refactored
 *    (numerically) when a state changes, the update scaled by a line search on the energy
 *    with the friction and rolling limits held. Either stops at an
 *    unbalanced-force ratio (mean unbalanced force over mean contact force, PFC's `ratio`,
 *    docs/twin-dem.md) below dem_tolerance with no bond beyond its strength (those that are
 *    break, and the iteration goes on), or at dem_max_iterations; such a step is counted and
 *    reported (tw_demc_info). TCRIG_TWIN_DEBUG=1 prints each step's iterations and ratio, 2
 *    each update's. The state at rest is solved once and restored by later resets.
 */
#include "twin_dem_couple.h"
#include "twin_interlayer.h"

#include <stdlib.h>
#include <string.h>

#ifndef AND_M
#define AND_M 6
#endif
#define NEAR_K 0.05
/* the fixed point's updates before K is made again for the contacts' states, if the step has
 * not converged by then (a refactorisation costs some twenty updates on the shipped packing) */
#ifndef REFACTOR_AFTER
#define REFACTOR_AFTER 10
#endif
/* and the slow steps that do without after one it did not bring to the tolerance */
#define STALL_SKIP 4
/* the Newton tangent: an open contact, and a sliding one along its sliding direction, at
 * this share of its stiffness (at none, a particle whose contacts have all opened, or one
 * sliding, would be held by the regularisation alone and the update sends it far: measured
 * on the shipped packing, 10⁻⁶ → 10⁻³ → 10⁻² → 5 × 10⁻² leave step 0 at 8 × 10⁻³, 2.9 × 10⁻³,
 * 1.4 × 10⁻³, 7.3 × 10⁻⁴ after 20-40 updates); and the line search's evaluations */
#define OPEN_K 5e-2
#define NEWTON_CUTS 6
#ifndef KREG_NEWTON
#define KREG_NEWTON 1e-6
#endif

enum ctype { C_PAIR, C_WALL, C_BOND, C_FACE };

struct cont {
	unsigned char type;
	unsigned char bonded; /* C_BOND, or a pair in the bound crust: 1 until it breaks */
	unsigned char pb;     /* a pair bonded in the crust when the layer was built */
	unsigned char pbi;    /* the crust's parallel bond holds (pb, until it breaks) */
	unsigned char cb0;    /* a gravel pair bonded when the layer was made (dem.bond_*) */
	unsigned char cb;     /* ... whose contact bond holds (until it breaks, for good) */
	unsigned char held;   /* a wall contact the mould holds (mould.dem_walls) */
	unsigned char open;   /* last state: no normal force */
	unsigned char slip;   /* last state: sliding */
	unsigned char rslip;  /* last state: rolling (the rolling moment at its cap) */
	unsigned char kst;    /* the state K's tangent was made for (state_code) */
	unsigned char knear;  /* K at rest (tangent 0) holds it at NEAR_K: open when assembled */
	int i, j;	      /* particles; C_WALL: j = wall; C_BOND/C_FACE: j = face */
	double n[3];	      /* unit normal from i to j */
	double ai, aj;	      /* contact point distances from the centres along ±n */
	double kn, ks;
	double fn0, gap0;     /* the normal law's force and gap at zero separation (at rest) */
	double fn0r, gap0r;   /* the same at rest (a broken bond to the beam changes them) */
	double ft0[3];	      /* at rest */
	double area;	      /* bond area */
	double area_s;	      /* C_BOND: the area of its shear strength (0: area) */
	double kbn, kbs;      /* a crust pair's parallel bond, in kn and ks while it holds */
	double kn0, ks0, smax; /* C_BOND: intact stiffnesses, largest slip (interlayer hooks) */
	double abond;	      /* a gravel contact bond's area, π r̄² */
	double kr, rbar;      /* rolling stiffness ks R̄², and R̄ (0: no rolling resistance) */
	double slipf;	      /* sliding: the trial tangential force's share kept (μ fn / |ft*|) */
	double rollf;	      /* rolling: the same of the trial rolling moment */
	double dne;	      /* the normal separation less the particles' growth, m */
	double lim, rlim;     /* the friction's and the rolling's limits at the last exact
			       * evaluation (the line search holds them: d->lag) */
	int node[4];
	double N[4];
	/* committed at the end of the last increment */
	double ftc[3], sc[3], mrc[3], thc[3];
	/* current: forces, slip, rolling moment (on j) and relative bend rotation */
	double fn, ft[3], s[3], mr[3], th[3];
};

struct tw_demc {
	struct tw_specimen *sp;
	struct tw_fd fd;	/* the beam (whole, no factor of its own) */
	struct tw_packing pk;
	int np, nc, nb, npb; /* particles, contacts, bonds to the beam, bonded crust pairs */
	struct cont *c;
	double *x, *r;		/* particle centres (shifted so the layer's top is at Hg), radii */
	double *dr;		/* radius changes from the particle hooks at this step (m) */
	double *Tp;		/* the temperature at each particle's centre at this step */
	double z0;		/* the mould's bottom */
	int ndof, nbeq;
	struct tw_sparse K;
	double *u, *R, *R0, *du, *tmp;
	double *fc;		/* contact forces on the dofs at the last evaluation */
	double mean_fc;
	/* Anderson history */
	double *dG[AND_M], *dF[AND_M], *Fprev, *Gprev;
	int refactors;
	int tangent; /* K is the tangent of a contact state, not the matrix at rest */
	long iterations;
	int broken;	/* bonds to the beam and the crust's broken since the reset */
	int ncb, cb_broken; /* gravel contact bonds made, broken since the reset */
	long cuts;	/* Newton updates cut back by the line search */
	double *ut, *tmp2; /* a trial u and its residual (the line search) */
	double roll_mu;
	int lag;	/* the contacts' limits held at the last exact evaluation's */
	int stale;	/* since the reset: K's tangent is not known to be the contacts' */
	int k_is_rest;	 /* K is the fixed point's matrix at rest */
	int k_rest_mode; /* assemble: hold the contacts as at rest */
	int want_rest;	 /* since the reset: the fixed point's next K is the matrix at rest */
	int stall_tried; /* this step made K again for being slow */
	int stall_skip;	 /* steps left that do not, one having not converged for it */
	int k_stiffer;	 /* a contact's stiffness has fallen since K was made (a crust bond) */
	int debug_it;	/* TCRIG_TWIN_DEBUG=2: each update to stderr */
	double last_ratio, worst_ratio;
	/* the solve's convergence since the last reset (the state at rest is step 0) */
	long run_steps, run_unconverged, run_iterations, worst_step;
	double worst_t;
	double mu, mu_wall, mu_il;
	double max_bond_stress;
	/* the state at rest, solved once: a reset comes back to it while the loads at rest and
	 * the effects' parameters are those it was solved for */
	int at_reset, rest_valid, rest_it;
	double *rest_u, *rest_rhs, rest_ratio, rest_mbs;
	struct cont *rest_c;
	double rest_p[TC_EFFECT_MAX][TC_EFFECT_MAX_PARAMS];
	double rest_tol;
	int rest_cap;
	int rest_enabled[TC_EFFECT_MAX];
};

struct tw_fd *tw_demc_fd(struct tw_demc *d)
{
	return &d->fd;
}

/* ---- contact kinematics ---------------------------------------------------------------------- */

/* Up to 18 dofs and B (3 × m): δ = B q, the relative displacement of j's contact point from
 * i's. Returns m. */
static int contact_B(const struct tw_demc *d, const struct cont *c, int *dof, double B[3][18])
{
	int m = 0;
	double ai[3] = {c->ai * c->n[0], c->ai * c->n[1], c->ai * c->n[2]};

	memset(B, 0, sizeof(double) * 3 * 18);
	/* -u_i + [a_i]× θ_i */
	for (int k = 0; k < 3; k++) {
		dof[m] = 6 * c->i + k;
		B[k][m] = -1;
		m++;
	}
	/* [a]× θ: rows (a × ·): (a×θ)_x = a_y θ_z - a_z θ_y ... we need +[a_i]× θ_i with
	 * [a]× θ = a × θ */
	for (int k = 0; k < 3; k++)
		dof[m + k] = 6 * c->i + 3 + k;
	B[0][m + 1] = -ai[2], B[0][m + 2] = ai[1];
	B[1][m + 0] = ai[2], B[1][m + 2] = -ai[0];
	B[2][m + 0] = -ai[1], B[2][m + 1] = ai[0];
	m += 3;
	if (c->type == C_PAIR) {
		double aj[3] = {-c->aj * c->n[0], -c->aj * c->n[1], -c->aj * c->n[2]};
		for (int k = 0; k < 3; k++) {
			dof[m] = 6 * c->j + k;
			B[k][m] = 1;
			m++;
		}
		for (int k = 0; k < 3; k++)
			dof[m + k] = 6 * c->j + 3 + k;
		/* + θ_j × a_j = -[a_j]× θ_j */
		B[0][m + 1] = aj[2], B[0][m + 2] = -aj[1];
		B[1][m + 0] = -aj[2], B[1][m + 2] = aj[0];
		B[2][m + 0] = aj[1], B[2][m + 1] = -aj[0];
		m += 3;
	} else if (c->type == C_BOND || c->type == C_FACE) {
		for (int q = 0; q < 4; q++)
			for (int k = 0; k < 3; k++) {
				int e = d->fd.eq[3 * c->node[q] + k];
				dof[m] = e < 0 ? -1 : 6 * d->np + e;
				B[k][m] = c->N[q];
				m++;
			}
	}
	return m;
}

double tw_demc_normal_force(double fn0, double gap0, double kn, double dn, double grow, int bonded)
{
	double fn;

	if (bonded)
		return fn0 - kn * (dn - grow); /* tension allowed */
	/* the force at rest plus the increment, compression only */
	fn = fn0 > 0 ? fn0 - kn * (dn - grow) : kn * (grow - dn - gap0);
	return fn;
}

/* How much the particles' growth closes a contact (m). */
static double contact_growth(const struct tw_demc *d, const struct cont *c)
{
	return d->dr[c->i] + (c->type == C_PAIR ? d->dr[c->j] : 0);
}

/* Forces of a contact for the relative displacement δ; returns the force on j. A bonded
 * contact (a bond to the beam, the crust's parallel bond, a gravel contact bond) carries
 * tension and does not slide; another is compression only, with Coulomb friction. */
static void contact_force(struct tw_demc *d, struct cont *c, const double delta[3], double F[3])
{
	double dn = c->n[0] * delta[0] + c->n[1] * delta[1] + c->n[2] * delta[2];
	double s[3], ft[3], fn, lim, m2, mu;

	for (int k = 0; k < 3; k++)
		s[k] = delta[k] - dn * c->n[k];
	c->dne = dn - contact_growth(d, c);
	c->slipf = 1;
	if (c->bonded) {
		fn = tw_demc_normal_force(c->fn0, c->gap0, c->kn, dn, contact_growth(d, c), 1);
		for (int k = 0; k < 3; k++)
			ft[k] = c->ft0[k] - c->ks * s[k];
		c->fn = fn;
		memcpy(c->ft, ft, sizeof(ft));
		memcpy(c->s, s, sizeof(s));
		c->open = 0;
		c->slip = 0;
		for (int k = 0; k < 3; k++)
			F[k] = fn * c->n[k] + ft[k];
		return;
	}
	fn = tw_demc_normal_force(c->fn0, c->gap0, c->kn, dn, contact_growth(d, c), 0);
	c->open = fn <= 0;
	if (fn < 0)
		fn = 0;
	mu = c->type == C_PAIR ? d->mu : c->type == C_WALL ? d->mu_wall : d->mu_il;
	for (int k = 0; k < 3; k++)
		ft[k] = c->ftc[k] - c->ks * (s[k] - c->sc[k]);
	/* keep it in the tangent plane */
	{
		double p = ft[0] * c->n[0] + ft[1] * c->n[1] + ft[2] * c->n[2];
		for (int k = 0; k < 3; k++)
			ft[k] -= p * c->n[k];
	}
	m2 = ft[0] * ft[0] + ft[1] * ft[1] + ft[2] * ft[2];
	lim = d->lag ? c->lim : mu * fn;
	if (!d->lag)
		c->lim = lim;
	c->slip = m2 > lim * lim;
	if (c->slip) {
		double f = m2 > 0 ? lim / sqrt(m2) : 0;
		for (int k = 0; k < 3; k++)
			ft[k] *= f;
		c->slipf = f;
	}
	c->fn = fn;
	memcpy(c->ft, ft, sizeof(ft));
	memcpy(c->s, s, sizeof(s));
	for (int k = 0; k < 3; k++)
		F[k] = fn * c->n[k] + ft[k];
}

/* Rolling resistance (PFC's rrlinear): the moment on j of a contact whose relative rotation
 * (j's less i's; a wall's is none) is rel: kr times the bend part of the rotation since the
 * last commit, on the committed moment, capped at roll_mu R̄ Fn (none in tension or open). */
static void rolling_moment(struct tw_demc *d, struct cont *c, const double rel[3],
			   double M[3])
{
	double tn = rel[0] * c->n[0] + rel[1] * c->n[1] + rel[2] * c->n[2], m2, lim, p;

	for (int k = 0; k < 3; k++) {
		c->th[k] = rel[k] - tn * c->n[k];
		M[k] = c->mrc[k] - c->kr * (c->th[k] - c->thc[k]);
	}
	p = M[0] * c->n[0] + M[1] * c->n[1] + M[2] * c->n[2];
	for (int k = 0; k < 3; k++)
		M[k] -= p * c->n[k];
	m2 = M[0] * M[0] + M[1] * M[1] + M[2] * M[2];
	lim = d->lag ? c->rlim : d->roll_mu * c->rbar * (c->fn > 0 ? c->fn : 0);
	if (!d->lag)
		c->rlim = lim;
	c->rollf = 1;
	c->rslip = m2 > lim * lim;
	if (c->rslip) {
		double f = m2 > 0 ? lim / sqrt(m2) : 0;
		for (int k = 0; k < 3; k++)
			M[k] *= f;
		c->rollf = f;
	}
	memcpy(c->mr, M, sizeof(c->mr));
}

/* The contact's rolling resistance on the dofs: its moment on j, and the opposite on i. */
static void add_rolling(struct tw_demc *d, struct cont *c, const double *u, double *out)
{
	double rel[3], M[3];

	for (int k = 0; k < 3; k++)
		rel[k] = (c->type == C_PAIR ? u[6 * c->j + 3 + k] : 0) - u[6 * c->i + 3 + k];
	rolling_moment(d, c, rel, M);
	for (int k = 0; k < 3; k++) {
		out[6 * c->i + 3 + k] -= M[k];
		if (c->type == C_PAIR)
			out[6 * c->j + 3 + k] += M[k];
	}
}

/* Generalised forces of all contacts on the dofs (what the contacts do to the particles and
 * the beam) at u; returns the mean contact force magnitude. */
static double contact_forces(struct tw_demc *d, const double *u, double *out)
{
	double sum = 0;
	int nsum = 0;

	memset(out, 0, (size_t)d->ndof * sizeof(double));
	for (int k = 0; k < d->nc; k++) {
		struct cont *c = &d->c[k];
		int dof[18], m;
		double B[3][18], delta[3], F[3];

		m = contact_B(d, c, dof, B);
		delta[0] = delta[1] = delta[2] = 0;
		for (int a = 0; a < m; a++) {
			double q = dof[a] < 0 ? 0 : u[dof[a]];
			for (int i = 0; i < 3; i++)
				delta[i] += B[i][a] * q;
		}
		contact_force(d, c, delta, F);
		/* Bᵀ F: the generalised force on the dofs of F on j and -F on i (virtual work
		 * F·δ = Fᵀ B δq) */
		for (int a = 0; a < m; a++)
			if (dof[a] >= 0)
				out[dof[a]] += B[0][a] * F[0] + B[1][a] * F[1] + B[2][a] * F[2];
		if (c->kr > 0)
			add_rolling(d, c, u, out);
		if (c->fn > 0 || c->type == C_BOND || c->bonded) {
			sum += fabs(c->fn);
			nsum++;
		}
	}
	return nsum ? sum / nsum : 0;
}

/* ---- assembly ------------------------------------------------------------------------------ */

/* A contact's state as the tangent sees it: open, sticking, sliding; rolling or not. */
static unsigned char state_code(const struct cont *c)
{
	if (c->bonded)
		return 8 | (c->rslip ? 4 : 0);
	return (unsigned char)(c->open ? 0 : 1 + c->slip) | (c->rslip ? 4 : 0);
}

/* Whether the fixed point's matrix holds a contact at NEAR_K of its stiffness: an unbonded
 * contact open at the last evaluation (at rest: one that carries no force there, a near
 * pair). The matrix follows the contacts' states from step to step (the fixed point
 * refactors it when one has changed since it was assembled): a contact closed since rest
 * with K holding it at NEAR_K throws the iteration far and stalls it (a particle growing
 * against its neighbours), one open since with its full stiffness in K stalls it too (a
 * broken bond). */
static int near_in_K(const struct tw_demc *d, const struct cont *c)
{
	if (c->type == C_BOND || c->bonded)
		return 0;
	return d->k_rest_mode ? c->fn0 <= 0 : c->open;
}

/* The contact's 3 × 3 stiffness on δ. tangent 0: the fixed point's matrix (the contacts open
 * when it was assembled at NEAR_K of their stiffness, a broken bond to the beam at none).
 * tangent 1: the tangent of the contact's last state (semismooth Newton): an open contact
 * none; a sliding one kn normally and, across its sliding direction t, ks μ fn / |ft*| (the
 * radial return's tangent, symmetric: the dependence of the limit on fn left out), none
 * along t. */
static void contact_C(const struct cont *c, int tangent, double C[3][3])
{
	double kn = c->kn, ks = c->ks, kt = -1, t[3] = {0, 0, 0};

	if (!tangent) {
		if (c->knear)
			kn *= NEAR_K, ks *= NEAR_K;
		if (c->type == C_BOND && !c->bonded)
			kn = ks = 1e-9 * c->kn;
	} else if (!c->bonded && c->open) {
		kn *= OPEN_K, ks *= OPEN_K;
	} else if (!c->bonded && c->slip) {
		double m = sqrt(c->ft[0] * c->ft[0] + c->ft[1] * c->ft[1] + c->ft[2] * c->ft[2]);

		kt = OPEN_K * ks;
		ks *= c->slipf;
		if (m > 0)
			for (int a = 0; a < 3; a++)
				t[a] = c->ft[a] / m;
	}
	for (int a = 0; a < 3; a++)
		for (int b = 0; b < 3; b++)
			C[a][b] = (kn - ks) * c->n[a] * c->n[b] + (a == b ? ks : 0) +
				  (kt >= 0 ? (kt - ks) * t[a] * t[b] : 0);
}

/* The rolling stiffness on the relative rotation (θ_j − θ_i; a wall's θ_i alone): kr on the
 * bend, none on the twist; tangent: none open, and rolling at its cap kr μr R̄ Fn / |M*|
 * across the moment's direction, none along it (as sliding). */
static int add_rolling_K(struct tw_trip *tr, const struct cont *c, int tangent)
{
	double kr = c->kr, P[3][3], mdir[3] = {0, 0, 0}, along = -1;
	int rc = 0, di = 6 * c->i + 3, dj = 6 * c->j + 3;

	if (!tangent) {
		if (c->knear)
			kr *= NEAR_K;
	} else if (!c->bonded && c->open) {
		kr = 0;
	} else if (c->rslip) {
		double m = sqrt(c->mr[0] * c->mr[0] + c->mr[1] * c->mr[1] + c->mr[2] * c->mr[2]);

		kr *= c->rollf;
		along = 0;
		if (m > 0)
			for (int a = 0; a < 3; a++)
				mdir[a] = c->mr[a] / m;
	}
	if (kr <= 0 && along < 0)
		return 0;
	for (int a = 0; a < 3; a++)
		for (int b = 0; b < 3; b++)
			P[a][b] = kr * ((a == b) - c->n[a] * c->n[b]) +
				  (along >= 0 ? (along - kr) * mdir[a] * mdir[b] : 0);
	for (int a = 0; a < 3 && rc >= 0; a++)
		for (int b = 0; b < 3 && rc >= 0; b++) {
			if (b >= a)
				rc = tw_trip_add(tr, di + a, di + b, P[a][b]);
			if (rc >= 0 && c->type == C_PAIR) {
				if (b >= a)
					rc = tw_trip_add(tr, dj + a, dj + b, P[a][b]);
				/* the upper triangle: P is symmetric */
				if (rc >= 0 && di + a <= dj + b)
					rc = tw_trip_add(tr, di + a, dj + b, -P[a][b]);
				else if (rc >= 0)
					rc = tw_trip_add(tr, dj + b, di + a, -P[a][b]);
			}
		}
	return rc;
}

static int assemble(struct tw_demc *d, int tangent)
{
	struct tw_trip tr = {0};
	const cholmod_sparse *Ab = d->fd.sp.A;
	double kreg = 0, kmean = 0;
	int rc = 0, off = 6 * d->np, nk = 0;

	/* the regularisation's scale: the gravel's contacts (pairs and walls), not the bonds to
	 * the beam (a stiff tack coat would hold every particle by it) */
	for (int k = 0; k < d->nc; k++)
		if (d->c[k].type == C_PAIR || d->c[k].type == C_WALL)
			kmean += d->c[k].kn, nk++;
	kmean /= nk > 0 ? nk : 1;
	kreg = (tangent ? KREG_NEWTON : 1e-4) * kmean;
	/* the beam */
	{
		const int *p = Ab->p, *ri = Ab->i;
		const double *ax = Ab->x;
		for (int j = 0; j < (int)Ab->ncol && rc >= 0; j++)
			for (int q = p[j]; q < p[j + 1] && rc >= 0; q++)
				rc = tw_trip_add(&tr, off + ri[q], off + j, ax[q]);
	}
	/* contacts: Bᵀ C B, C = kn n nᵀ + ks (I - n nᵀ) */
	for (int k = 0; k < d->nc && rc >= 0; k++) {
		struct cont *c = &d->c[k];
		int dof[18], m;
		double B[3][18], C[3][3], CB[3][18];

		if (!tangent)
			c->knear = (unsigned char)near_in_K(d, c);
		contact_C(c, tangent, C);
		c->kst = state_code(c);
		m = contact_B(d, c, dof, B);
		for (int a = 0; a < 3; a++)
			for (int q = 0; q < m; q++)
				CB[a][q] = C[a][0] * B[0][q] + C[a][1] * B[1][q] + C[a][2] * B[2][q];
		for (int p = 0; p < m && rc >= 0; p++) {
			if (dof[p] < 0)
				continue;
			for (int q = 0; q < m && rc >= 0; q++) {
				double v;
				if (dof[q] < 0 || dof[q] < dof[p])
					continue;
				v = B[0][p] * CB[0][q] + B[1][p] * CB[1][q] + B[2][p] * CB[2][q];
				rc = tw_trip_add(&tr, dof[p], dof[q], v);
			}
		}
		if (c->kr > 0 && rc >= 0)
			rc = add_rolling_K(&tr, c, tangent);
	}
	/* regularisation: rattlers and free spins */
	for (int i = 0; i < d->np && rc >= 0; i++)
		for (int k = 0; k < 6 && rc >= 0; k++)
			rc = tw_trip_add(&tr, 6 * i + k, 6 * i + k,
					 k < 3 ? kreg : kreg * d->r[i] * d->r[i]);
	if (rc >= 0) {
		if (!d->K.started)
			rc = tw_sp_init(&d->K);
		if (rc >= 0 && !d->K.L) {
			rc = tw_sp_build(&d->K, d->ndof, tr.r, tr.c, tr.v, tr.n);
		} else if (rc >= 0) {
			/* same pattern: new values, numeric refactorisation only */
			cholmod_triplet *T = cholmod_allocate_triplet((size_t)d->ndof, (size_t)d->ndof,
								      tr.n, 1, CHOLMOD_REAL, &d->K.cm);
			if (!T) {
				rc = -ENOMEM;
			} else {
				memcpy(T->i, tr.r, tr.n * sizeof(int));
				memcpy(T->j, tr.c, tr.n * sizeof(int));
				memcpy(T->x, tr.v, tr.n * sizeof(double));
				T->nnz = tr.n;
				cholmod_free_sparse(&d->K.A, &d->K.cm);
				d->K.A = cholmod_triplet_to_sparse(T, tr.n, &d->K.cm);
				cholmod_free_triplet(&T, &d->K.cm);
				if (!d->K.A)
					rc = -ENOMEM;
			}
		}
		if (rc >= 0)
			rc = tw_sp_factor(&d->K);
	}
	tw_trip_free(&tr);
	if (rc == -ENOMEM)
		return tc_err(rc, "twin: out of memory for the DEM composite's system");
	return rc;
}

/* The matrix at rest, as a run starts: the contacts that carry no force at rest at NEAR_K
 * (a run after a reset repeats the last bit for bit). */
static int assemble_rest(struct tw_demc *d)
{
	int rc;

	d->k_rest_mode = 1;
	rc = assemble(d, 0);
	d->k_rest_mode = 0;
	if (rc < 0)
		return rc;
	d->tangent = 0;
	d->k_is_rest = 1;
	d->k_stiffer = 0;
	d->want_rest = 0;
	return 0;
}

static double residual(struct tw_demc *d, const double *u, double *R);

/* The bound crust (interlayer.penetration_mm): the tack coat fills the voids of the gravel's
 * top and cements the contacts it reaches. A pair in contact at rest whose contact point lies
 * within the penetration of the layer's top gets a parallel bond of the crust's modulus
 * (PFC's deformability method: kn = E π r̄² / (r1 + r2), r̄ the smaller radius; ks = kn over
 * the bond's kn/ks) in parallel with its linear contact, and the parallel bond's strengths over
 * π r̄². top: the layer's top in the packing's coordinates. */
static void crust_bond(struct tw_demc *d, struct cont *c, const struct tw_pcontact *q,
		       const struct tw_cfg *cf, double top)
{
	double ri = d->r[q->i], rj = d->r[q->j], rb = ri < rj ? ri : rj;
	double zc = d->pk.x[3 * q->i + 2] + ri * c->n[2];

	if (cf->crust_h <= 0 || q->fn <= 0 || top - zc > cf->crust_h)
		return;
	c->kbn = cf->crust_E * M_PI * rb * rb / (ri + rj);
	c->kbs = c->kbn / cf->pb_kn_ks;
	c->kn += c->kbn;
	c->ks += c->kbs;
	c->area = M_PI * rb * rb;
	c->pb = c->pbi = c->bonded = 1;
	d->npb++;
}

/* The gravel's contact bonds (dem.bond_tensile_kPa, dem.bond_shear_kPa): every pair touching
 * when the layer was made is bonded, over π r̄² (r̄ the smaller radius); the bond adds no
 * stiffness (PFC's linear contact bond), it holds the contact in tension and from sliding. */
static void contact_bond(struct tw_demc *d, struct cont *c, const struct tw_pcontact *q,
			 const struct tw_cfg *cf)
{
	double rb = fmin(d->r[q->i], d->r[q->j]);

	if ((cf->bond_sn <= 0 && cf->bond_ss <= 0) || q->fn <= 0)
		return;
	c->abond = M_PI * rb * rb;
	c->cb0 = c->cb = c->bonded = 1;
	d->ncb++;
}

/* ---- building ------------------------------------------------------------------------------ */

int tw_demc_coarse_bond(const struct tw_cfg *cf, double R, double g, struct tw_demc_bond *b)
{
	struct tw_il_mat mat = {cf->il_modulus, cf->pb_modulus, cf->pb_kn_ks, cf->pb_sn, cf->pb_ss};
	int rc;

	memset(b, 0, sizeof(*b));
	if (g >= cf->il_thickness)
		return 0;
	rc = tw_il_mean_field(&mat, R, g, cf->il_thickness, b);
	if (rc <= 0)
		return rc;
	/* the composite's bond: one normal stiffness (the bond's own: the layer at rest
	 * carries only the beam's weight, so its contacts open under any tension), no moment
	 * stiffness (docs/twin-dem.md: the interlayer), and the areas over which pb_tensile and
	 * pb_shear give the layer's strengths */
	b->kn_t *= cf->il_coverage;
	b->ks *= cf->il_coverage;
	b->Fn_max *= cf->il_coverage;
	b->Fs_max *= cf->il_coverage;
	b->kn_c = b->kn_t;
	b->kr = 0;
	b->area_s = cf->pb_ss > 0 ? b->Fs_max / cf->pb_ss : b->area;
	b->area = cf->pb_sn > 0 ? b->Fn_max / cf->pb_sn : b->area;
	return 1;
}

static void face_at(const struct tw_fd *fd, double x, double y, int node[4], double N[4])
{
	const struct tw_block *B = &fd->blk[0];
	double sx = x / fd->h[0], sy = y / fd->h[1];
	int i = (int)floor(sx), j = (int)floor(sy);
	double fx, fy;

	if (i < 0)
		i = 0;
	if (i > B->nx - 1)
		i = B->nx - 1;
	if (j < 0)
		j = 0;
	if (j > B->ny - 1)
		j = B->ny - 1;
	fx = sx - i, fy = sy - j;
	if (fx < 0)
		fx = 0;
	if (fx > 1)
		fx = 1;
	if (fy < 0)
		fy = 0;
	if (fy > 1)
		fy = 1;
	for (int q = 0; q < 4; q++) {
		int a = q & 1, b = q >> 1;
		node[q] = B->node0 + (i + a) + (B->nx + 1) * (j + b);
		N[q] = (a ? fx : 1 - fx) * (b ? fy : 1 - fy);
	}
}

void tw_demc_destroy(struct tw_demc *d)
{
	if (!d)
		return;
	tw_fd_free(&d->fd);
	tw_packing_free(&d->pk);
	tw_sp_free(&d->K);
	free(d->c);
	free(d->x);
	free(d->dr);
	free(d->Tp);
	free(d->u);
	free(d->R);
	free(d->R0);
	free(d->du);
	free(d->tmp);
	free(d->fc);
	free(d->Fprev);
	free(d->Gprev);
	free(d->ut);
	free(d->tmp2);
	free(d->rest_u);
	free(d->rest_rhs);
	free(d->rest_c);
	for (int k = 0; k < AND_M; k++) {
		free(d->dG[k]);
		free(d->dF[k]);
	}
	free(d);
}

static int create_on(struct tw_demc **out, struct tw_specimen *sp, struct tw_packing *given);

int tw_demc_create(struct tw_demc **out, struct tw_specimen *sp)
{
	return create_on(out, sp, NULL);
}

int tw_demc_create_packed(struct tw_demc **out, struct tw_specimen *sp, struct tw_packing *pk)
{
	return create_on(out, sp, pk);
}

/* The composite on the packing given (taken over), or on the layer's cached packing. */
static int create_on(struct tw_demc **out, struct tw_specimen *sp, struct tw_packing *given)
{
	struct tw_model *m = sp->model;
	const struct tw_cfg *cf = &m->cfg;
	const struct tc_config *rig = m->rig;
	struct tw_demc *d = calloc(1, sizeof(*d));
	struct tw_fd_params p = {0};
	struct tw_dem probe;
	double shift, *lid = NULL;
	struct tw_demc_bond cb;
	double fscale = 1.0; /* forces at rest are the compaction's, whatever the modulus */
	int rc, cap;

	*out = NULL;
	if (!d)
		return tc_err(-ENOMEM, "twin: out of memory");
	d->sp = sp;
	d->mu = cf->friction;
	d->mu_wall = cf->wall_friction;
	d->mu_il = cf->il_friction;
	d->roll_mu = cf->roll_mu;
	d->debug_it = getenv("TCRIG_TWIN_DEBUG") && atoi(getenv("TCRIG_TWIN_DEBUG")) >= 2;
	if (given) {
		d->pk = *given;
		memset(given, 0, sizeof(*given));
		rc = 0;
	} else {
		rc = tw_packing_get(cf, sp->L, sp->W, sp->Hg, &d->pk);
	}
	if (rc < 0) {
		free(d);
		return rc;
	}
	/* the beam, whole */
	p.quarter = 0;
	p.L = sp->L, p.W = sp->W, p.H = sp->H, p.Hg = sp->Hg, p.h = cf->zone;
	p.hxy = tw_composite_xy(cf);
	p.E_a = rig->mixture.E_MPa * 1e6;
	p.nu_a = rig->mixture.nu;
	p.rho_a = rig->mixture.density_kg_m3;
	p.no_factor = 1;
	rc = tw_fd_build(&d->fd, &p);
	if (rc < 0) {
		tw_packing_free(&d->pk);
		free(d);
		return rc;
	}
	d->fd.Hg = sp->Hg;
	d->fd.blk[0].origin[2] = sp->Hg;
	for (int z = 0; z < d->fd.nzone; z++)
		d->fd.zc[3 * z + 2] = sp->Hg + (d->fd.zc[3 * z + 2]);
	d->np = d->pk.n;
	d->x = malloc((size_t)d->np * 3 * sizeof(double));
	d->dr = calloc((size_t)d->np, sizeof(double));
	d->Tp = calloc((size_t)d->np, sizeof(double));
	if (!d->x || !d->dr || !d->Tp) {
		tw_demc_destroy(d);
		return tc_err(-ENOMEM, "twin: out of memory");
	}
	d->r = d->pk.r;
	/* the layer's top (its highest particle) under the beam's face at Hg */
	shift = sp->Hg - d->pk.H;
	d->z0 = shift;
	for (int i = 0; i < d->np; i++) {
		d->x[3 * i] = d->pk.x[3 * i];
		d->x[3 * i + 1] = d->pk.x[3 * i + 1];
		d->x[3 * i + 2] = d->pk.x[3 * i + 2] + shift;
	}
	/* contacts: the packing's pairs and walls, then the beam's face */
	memset(&probe, 0, sizeof(probe));
	probe.E = cf->contact_modulus;
	probe.kn_ks = cf->kn_ks;
	cap = d->pk.nc + d->np;
	d->c = calloc((size_t)cap, sizeof(*d->c));
	if (!d->c) {
		tw_demc_destroy(d);
		return tc_err(-ENOMEM, "twin: out of memory");
	}
	lid = calloc((size_t)d->np * 4, sizeof(double));
	if (!lid) {
		tw_demc_destroy(d);
		return tc_err(-ENOMEM, "twin: out of memory");
	}
	for (int k = 0; k < d->pk.nc; k++) {
		const struct tw_pcontact *q = &d->pk.c[k];
		struct cont *c;
		double nn = 0;

		if (q->j == -6) { /* the lid: where the beam lies on the layer */
			lid[4 * q->i] = q->fn;
			for (int a = 0; a < 3; a++)
				lid[4 * q->i + 1 + a] = -q->ft[a];
			continue;
		}
		c = &d->c[d->nc++];

		c->i = q->i;
		if (q->j >= 0) {
			c->type = C_PAIR;
			c->j = q->j;
			for (int a = 0; a < 3; a++) {
				c->n[a] = d->x[3 * q->j + a] - d->x[3 * q->i + a];
				nn += c->n[a] * c->n[a];
			}
			nn = sqrt(nn);
			for (int a = 0; a < 3; a++)
				c->n[a] /= nn;
			c->ai = d->r[q->i];
			c->aj = d->r[q->j];
			tw_dem_contact_k(&probe, d->r[q->i], d->r[q->j], &c->kn, &c->ks);
			c->rbar = d->r[q->i] * d->r[q->j] / (d->r[q->i] + d->r[q->j]);
			contact_bond(d, c, q, cf);
			crust_bond(d, c, q, cf, sp->Hg - shift);
		} else {
			int w = -(q->j + 1);
			c->type = C_WALL;
			c->j = w;
			c->n[w >> 1] = (w & 1) ? 1 : -1;
			c->ai = d->r[q->i];
			tw_dem_contact_k(&probe, d->r[q->i], 0, &c->kn, &c->ks);
			c->rbar = d->r[q->i];
		}
		/* rolling resistance of the gravel's contacts, pairs and mould walls */
		c->kr = cf->roll_mu > 0 ? c->ks * c->rbar * c->rbar : 0;
		/* the forces at rest are set by the compaction stress and gravity, not by the
		 * modulus: a packing made at another modulus holds the same forces with slightly
		 * different overlaps (10⁻³ of a radius), so they are kept as made */
		c->fn0 = c->fn0r = q->fn * fscale;
		c->gap0 = c->gap0r = q->gap;
		/* wall 4 is the floor (axis 2, its normal down) */
		if (c->type == C_WALL && c->fn0 > 0 &&
		    (cf->dem_walls == TW_WALLS_HELD || (cf->dem_walls == TW_WALLS_FLOOR && c->j == 4)))
			c->held = c->bonded = 1;
		/* the force at rest stored is on j (pairs) or on the particle (walls: the wall's
		 * tangential force on the particle) */
		for (int a = 0; a < 3; a++)
			c->ft0[a] = (c->type == C_PAIR ? q->ft[a] : -q->ft[a]) * fscale;
		memcpy(c->ftc, c->ft0, sizeof(c->ftc));
	}
	for (int i = 0; i < d->np; i++) {
		double top = d->x[3 * i + 2] + d->r[i], g = sp->Hg - top;
		struct cont *c;
		int bonded;

		if (g > cf->il_thickness + 0.5e-3)
			continue;
		bonded = tw_demc_coarse_bond(cf, d->r[i], g, &cb);
		if (bonded < 0) {
			free(lid);
			tw_demc_destroy(d);
			return bonded;
		}
		c = &d->c[d->nc++];
		c->i = i;
		c->n[2] = 1;
		c->ai = d->r[i];
		face_at(&d->fd, d->x[3 * i], d->x[3 * i + 1], c->node, c->N);
		if (bonded) {
			c->type = C_BOND;
			c->bonded = 1;
			c->kn = cb.kn_t;
			c->ks = cb.ks;
			c->kn0 = c->kn;
			c->ks0 = c->ks;
			c->area = cb.area;
			c->area_s = cb.area_s;
			d->nb++;
		} else {
			c->type = C_FACE; /* near the face, not reached by the coat */
			tw_dem_contact_k(&probe, d->r[i], 0, &c->kn, &c->ks);
			c->fn0 = 0;
		}
		c->gap0 = c->gap0r = g > 0 ? g : 0;
		/* the beam's weight at rest, as the lid carried it */
		c->fn0 = c->fn0r = lid[4 * i];
		for (int a = 0; a < 2; a++)
			c->ft0[a] = lid[4 * i + 1 + a];
		memcpy(c->ftc, c->ft0, sizeof(c->ftc));
	}
	free(lid);
	d->nbeq = d->fd.neq;
	d->ndof = 6 * d->np + d->nbeq;
	d->u = calloc((size_t)d->ndof, sizeof(double));
	d->R = calloc((size_t)d->ndof, sizeof(double));
	d->R0 = calloc((size_t)d->ndof, sizeof(double));
	d->du = calloc((size_t)d->ndof, sizeof(double));
	d->tmp = calloc((size_t)d->ndof, sizeof(double));
	d->fc = calloc((size_t)d->ndof, sizeof(double));
	d->Fprev = calloc((size_t)d->ndof, sizeof(double));
	d->Gprev = calloc((size_t)d->ndof, sizeof(double));
	d->ut = calloc((size_t)d->ndof, sizeof(double));
	d->tmp2 = calloc((size_t)d->ndof, sizeof(double));
	for (int k = 0; k < AND_M; k++) {
		d->dG[k] = calloc((size_t)d->ndof, sizeof(double));
		d->dF[k] = calloc((size_t)d->ndof, sizeof(double));
	}
	if (!d->u || !d->R || !d->R0 || !d->du || !d->tmp || !d->fc || !d->Fprev || !d->Gprev || !d->ut || !d->tmp2 ||
	    !d->dF[AND_M - 1]) {
		tw_demc_destroy(d);
		return tc_err(-ENOMEM, "twin: out of memory");
	}
	if (!cf->quiet)
		tc_info("twin: DEM composite: %d particles, %d contacts, %d bonds to the beam, "
			"%d bonded pairs in the crust, %d gravel contact bonds, %d unknowns",
			d->np, d->nc, d->nb, d->npb, d->ncb, d->ndof);
	rc = assemble_rest(d);
	if (rc < 0) {
		tw_demc_destroy(d);
		return rc;
	}
	/* the packing's own imbalance at rest is not the beam's doing */
	contact_forces(d, d->u, d->R0);
	*out = d;
	return 0;
}

void tw_demc_reset(struct tw_demc *d)
{
	memset(d->u, 0, (size_t)d->ndof * sizeof(double));
	(void)tw_fd_reset(&d->fd); /* the DEM composite's beam has no supports: nothing to fail */
	for (int k = 0; k < d->nc; k++) {
		struct cont *c = &d->c[k];
		memcpy(c->ftc, c->ft0, sizeof(c->ftc));
		memset(c->sc, 0, sizeof(c->sc));
		memset(c->mrc, 0, sizeof(c->mrc));
		memset(c->thc, 0, sizeof(c->thc));
		c->fn0 = c->fn0r;
		c->gap0 = c->gap0r;
		if (c->pb && !c->pbi) {
			c->kn += c->kbn;
			c->ks += c->kbs;
		}
		c->pbi = c->pb;
		c->cb = c->cb0;
		if (c->type == C_PAIR)
			c->bonded = c->pbi || c->cb;
		if (c->type == C_WALL)
			c->bonded = c->held;
		if (c->type == C_BOND) {
			c->bonded = 1;
			c->kn = c->kn0;
			c->ks = c->ks0;
			c->smax = 0;
		}
	}
	d->want_rest = !d->k_is_rest; /* the fixed point starts again on the matrix at rest */
	d->stall_skip = 0;
	if (d->want_rest)
		d->tangent = 1;
	d->broken = 0;
	d->cb_broken = 0;
	d->max_bond_stress = 0;
	d->worst_ratio = 0;
	d->worst_t = 0;
	d->worst_step = 0;
	d->run_steps = d->run_unconverged = d->run_iterations = 0;
	d->at_reset = 1;
	d->stale = 1; /* a run repeats the last: its first update refactors as the last's did */
}

/* The solve at rest again, if nothing it depends on has changed: 1 if restored. */
static int rest_restore(struct tw_demc *d)
{
	const struct tw_cfg *cf = &d->sp->model->cfg;

	if (!d->rest_valid || d->rest_tol != cf->dem_tol || d->rest_cap != cf->dem_max_iter ||
	    memcmp(d->rest_rhs, d->fd.rhs, (size_t)d->nbeq * sizeof(double)) != 0 ||
	    memcmp(d->rest_p, cf->p, sizeof(d->rest_p)) != 0 ||
	    memcmp(d->rest_enabled, cf->enabled, sizeof(d->rest_enabled)) != 0)
		return 0;
	memcpy(d->u, d->rest_u, (size_t)d->ndof * sizeof(double));
	memcpy(d->c, d->rest_c, (size_t)d->nc * sizeof(*d->c));
	d->last_ratio = d->rest_ratio;
	d->max_bond_stress = d->rest_mbs;
	return 1;
}

static void rest_save(struct tw_demc *d)
{
	const struct tw_cfg *cf = &d->sp->model->cfg;

	if (!d->rest_u) {
		d->rest_u = malloc((size_t)d->ndof * sizeof(double));
		d->rest_rhs = malloc((size_t)d->nbeq * sizeof(double));
		d->rest_c = malloc((size_t)d->nc * sizeof(*d->c));
	}
	if (!d->rest_u || !d->rest_rhs || !d->rest_c || d->broken || d->cb_broken)
		return; /* no cache: each reset solves */
	memcpy(d->rest_u, d->u, (size_t)d->ndof * sizeof(double));
	memcpy(d->rest_rhs, d->fd.rhs, (size_t)d->nbeq * sizeof(double));
	memcpy(d->rest_c, d->c, (size_t)d->nc * sizeof(*d->c));
	memcpy(d->rest_p, cf->p, sizeof(d->rest_p));
	memcpy(d->rest_enabled, cf->enabled, sizeof(d->rest_enabled));
	d->rest_ratio = d->last_ratio;
	d->rest_tol = cf->dem_tol;
	d->rest_cap = cf->dem_max_iter;
	d->rest_mbs = d->max_bond_stress;
	d->rest_valid = 1;
}

/* Counts a step's convergence: whether it met the tolerance, and the worst ratio of a step
 * with its time and number (step 0 the state at rest). A NaN ratio is the worst there is. */
static void note_step(struct tw_demc *d, double t, int it, double ratio)
{
	const struct tw_cfg *cf = &d->sp->model->cfg;

	d->run_iterations += it;
	if (!(ratio < cf->dem_tol))
		d->run_unconverged++;
	if (d->run_steps == 0 ||
	    (!isnan(d->worst_ratio) && (isnan(ratio) || ratio > d->worst_ratio))) {
		d->worst_ratio = ratio;
		d->worst_t = t;
		d->worst_step = d->run_steps;
	}
	d->run_steps++;
}

/* R(u) = external load - internal forces, on every dof. Returns the unbalanced ratio. */
static double residual(struct tw_demc *d, const double *u, double *R)
{
	int off = 6 * d->np;
	double mean_c, unb = 0;

	d->mean_fc = mean_c = contact_forces(d, u, d->fc);
	/* the beam: its loads minus its stiffness times its displacements */
	tw_sp_matvec(&d->fd.sp, u + off, d->tmp);
	for (int e = 0; e < d->nbeq; e++)
		R[off + e] = d->fd.rhs[e] - d->tmp[e] + d->fc[off + e];
	for (int q = 0; q < off; q++)
		R[q] = d->fc[q] - d->R0[q];
	/* PFC's average ratio: the mean unbalanced force on the particles (and the beam's grid
	 * points) over the mean contact force */
	for (int i = 0; i < d->np; i++)
		unb += sqrt(R[6 * i] * R[6 * i] + R[6 * i + 1] * R[6 * i + 1] +
			    R[6 * i + 2] * R[6 * i + 2]);
	{
		double ub = 0;
		for (int e = 0; e < d->nbeq; e++)
			ub += fabs(R[off + e]);
		unb = (unb + ub / sqrt(3.0)) / (d->np + d->nbeq / 3.0);
	}
	return mean_c > 0 ? unb / mean_c : unb;
}

static double dot(const double *a, const double *b, int n)
{
	double s = 0;
	for (int i = 0; i < n; i++)
		s += a[i] * b[i];
	return s;
}

/* The particle hooks: each particle's radius change at the temperature of its centre. */
static void particle_growth(struct tw_demc *d)
{
	const struct tw_model *m = d->sp->model;

	for (int i = 0; i < d->np; i++) {
		const double *x = d->x + 3 * i;

		d->Tp[i] = tw_zone_T(d->sp, x[0], x[1], x[2]);
		d->dr[i] = tw_particle_radius(m, d->r[i], d->Tp[i]) - d->r[i];
	}
}

/* TCRIG_TWIN_DEBUG: a step's iterations and ratio, and where its unbalanced force is: the
 * share of it on the particles with no contact left closed (free to fall, with nothing in
 * the contact table to catch them) and on the beam's grid points. */
static void debug_step(const struct tw_demc *d, double t, int it, double ratio)
{
	int *held = calloc((size_t)d->np, sizeof(int)), loose = 0, nfloor = 0, nside = 0;
	unsigned char *walled = calloc((size_t)d->np, 1);
	double all = 0, on_loose = 0, on_beam = 0, on_floor = 0, on_side = 0;

	for (int k = 0; held && walled && k < d->nc; k++) {
		const struct cont *c = &d->c[k];

		/* wall 4: the mould's floor (axis 2, its normal down) */
		if (c->type == C_WALL && c->fn > 0)
			walled[c->i] |= c->j == 4 ? 1 : 2;
		if (c->fn > 0 || c->bonded) {
			held[c->i]++;
			if (c->type == C_PAIR)
				held[c->j]++;
		}
	}
	for (int i = 0; held && walled && i < d->np; i++) {
		const double *R = d->R + 6 * i;
		double f = sqrt(R[0] * R[0] + R[1] * R[1] + R[2] * R[2]);

		all += f;
		if (!held[i])
			loose++, on_loose += f;
		if (walled[i] & 1)
			nfloor++, on_floor += f;
		if (walled[i] & 2)
			nside++, on_side += f;
	}
	for (int e = 0; e < d->nbeq; e++)
		on_beam += fabs(d->R[6 * d->np + e]) / sqrt(3.0);
	all += on_beam;
	fprintf(stderr,
		"twin: dem step t=%.0f: %d iterations, ratio %.2e, refactors %d, broken %d; %d "
		"particles with no closed contact carry %.0f %% of the unbalanced force, the %d "
		"pressing on the mould's floor %.0f %%, the %d on its sides %.0f %%, the beam %.0f "
		"%%\n",
		t, it, ratio, d->refactors, d->broken, loose, all > 0 ? 100 * on_loose / all : 0,
		nfloor, all > 0 ? 100 * on_floor / all : 0, nside, all > 0 ? 100 * on_side / all : 0,
		all > 0 ? 100 * on_beam / all : 0);
	free(held);
	free(walled);
}

/* Anderson mixing on the fixed point u -> u + K⁻¹ R(u), whose residual F (K⁻¹ R) is in du;
 * hist: the updates since the history was last cleared. */
static void anderson_update(struct tw_demc *d, int hist)
{
	int n = d->ndof, mk = hist < AND_M ? hist : AND_M;
	double *F = d->du, A[AND_M][AND_M], b[AND_M], gam[AND_M];
	int ok = 1;

	if (hist > 0) {
		int slot = (hist - 1) % AND_M;
		for (int q = 0; q < n; q++) {
			d->dF[slot][q] = F[q] - d->Fprev[q];
			d->dG[slot][q] = (d->u[q] + F[q]) - d->Gprev[q];
		}
	}
	for (int q = 0; q < n; q++) {
		d->Fprev[q] = F[q];
		d->Gprev[q] = d->u[q] + F[q];
	}
	if (mk == 0) {
		for (int q = 0; q < n; q++)
			d->u[q] += F[q];
		return;
	}
	for (int a = 0; a < mk; a++) {
		for (int c = 0; c < mk; c++)
			A[a][c] = dot(d->dF[a], d->dF[c], n);
		A[a][a] *= 1 + 1e-10;
		b[a] = dot(d->dF[a], F, n);
	}
	/* Gaussian elimination with partial pivoting */
	for (int c = 0; c < mk && ok; c++) {
		int piv = c;
		for (int r = c + 1; r < mk; r++)
			if (fabs(A[r][c]) > fabs(A[piv][c]))
				piv = r;
		if (fabs(A[piv][c]) < 1e-300) {
			ok = 0;
			break;
		}
		for (int k = 0; k < mk; k++) {
			double s = A[c][k];
			A[c][k] = A[piv][k];
			A[piv][k] = s;
		}
		{
			double s = b[c];
			b[c] = b[piv];
			b[piv] = s;
		}
		for (int r = c + 1; r < mk; r++) {
			double f = A[r][c] / A[c][c];
			for (int k = c; k < mk; k++)
				A[r][k] -= f * A[c][k];
			b[r] -= f * b[c];
		}
	}
	for (int c = mk - 1; c >= 0 && ok; c--) {
		double s = b[c];
		for (int k = c + 1; k < mk; k++)
			s -= A[c][k] * gam[k];
		gam[c] = s / A[c][c];
	}
	for (int q = 0; q < n; q++) {
		double g = d->u[q] + F[q];
		for (int a = 0; ok && a < mk; a++)
			g -= gam[a] * d->dG[a][q];
		d->u[q] = g;
	}
}

/* A pair's own linear contact, without the crust's parallel bond beside it while that holds:
 * its normal force (compression positive, tension while bonded) and tangential force. */
static double pair_contact_part(const struct cont *c, double ft[3])
{
	double kn = c->kn - (c->pbi ? c->kbn : 0), ks = c->ks - (c->pbi ? c->kbs : 0);

	for (int a = 0; a < 3; a++)
		ft[a] = c->pbi ? c->ft0[a] - ks * c->s[a] : c->ft[a];
	return c->pbi ? c->fn0 - kn * c->dne : c->fn;
}

static double norm3v(const double v[3])
{
	return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

/* A bond to the beam's or the crust's normal and shear stress at the last evaluation, over
 * its strength's scale from the interlayer hooks (bonds to the beam only; b: their state). */
static void bond_stress(const struct tw_demc *d, struct cont *c, double *sn, double *ss,
			struct tc_bond_ctx *b, int *hooked)
{
	memset(b, 0, sizeof(*b));
	*sn = -c->fn / c->area;
	*ss = norm3v(c->ft) / (c->area_s > 0 ? c->area_s : c->area);
	b->shear_disp_m = norm3v(c->s);
	b->max_shear_m = fmax(c->smax, b->shear_disp_m);
	b->T_C = d->sp->model->T0;
	/* the interlayer hooks act on the bonds to the beam, not on the crust's */
	*hooked = c->type == C_BOND && tw_interlayer_scale(d->sp->model, b);
	if (*hooked) {
		*sn /= b->strength_scale > 0 ? b->strength_scale : 1e-30;
		*ss /= b->strength_scale > 0 ? b->strength_scale : 1e-30;
	}
}

/* A bond to the beam breaks: the contact is frictional and compression only from now on,
 * continuous with the force it carries (open where that is tension). */
static void unbond_face(struct cont *c)
{
	c->bonded = 0;
	if (c->fn > 0) {
		c->fn0 = c->fn + c->kn * c->dne;
	} else {
		c->fn0 = 0;
		c->gap0 = -c->dne;
	}
	if (c->fn > 0)
		memcpy(c->ftc, c->ft, sizeof(c->ftc));
	else
		memset(c->ftc, 0, sizeof(c->ftc));
	memcpy(c->sc, c->s, sizeof(c->sc));
}

/* TCRIG_TWIN_DEBUG: where a gravel contact bond broke, and by what (the pair's midpoint: its
 * distance from the nearer end and side of the layer, its depth below the face) */
static void debug_bond_break(const struct tw_demc *d, const struct cont *c, int tension)
{
	const struct tw_specimen *sp = d->sp;
	double m[3];

	for (int a = 0; a < 3; a++)
		m[a] = 0.5 * (d->x[3 * c->i + a] + d->x[3 * c->j + a]);
	fprintf(stderr,
		"twin: dem contact bond broken in %s, %.0f mm from an end, %.0f mm from a side, "
		"%.0f mm below the face\n",
		tension ? "tension" : "shear", 1e3 * fmin(m[0], sp->L - m[0]),
		1e3 * fmin(m[1], sp->W - m[1]), 1e3 * (sp->Hg - m[2]));
}

/* Breaks, at the last evaluation, every bond loaded beyond its strength (the bonds to the
 * beam and the crust's at their parallel bond's, a gravel contact bond at dem.bond_*: its
 * contact's tension over bond_sn π r̄², its shear force over bond_ss π r̄²; a strength of 0
 * never breaks). Returns how many broke. */
static int break_bonds(struct tw_demc *d)
{
	const struct tw_cfg *cf = &d->sp->model->cfg;
	int nb = 0;

	for (int k = 0; k < d->nc; k++) {
		struct cont *c = &d->c[k];
		struct tc_bond_ctx b;
		double sn, ss, ft[3], fn;
		int hooked;

		if (!c->bonded || c->type == C_WALL) /* the mould holds for good */
			continue;
		if (c->type == C_BOND) {
			bond_stress(d, c, &sn, &ss, &b, &hooked);
			if (sn > cf->pb_sn || ss > cf->pb_ss) {
				unbond_face(c);
				d->broken++, nb++;
			}
			continue;
		}
		/* a pair: its contact bond, the crust's parallel bond beside it */
		fn = pair_contact_part(c, ft);
		if (c->cb && ((cf->bond_sn > 0 && -fn > cf->bond_sn * c->abond) ||
			      (cf->bond_ss > 0 && norm3v(ft) > cf->bond_ss * c->abond))) {
			c->cb = 0;
			d->cb_broken++, nb++;
			if (getenv("TCRIG_TWIN_DEBUG"))
				debug_bond_break(d, c, -fn > cf->bond_sn * c->abond);
		}
		if (c->pbi) {
			bond_stress(d, c, &sn, &ss, &b, &hooked);
			if (sn > cf->pb_sn || ss > cf->pb_ss) {
				/* the crust's bond breaks: its contact is left, as it was */
				c->pbi = 0;
				c->kn -= c->kbn;
				c->ks -= c->kbs;
				d->k_stiffer = 1;
				d->broken++, nb++;
			}
		}
		if (!c->pbi && !c->cb) {
			/* its last bond gone: the linear contact goes on frictional from the force
			 * it carries (the limit applies from the next evaluation) */
			c->bonded = 0;
			memcpy(c->ftc, ft, sizeof(c->ftc));
			memcpy(c->sc, c->s, sizeof(c->sc));
		}
	}
	return nb;
}

/* Commits the contacts' state at the end of a step: the interlayer hooks' stiffness of the
 * bonds to the beam from the next step, the largest stress a bond to the beam or the crust
 * has carried, each contact's tangential force and slip and its rolling moment and rotation. */
static void commit_contacts(struct tw_demc *d)
{
	for (int k = 0; k < d->nc; k++) {
		struct cont *c = &d->c[k];

		if (c->bonded && (c->type == C_BOND || c->pbi)) {
			struct tc_bond_ctx b;
			double sn, ss;
			int hooked;

			bond_stress(d, c, &sn, &ss, &b, &hooked);
			c->smax = b.max_shear_m;
			if (hooked) {
				c->kn = c->kn0 * b.kn_scale;
				c->ks = c->ks0 * b.ks_scale;
			}
			if (sn > d->max_bond_stress)
				d->max_bond_stress = sn;
			if (ss > d->max_bond_stress)
				d->max_bond_stress = ss;
		}
		memcpy(c->ftc, c->ft, sizeof(c->ftc));
		memcpy(c->sc, c->s, sizeof(c->sc));
		memcpy(c->mrc, c->mr, sizeof(c->mrc));
		memcpy(c->thc, c->th, sizeof(c->thc));
	}
}

/* The residual's size for the line search: its forces' and its moments over the particles'
 * radii, in one Euclidean norm, at the last residual. */
static double merit(const struct tw_demc *d)
{
	double s = 0;

	for (int i = 0; i < d->np; i++)
		for (int k = 0; k < 6; k++) {
			double v = d->R[6 * i + k] / (k < 3 ? 1 : d->r[i]);
			s += v * v;
		}
	for (int e = 6 * d->np; e < d->ndof; e++)
		s += d->R[e] * d->R[e];
	return sqrt(s);
}

/* Whether some contact's state differs from the one K's tangent was made for. */
static int state_changed(const struct tw_demc *d)
{
	for (int k = 0; k < d->nc; k++)
		if (state_code(&d->c[k]) != d->c[k].kst)
			return 1;
	return 0;
}

/* TCRIG_TWIN_DEBUG=2: each Newton update's ratio, merit, step length, and the contacts'
 * states it ends in. */
static void debug_iteration(const struct tw_demc *d, int it, double ratio, double m, double a)
{
	int n[4] = {0, 0, 0, 0}, ch = 0;

	for (int k = 0; k < d->nc; k++) {
		const struct cont *c = &d->c[k];

		n[c->bonded ? 3 : c->open ? 0 : 1 + c->slip]++;
		ch += state_code(c) != c->kst;
	}
	fprintf(stderr,
		"twin: dem   update %d: ratio %.3e, merit %.3e, step %.4g; open %d, stick %d, "
		"slip %d, bonded %d; %d changed state\n",
		it, ratio, m, a, n[0], n[1], n[2], n[3], ch);
}

/* K again for the contacts' states of the last evaluation, if forced, if it is Newton's
 * tangent, if a crust bond has broken (its stiffness is in K), or if a contact has opened or
 * closed since it was assembled (a gravel contact bond broken open among them). */
static int refactor_for_states(struct tw_demc *d, int force)
{
	int changed = force || d->tangent || d->k_stiffer, rc;

	for (int k = 0; k < d->nc && !changed; k++)
		changed = d->c[k].knear != near_in_K(d, &d->c[k]);
	if (!changed)
		return 0;
	rc = assemble(d, 0);
	if (rc < 0)
		return rc;
	d->tangent = 0;
	d->k_is_rest = 0;
	d->k_stiffer = 0;
	d->refactors++;
	return 0;
}

/* The fixed point u ← u + K⁻¹ R(u) on the contacts' last states, with Anderson mixing
 * (dem_tangent = 0). Returns the updates; *ratio: the ratio u ends with. */
static int solve_fixed_point(struct tw_demc *d, double *ratio)
{
	const struct tw_cfg *cf = &d->sp->model->cfg;
	int it, hist = 0, rc;

	if (d->tangent) {
		if (d->want_rest) {
			rc = assemble_rest(d);
			d->refactors++;
		} else {
			rc = refactor_for_states(d, 0);
		}
		if (rc < 0)
			return rc;
	}
	for (it = 0;; it++) {
		*ratio = residual(d, d->u, d->R);
		if (it == REFACTOR_AFTER && *ratio >= cf->dem_tol && !d->at_reset) {
			/* slow: K again for the states the step has reached, the history dropped
			 * (not at rest: the state at rest is restored by later resets, and the
			 * matrix it was solved on with it). Where that did not bring a step to
			 * the tolerance (a mechanism: the frictional mould), the next few steps
			 * do without, a refactorisation costing some twenty updates. */
			if (d->stall_skip > 0) {
				d->stall_skip--;
			} else {
				rc = refactor_for_states(d, 0);
				if (rc < 0)
					return rc;
				hist = 0;
				d->stall_tried = 1;
			}
		}
		if (*ratio < cf->dem_tol && it > 0) {
			rc = break_bonds(d);
			if (rc == 0)
				break;
			/* a new problem: the history is another's, and K is made again with the
			 * broken pairs as they stand (a bond's stiffness left in K where the
			 * contact now carries none stalls the iteration on that mode) */
			hist = 0;
			*ratio = residual(d, d->u, d->R);
			rc = refactor_for_states(d, 0);
			if (rc < 0)
				return rc;
		}
		if (it >= cf->dem_max_iter)
			break;
		rc = tw_sp_solve(&d->K, d->R, d->du);
		if (rc < 0)
			return rc;
		anderson_update(d, hist++);
	}
	if (d->stall_tried && !(*ratio < cf->dem_tol))
		d->stall_skip = STALL_SKIP;
	d->stall_tried = 0;
	return it;
}

/* The slope of the energy along the update du from u, at u + a du, with the contacts'
 * limits held (a Tresca problem: its energy is convex) */
static double slope(struct tw_demc *d, double a)
{
	for (int q = 0; q < d->ndof; q++)
		d->ut[q] = d->u[q] + a * d->du[q];
	d->lag = 1;
	(void)residual(d, d->ut, d->tmp2);
	d->lag = 0;
	return -dot(d->tmp2, d->du, d->ndof);
}

/* The step along du that minimises the energy of the contacts with their friction and
 * rolling limits held at u's (convex along the line: its slope rises): the full step while
 * the energy still falls there, else regula falsi on the slope, bracketed, a few times. */
static double line_search(struct tw_demc *d)
{
	double a = 0, ga = -dot(d->R, d->du, d->ndof), b = 1, gb, x = 1;

	if (!(ga < 0))
		return 1;
	gb = slope(d, 1);
	if (gb <= 0)
		return 1;
	for (int k = 0; k < NEWTON_CUTS; k++) {
		double gx;

		x = a - ga * (b - a) / (gb - ga);
		gx = slope(d, x);
		if (fabs(gx) < 1e-3 * fabs(ga))
			break;
		if (gx < 0)
			a = x, ga = gx;
		else
			b = x, gb = gx;
	}
	return x;
}

/* Semismooth Newton on the contacts' states (dem_tangent = 1): each update solves the
 * tangent of the state the residual found (refactored whenever a contact has changed state:
 * opened, closed, started or stopped sliding or rolling, lost its bond) and is cut back by
 * halves while it does not lower the residual (merit), at most NEWTON_CUTS times. At the
 * tolerance the bonds loaded beyond their strength break and the iteration goes on from
 * there. Returns the updates; *ratio: the ratio u ends with. */
static int solve_newton(struct tw_demc *d, double *ratio)
{
	const struct tw_cfg *cf = &d->sp->model->cfg;
	int it = 0, rc;
	double m0;

	*ratio = residual(d, d->u, d->R);
	m0 = merit(d);
	for (;;) {
		double alpha = 1, m1 = m0, r1 = *ratio;

		if (*ratio < cf->dem_tol && it > 0) {
			rc = break_bonds(d);
			if (rc == 0)
				break;
			*ratio = residual(d, d->u, d->R);
			m0 = merit(d);
			continue;
		}
		if (it >= cf->dem_max_iter)
			break;
		if (!d->tangent || d->stale || state_changed(d)) {
			rc = assemble(d, 1);
			if (rc < 0)
				return rc;
			d->tangent = 1;
			d->stale = 0;
			d->refactors++;
		}
		rc = tw_sp_solve(&d->K, d->R, d->du);
		if (rc < 0)
			return rc;
		it++;
		alpha = line_search(d);
		for (int q = 0; q < d->ndof; q++)
			d->ut[q] = d->u[q] + alpha * d->du[q];
		r1 = residual(d, d->ut, d->R);
		m1 = merit(d);
		d->cuts += alpha < 1;
		if (d->debug_it)
			debug_iteration(d, it, r1, m1, alpha);
		memcpy(d->u, d->ut, (size_t)d->ndof * sizeof(double));
		*ratio = r1;
		m0 = m1;
	}
	return it;
}

int tw_demc_solve(struct tw_demc *d, double t, double dt)
{
	const struct tw_cfg *cf = &d->sp->model->cfg;
	int it;
	double ratio = NAN;

	(void)dt;
	tw_fd_rhs(&d->fd);
	particle_growth(d);
	if (d->at_reset && rest_restore(d)) {
		d->at_reset = 0;
		memcpy(d->fd.u, d->u + 6 * d->np, (size_t)d->nbeq * sizeof(double));
		d->iterations += d->rest_it;
		note_step(d, t, d->rest_it, d->last_ratio);
		return d->rest_it;
	}
	/* it counts the updates of u; the ratio (and the contacts' state committed below) is
	 * always that of the u the step ends with */
	it = cf->dem_tangent ? solve_newton(d, &ratio) : solve_fixed_point(d, &ratio);
	if (it < 0)
		return it;
	commit_contacts(d);
	d->last_ratio = ratio;
	note_step(d, t, it, ratio);
	if (getenv("TCRIG_TWIN_DEBUG"))
		debug_step(d, t, it, ratio);
	/* the beam's displacements for its gauges */
	memcpy(d->fd.u, d->u + 6 * d->np, (size_t)d->nbeq * sizeof(double));
	d->iterations += it;
	if (d->at_reset) {
		d->at_reset = 0;
		d->rest_it = it;
		rest_save(d);
	}
	return it;
}

static void add_moment(double M[3], const double p[3], const double f[3])
{
	M[0] += p[1] * f[2] - p[2] * f[1];
	M[1] += p[2] * f[0] - p[0] * f[2];
	M[2] += p[0] * f[1] - p[1] * f[0];
}

void tw_demc_wall_balance(const struct tw_demc *d, double wall[6], double nodes[6])
{
	const struct tw_fd *fd = &d->fd;
	const struct tw_block *B = &fd->blk[0];
	int off = 6 * d->np, nx = B->nx + 1, ny = B->ny + 1;

	memset(wall, 0, 6 * sizeof(double));
	memset(nodes, 0, 6 * sizeof(double));
	for (int k = 0; k < d->nc; k++) {
		const struct cont *c = &d->c[k];
		double F[3], p[3] = {d->x[3 * c->i], d->x[3 * c->i + 1], fd->Hg};

		if (c->type != C_BOND && c->type != C_FACE)
			continue;
		for (int a = 0; a < 3; a++) {
			F[a] = c->fn * c->n[a] + c->ft[a]; /* on the face */
			wall[a] += F[a];
		}
		add_moment(wall + 3, p, F);
	}
	for (int n = B->node0; n < B->node0 + nx * ny * (B->nz + 1); n++) {
		int l = n - B->node0;
		double p[3] = {B->origin[0] + (l % nx) * fd->h[0],
			       B->origin[1] + (l / nx % ny) * fd->h[1],
			       B->origin[2] + (double)(l / (nx * ny)) * fd->h[2]};
		double f[3];

		for (int a = 0; a < 3; a++) {
			int e = fd->eq[3 * n + a];

			f[a] = e < 0 ? 0 : d->fc[off + e];
			nodes[a] += f[a];
		}
		add_moment(nodes + 3, p, f);
	}
}

void tw_demc_gravel_bonds(const struct tw_demc *d, int *made, int *broken)
{
	*made = d->ncb;
	*broken = d->cb_broken;
}

void tw_demc_info(const struct tw_demc *d, struct tc_twin_info *info)
{
	info->particles = d->np;
	tw_packing_info(&d->pk, info);
	info->bonds = d->nb;
	info->gravel_bonds = d->ncb;
	info->gravel_bonds_broken = d->cb_broken;
	info->zones = d->fd.nzone;
	info->worst_ratio = d->worst_ratio;
	info->mech_steps = (int)d->run_steps;
	info->unconverged = (int)d->run_unconverged;
	info->worst_t_s = d->worst_t;
	info->worst_step = (int)d->worst_step;
	info->mean_iterations = d->run_steps ? (double)d->run_iterations / d->run_steps : 0;
	info->tolerance = d->sp->model->cfg.dem_tol;
	info->max_iterations = d->sp->model->cfg.dem_max_iter;
	info->max_bond_MPa = d->max_bond_stress / 1e6;
	tc_strlcpy(info->packing, d->pk.path, sizeof(info->packing));
}

int tw_demc_vtk(const struct tw_demc *d, const char *path)
{
	FILE *f = fopen(path, "w");
	double *cf;

	if (!f)
		return tc_err(-errno, "%s: cannot write: %s", path, strerror(errno));
	cf = calloc((size_t)d->np * 3, sizeof(double));
	/* the sum of contact force magnitudes on each particle, and the force vector of its
	 * largest contact */
	for (int k = 0; cf && k < d->nc; k++) {
		const struct cont *c = &d->c[k];
		double F = fabs(c->fn);
		cf[3 * c->i] += F;
		if (c->type == C_PAIR)
			cf[3 * c->j] += F;
	}
	fprintf(f, "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" "
		   "byte_order=\"LittleEndian\">\n<PolyData>\n<Piece NumberOfPoints=\"%d\" "
		   "NumberOfVerts=\"%d\">\n<Points><DataArray type=\"Float64\" "
		   "NumberOfComponents=\"3\" format=\"ascii\">\n",
		d->np, d->np);
	for (int i = 0; i < d->np; i++)
		fprintf(f, "%.6g %.6g %.6g\n", d->x[3 * i], d->x[3 * i + 1], d->x[3 * i + 2]);
	fprintf(f, "</DataArray></Points>\n<Verts><DataArray type=\"Int32\" Name=\"connectivity\" "
		   "format=\"ascii\">\n");
	for (int i = 0; i < d->np; i++)
		fprintf(f, "%d\n", i);
	fprintf(f, "</DataArray><DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">\n");
	for (int i = 0; i < d->np; i++)
		fprintf(f, "%d\n", i + 1);
	fprintf(f, "</DataArray></Verts>\n<PointData Scalars=\"radius\" Vectors=\"displacement\">\n"
		   "<DataArray type=\"Float64\" Name=\"radius\" format=\"ascii\">\n");
	for (int i = 0; i < d->np; i++)
		fprintf(f, "%.12g\n", d->r[i] + d->dr[i]);
	fprintf(f, "</DataArray>\n<DataArray type=\"Float64\" Name=\"temperature\" "
		   "format=\"ascii\">\n");
	for (int i = 0; i < d->np; i++)
		fprintf(f, "%.12g\n", d->Tp[i]);
	fprintf(f, "</DataArray>\n<DataArray type=\"Float64\" Name=\"displacement\" "
		   "NumberOfComponents=\"3\" format=\"ascii\">\n");
	for (int i = 0; i < d->np; i++)
		fprintf(f, "%.6g %.6g %.6g\n", d->u[6 * i], d->u[6 * i + 1], d->u[6 * i + 2]);
	fprintf(f, "</DataArray>\n<DataArray type=\"Float64\" Name=\"contact_force\" "
		   "format=\"ascii\">\n");
	for (int i = 0; i < d->np; i++)
		fprintf(f, "%.6g\n", cf ? cf[3 * i] : 0.0);
	fprintf(f, "</DataArray>\n</PointData>\n</Piece>\n</PolyData>\n</VTKFile>\n");
	free(cf);
	return fclose(f) == 0 ? 0 : tc_err(-EIO, "%s: write failed", path);
}
