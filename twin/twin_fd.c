/*
 * twin_fd.c - the finite-difference continuum: box zones of the asphalt beam (and of a
 * continuum gravel layer under it), assembled once into a sparse stiffness matrix and factored
 * once (CHOLMOD); quasi-static equilibrium for the zones' eigenstrains (thermal, inelastic,
 * plastic) by direct solves, with
 *  - the free and reference beams on a lubricated base: a frictionless support that holds the
 *    beam up under its weight but not down (an active set of bottom grid points),
 *  - the `mc` gravel: Mohr–Coulomb plasticity with a tension cut-off at the zone centres, by
 *    the initial-strain method (the elastic factor, plastic strain as eigenstrain, iterated to
 *    an unbalanced-force ratio),
 *  - the tack coat of the continuum composite: bonded springs between the beam's bottom grid
 *    points and the gravel's top ones, the coarse-grained interlayer's stiffness per area,
 *  - external forces on grid points: the DEM's coupling wall.
 * A quarter of the specimen is modelled where it is symmetric (all but the DEM composite).
 */
#include "twin_internal.h"

#include <stdlib.h>
#include <string.h>

static int mesh_block(struct tw_fd *fd, int b, int nx, int ny, int nz, double ox, double oy,
		      double oz, int mat)
{
	struct tw_block *k = &fd->blk[b];

	k->nx = nx, k->ny = ny, k->nz = nz;
	k->origin[0] = ox, k->origin[1] = oy, k->origin[2] = oz;
	k->node0 = fd->nnode;
	k->zone0 = fd->nzone;
	k->mat = mat;
	fd->nnode += (nx + 1) * (ny + 1) * (nz + 1);
	fd->nzone += nx * ny * nz;
	return 0;
}

static int bnode(const struct tw_fd *fd, int b, int i, int j, int k)
{
	const struct tw_block *B = &fd->blk[b];

	return B->node0 + i + (B->nx + 1) * (j + (B->ny + 1) * k);
}

void tw_fd_free(struct tw_fd *fd)
{
	free(fd->zn);
	free(fd->zmat);
	free(fd->zc);
	free(fd->zdepth);
	free(fd->eq);
	free(fd->spr);
	free(fd->sup_eq);
	free(fd->sup_sign);
	free(fd->sup_on);
	free(fd->sup_work);
	for (int h = 0; h < 2; h++) {
		free(fd->sup_pen[h]);
		free(fd->rhs_hist[h]);
	}
	free(fd->u);
	free(fd->rhs);
	free(fd->fg);
	free(fd->tmp);
	free(fd->eps);
	free(fd->ep);
	free(fd->ep_old);
	free(fd->mc_buf);
	free(fd->mc_u0);
	free(fd->mc_rows);
	free(fd->xeig);
	free(fd->yield);
	free(fd->ext);
	tw_sp_free(&fd->sp);
	memset(fd, 0, sizeof(*fd));
}

static int count_div(double len, double h, const char *what)
{
	int n = (int)lround(len / h);

	if (n < 1)
		return tc_err(-EINVAL, "twin: %s of %g mm is less than a zone (%g mm)", what,
			      len * 1e3, h * 1e3);
	return n;
}

/* mc's counts since the reset and its sub-step control as at the start: whole steps. */
static void mc_counters_reset(struct tw_fd *fd)
{
	fd->mc_worst = 0;
	fd->mc_unconverged = 0;
	fd->mc_halvings = 0;
	fd->mc_substeps = 0;
	fd->mc_h = 1;
	fd->mc_wait = 1;
	fd->mc_streak = 0;
}

int tw_fd_build(struct tw_fd *fd, const struct tw_fd_params *p)
{
	double Lx = p->quarter ? p->L / 2 : p->L, Wy = p->quarter ? p->W / 2 : p->W;
	double ox = p->quarter ? p->L / 2 : 0, oy = p->quarter ? p->W / 2 : 0;
	double hp = p->hxy > 0 ? p->hxy : p->h, Ev_g;
	int nx = count_div(Lx, hp, "the length"), ny = count_div(Wy, hp, "the width");
	int nz = count_div(p->H, p->h, "the height"), nzg = 0, crust_full = 0, crust_part = 0;
	struct tw_trip tr = {0};
	int rc = 0;

	memset(fd, 0, sizeof(*fd));
	if (nx < 0 || ny < 0 || nz < 0)
		return -EINVAL;
	fd->quarter = p->quarter;
	fd->L = p->L, fd->W = p->W, fd->H = p->H, fd->Hg = p->gravel_block ? p->Hg : 0;
	fd->h[0] = Lx / nx, fd->h[1] = Wy / ny, fd->h[2] = p->H / nz;
	mesh_block(fd, 0, nx, ny, nz, ox, oy, fd->Hg, 0);
	fd->nblk = 1;
	if (p->gravel_block) {
		nzg = count_div(p->Hg, p->h, "the gravel layer");
		if (nzg < 0)
			return -EINVAL;
		mesh_block(fd, 1, nx, ny, nzg, ox, oy, 0, 1);
		fd->nblk = 2;
	}
	tw_elastic_init(&fd->el[0], p->E_a, p->nu_a, fd->h[0], fd->h[1], fd->h[2]);
	Ev_g = p->Ev_ratio_g > 0 ? p->E_g * p->Ev_ratio_g : p->E_g;
	if (p->gravel_block)
		tw_elastic_init_cross(&fd->el[1], p->E_g, Ev_g, p->nu_g, fd->h[0], fd->h[1],
				      p->Hg / nzg);
	/* the bound crust: the gravel's top layers of zones that the tack coat reaches (material
	 * 2, isotropic: cemented), and the layer it ends in at the moduli of the bound fraction
	 * of it (3, Voigt, each of the gravel's E_h and E_v towards the crust's) */
	if (p->gravel_block && p->crust_h > 0) {
		double hz = p->Hg / nzg, s = p->crust_h / hz, f;

		if (s > nzg)
			s = nzg;
		crust_full = (int)floor(s);
		f = s - crust_full;
		tw_elastic_init(&fd->el[2], p->E_c, p->nu_c, fd->h[0], fd->h[1], hz);
		tw_elastic_init_cross(&fd->el[3], p->E_g + f * (p->E_c - p->E_g),
				      Ev_g + f * (p->E_c - Ev_g), p->nu_g + f * (p->nu_c - p->nu_g),
				      fd->h[0], fd->h[1], hz);
		crust_part = f > 0 && crust_full < nzg;
	}

	fd->zn = calloc((size_t)fd->nzone, sizeof(*fd->zn));
	fd->zmat = calloc((size_t)fd->nzone, 1);
	fd->zc = calloc((size_t)fd->nzone * 3, sizeof(double));
	fd->zdepth = calloc((size_t)fd->nzone, sizeof(double));
	fd->eq = malloc((size_t)fd->nnode * 3 * sizeof(int));
	fd->eps = calloc((size_t)fd->nzone, sizeof(double));
	fd->ep = calloc((size_t)fd->nzone * 6, sizeof(double));
	fd->ep_old = calloc((size_t)fd->nzone * 6, sizeof(double));
	fd->xeig = calloc((size_t)fd->nzone * 6, sizeof(double));
	fd->yield = calloc((size_t)fd->nzone, 1);
	if (!fd->zn || !fd->zmat || !fd->zc || !fd->zdepth || !fd->eq || !fd->eps || !fd->ep ||
	    !fd->ep_old || !fd->xeig || !fd->yield) {
		tw_fd_free(fd);
		return tc_err(-ENOMEM, "twin: out of memory for the mesh");
	}
	/* zones */
	for (int b = 0; b < fd->nblk; b++) {
		const struct tw_block *B = &fd->blk[b];
		double hz = b == 0 ? fd->h[2] : p->Hg / nzg;

		for (int k = 0; k < B->nz; k++)
			for (int j = 0; j < B->ny; j++)
				for (int i = 0; i < B->nx; i++) {
					int z = B->zone0 + i + B->nx * (j + B->ny * k);

					for (int c = 0; c < 8; c++)
						fd->zn[z][c] = bnode(fd, b, i + (c & 1),
								     j + ((c >> 1) & 1), k + (c >> 2));
					fd->zmat[z] = (unsigned char)B->mat;
					if (b == 1 && B->nz - 1 - k < crust_full)
						fd->zmat[z] = 2;
					else if (b == 1 && B->nz - 1 - k == crust_full &&
						 crust_part)
						fd->zmat[z] = 3;
					fd->zc[3 * z] = B->origin[0] + (i + 0.5) * fd->h[0];
					fd->zc[3 * z + 1] = B->origin[1] + (j + 0.5) * fd->h[1];
					fd->zc[3 * z + 2] = B->origin[2] + (k + 0.5) * hz;
					fd->zdepth[z] = b == 0 ? (p->H - (k + 0.5) * hz) / p->H : NAN;
				}
	}
	/* fixed degrees of freedom */
	for (int n = 0; n < 3 * fd->nnode; n++)
		fd->eq[n] = 0;
	for (int b = 0; b < fd->nblk; b++) {
		const struct tw_block *B = &fd->blk[b];

		for (int k = 0; k <= B->nz; k++)
			for (int j = 0; j <= B->ny; j++)
				for (int i = 0; i <= B->nx; i++) {
					int n = bnode(fd, b, i, j, k);

					if (p->quarter && i == 0)
						fd->eq[3 * n] = -1;
					if (p->quarter && j == 0)
						fd->eq[3 * n + 1] = -1;
					if (b == 1 && k == 0) /* the mould's rigid bottom */
						fd->eq[3 * n] = fd->eq[3 * n + 1] =
							fd->eq[3 * n + 2] = -1;
				}
	}
	fd->neq = 0;
	for (int n = 0; n < 3 * fd->nnode; n++)
		fd->eq[n] = fd->eq[n] < 0 ? -1 : fd->neq++;
	fd->u = calloc((size_t)fd->neq, sizeof(double));
	fd->rhs = calloc((size_t)fd->neq, sizeof(double));
	fd->fg = calloc((size_t)fd->neq, sizeof(double));
	fd->tmp = calloc((size_t)fd->neq, sizeof(double));
	fd->ext = calloc((size_t)fd->neq, sizeof(double));
	if (!fd->u || !fd->rhs || !fd->fg || !fd->tmp || !fd->ext) {
		tw_fd_free(fd);
		return tc_err(-ENOMEM, "twin: out of memory for the mesh");
	}
	/* assembly: zones */
	for (int z = 0; z < fd->nzone && rc >= 0; z++) {
		const struct tw_elastic *el = &fd->el[fd->zmat[z]];
		double rho = fd->zmat[z] ? p->rho_g : p->rho_a;

		for (int a = 0; a < 24; a++) {
			int ea = fd->eq[3 * fd->zn[z][a / 3] + a % 3];

			if (ea < 0)
				continue;
			if (a % 3 == 2)
				fd->fg[ea] -= rho * TW_G * el->V / 8;
			for (int c = 0; c < 24 && rc >= 0; c++) {
				int ec = fd->eq[3 * fd->zn[z][c / 3] + c % 3];

				if (ec >= ea)
					rc = tw_trip_add(&tr, ea, ec, el->Ke[a][c]);
			}
		}
	}
	/* the interlayer springs of a continuum composite */
	if (p->gravel_block && rc >= 0) {
		const struct tw_block *B = &fd->blk[0];

		fd->spr = calloc((size_t)(B->nx + 1) * (B->ny + 1), sizeof(*fd->spr));
		if (!fd->spr)
			rc = -ENOMEM;
		for (int j = 0; j <= B->ny && rc >= 0; j++)
			for (int i = 0; i <= B->nx && rc >= 0; i++) {
				double wa = (i == 0 || i == B->nx) ? 0.5 : 1.0;
				double wb = (j == 0 || j == B->ny) ? 0.5 : 1.0;
				double A = wa * wb * fd->h[0] * fd->h[1];
				struct tw_spring *s = &fd->spr[fd->nspr++];

				s->a = bnode(fd, 0, i, j, 0);
				s->b = bnode(fd, 1, i, j, fd->blk[1].nz);
				s->kn = p->kn_area * A;
				s->ks = p->ks_area * A;
				for (int c = 0; c < 3 && rc >= 0; c++) {
					double k = c == 2 ? s->kn : s->ks;
					int ea = fd->eq[3 * s->a + c], eb = fd->eq[3 * s->b + c];

					if (ea >= 0)
						rc = tw_trip_add(&tr, ea, ea, k);
					if (eb >= 0 && rc >= 0)
						rc = tw_trip_add(&tr, eb, eb, k);
					if (ea >= 0 && eb >= 0 && rc >= 0)
						rc = tw_trip_add(&tr, ea, eb, -k);
				}
			}
	}
	/* unilateral supports: the lubricated base under a beam, the mould's side walls beside a
	 * continuum gravel; a penalty spring per grid point, in contact or not */
	if (rc >= 0) {
		int cap = 0, nb = p->support ? (fd->blk[0].nx + 1) * (fd->blk[0].ny + 1) : 0;

		if (p->gravel_block) {
			const struct tw_block *G = &fd->blk[1];
			cap = 2 * (G->nz + 1) * (G->nx + G->ny + 2);
		}
		cap += nb;
		fd->sup_eq = calloc((size_t)cap + 1, sizeof(int));
		fd->sup_sign = calloc((size_t)cap + 1, 1);
		fd->sup_on = calloc((size_t)cap + 1, 1);
		fd->sup_work = calloc((size_t)cap + 1, sizeof(int));
		if (!fd->sup_eq || !fd->sup_sign || !fd->sup_on || !fd->sup_work)
			rc = -ENOMEM;
		fd->k_pen = 100.0 * fd->el[0].Ke[2][2];
		if (p->support)
			for (int j = 0; j <= fd->blk[0].ny && rc >= 0; j++)
				for (int i = 0; i <= fd->blk[0].nx && rc >= 0; i++) {
					int e = fd->eq[3 * bnode(fd, 0, i, j, 0) + 2];
					fd->sup_eq[fd->nsup] = e;
					fd->sup_sign[fd->nsup++] = -1;
				}
		if (p->gravel_block) {
			const struct tw_block *G = &fd->blk[1];

			for (int k = 1; k <= G->nz && rc >= 0; k++) {
				for (int j = 0; j <= G->ny; j++) {
					int e = fd->eq[3 * bnode(fd, 1, G->nx, j, k)];
					if (e >= 0) {
						fd->sup_eq[fd->nsup] = e;
						fd->sup_sign[fd->nsup++] = +1;
					}
				}
				for (int i = 0; i <= G->nx; i++) {
					int e = fd->eq[3 * bnode(fd, 1, i, G->ny, k) + 1];
					if (e >= 0) {
						fd->sup_eq[fd->nsup] = e;
						fd->sup_sign[fd->nsup++] = +1;
					}
				}
			}
		}
		for (int s = 0; s < fd->nsup && rc >= 0; s++) {
			fd->sup_on[s] = 1;
			rc = tw_trip_add(&tr, fd->sup_eq[s], fd->sup_eq[s], fd->k_pen);
		}
	}
	if (rc >= 0)
		rc = tw_sp_init(&fd->sp);
	fd->sp.simplicial = fd->nsup > 0;
	fd->debug = getenv("TCRIG_TWIN_DEBUG") != NULL;
	fd->mc_max_halvings = TW_MC_HALVINGS_DEFAULT;
	mc_counters_reset(fd);
	if (rc >= 0)
		rc = tw_sp_build(&fd->sp, fd->neq, tr.r, tr.c, tr.v, tr.n);
	if (rc >= 0 && !p->no_factor)
		rc = tw_sp_factor(&fd->sp);
	tw_trip_free(&tr);
	if (rc < 0) {
		if (rc == -ENOMEM)
			tc_err(rc, "twin: out of memory assembling the mesh");
		tw_fd_free(fd);
		return rc;
	}
	return 0;
}

/* f += V Bcᵀ D e for a zone's eigenstrain e (6). */
static void add_eigen_load(const struct tw_fd *fd, int z, const double e[6], double *f)
{
	const struct tw_elastic *el = &fd->el[fd->zmat[z]];
	double s[6];

	for (int i = 0; i < 6; i++) {
		s[i] = 0;
		for (int k = 0; k < 6; k++)
			s[i] += el->D[i][k] * e[k];
	}
	for (int a = 0; a < 24; a++) {
		int ea = fd->eq[3 * fd->zn[z][a / 3] + a % 3];
		double v = 0;

		if (ea < 0)
			continue;
		for (int i = 0; i < 6; i++)
			v += el->Bc[i][a] * s[i];
		f[ea] += v * el->V;
	}
}

void tw_fd_zone_strain(const struct tw_fd *fd, int z, double e[6])
{
	const struct tw_elastic *el = &fd->el[fd->zmat[z]];
	double ue[24];

	for (int a = 0; a < 24; a++) {
		int ea = fd->eq[3 * fd->zn[z][a / 3] + a % 3];
		ue[a] = ea < 0 ? 0 : fd->u[ea];
	}
	for (int i = 0; i < 6; i++) {
		double s = 0;
		for (int a = 0; a < 24; a++)
			s += el->Bc[i][a] * ue[a];
		e[i] = s;
	}
}

void tw_fd_rhs(struct tw_fd *fd)
{
	memcpy(fd->rhs, fd->fg, (size_t)fd->neq * sizeof(double));
	for (int n = 0; n < fd->neq; n++)
		fd->rhs[n] += fd->ext[n];
	for (int z = 0; z < fd->nzone; z++) {
		double e[6];
		const double *ep = fd->ep + 6 * z, *xe = fd->xeig + 6 * z;
		int any = 0;

		if (fd->eps[z] != 0) {
			const double *g = fd->el[fd->zmat[z]].g;
			for (int a = 0; a < 24; a++) {
				int ea = fd->eq[3 * fd->zn[z][a / 3] + a % 3];
				if (ea >= 0)
					fd->rhs[ea] += g[a] * fd->eps[z];
			}
		}
		for (int i = 0; i < 6; i++) {
			e[i] = ep[i] + xe[i];
			any |= e[i] != 0;
		}
		if (any)
			add_eigen_load(fd, z, e, fd->rhs);
	}
}

static double mean_abs(const double *v, int n)
{
	double s = 0;

	for (int i = 0; i < n; i++)
		s += fabs(v[i]);
	return n ? s / n : 0;
}

/* Sets support s on or off: the matrix's diagonal now, the factor's in the caller's batch
 * (sup_work: the equations turned on from the front, those turned off from the back). */
static void support_flip(struct tw_fd *fd, int s, int on, int *non, int *noff)
{
	int e = fd->sup_eq[s];

	*tw_sp_diag(&fd->sp, e) += on ? fd->k_pen : -fd->k_pen;
	fd->sup_on[s] = (unsigned char)on;
	if (on)
		fd->sup_work[(*non)++] = e;
	else
		fd->sup_work[fd->nsup - ++*noff] = e;
}

/* The factor follows the supports flipped since the batch began: two updates at most. */
static int support_commit(struct tw_fd *fd, int non, int noff)
{
	if (tw_sp_diag_update(&fd->sp, fd->sup_work, non, fd->k_pen) < 0 ||
	    tw_sp_diag_update(&fd->sp, fd->sup_work + fd->nsup - noff, noff, -fd->k_pen) < 0)
		return -EDOM;
	return non + noff;
}

int tw_fd_reset(struct tw_fd *fd)
{
	memset(fd->u, 0, (size_t)fd->neq * sizeof(double));
	memset(fd->eps, 0, (size_t)fd->nzone * sizeof(double));
	memset(fd->ep, 0, (size_t)fd->nzone * 6 * sizeof(double));
	memset(fd->ep_old, 0, (size_t)fd->nzone * 6 * sizeof(double));
	memset(fd->xeig, 0, (size_t)fd->nzone * 6 * sizeof(double));
	memset(fd->ext, 0, (size_t)fd->neq * sizeof(double));
	memset(fd->yield, 0, (size_t)fd->nzone);
	if (fd->mc_buf)
		memset(fd->mc_buf, 0, ((size_t)fd->nzone * 32) * sizeof(double));
	fd->sup_hist = 0;
	mc_counters_reset(fd);
	/* every support back in contact, as built, and the factor with them: the contacts a run
	 * ended with are not the next run's start. The factor as built, not the run's updated
	 * back: that one is off in its last bits, and a run after it would not repeat the first */
	for (int s = 0; s < fd->nsup; s++)
		fd->sup_on[s] = 1;
	return tw_sp_restore(&fd->sp) < 0 ? -ENOMEM : 0;
}

/* Updates the supports' active set from the displacements; the number changed. */
static int update_support(struct tw_fd *fd)
{
	int non = 0, noff = 0;

	for (int s = 0; s < fd->nsup; s++) {
		double pen = fd->sup_sign[s] * fd->u[fd->sup_eq[s]]; /* > 0: into the wall or base */
		int on = fd->sup_on[s];

		if (on && pen < 0) /* the penalty pulls it back: it lifts off here */
			on = 0;
		else if (!on && pen > 0)
			on = 1;
		if (on != fd->sup_on[s])
			support_flip(fd, s, on, &non, &noff);
	}
	return support_commit(fd, non, noff);
}

/* Lift-off forecast for the linear solve (exact answers, fewer solves): a support's
 * penetration is linear in the load while the active set holds, so it is extrapolated from
 * the last two steps along the load's last change (λ: the new load's share of that change) and
 * a support forecast to lift off is taken off before the solve. update_support still checks
 * every support afterwards: a wrong forecast costs the solve it was meant to save, no more.
 * On the −20 °C program the mould's walls lift off a few grid points at a time over most of
 * the steps, each time a second solve before. */
static int forecast_liftoff(struct tw_fd *fd)
{
	const double *r0 = fd->rhs_hist[0], *r1 = fd->rhs_hist[1];
	double dd = 0, dr = 0, lambda;
	int non = 0, noff = 0;

	if (fd->sup_hist < 2 || fd->no_forecast)
		return 0;
	for (int i = 0; i < fd->neq; i++) {
		double d = r1[i] - r0[i];
		dd += d * d;
		dr += d * (fd->rhs[i] - r1[i]);
	}
	if (!(dd > 0))
		return 0;
	lambda = dr / dd;
	for (int s = 0; s < fd->nsup; s++) {
		double p1 = fd->sup_pen[1][s], p0 = fd->sup_pen[0][s];

		if (fd->sup_on[s] && p1 + lambda * (p1 - p0) < 0)
			support_flip(fd, s, 0, &non, &noff);
	}
	return support_commit(fd, non, noff);
}

/* After a step's solve: its load and penetrations become the forecast's last. */
static int remember_step(struct tw_fd *fd)
{
	double *t;

	if (!fd->sup_pen[0]) {
		for (int h = 0; h < 2; h++) {
			fd->sup_pen[h] = malloc((size_t)fd->nsup * sizeof(double));
			fd->rhs_hist[h] = malloc((size_t)fd->neq * sizeof(double));
			if (!fd->sup_pen[h] || !fd->rhs_hist[h])
				return tc_err(-ENOMEM, "twin: out of memory");
		}
	}
	t = fd->sup_pen[0], fd->sup_pen[0] = fd->sup_pen[1], fd->sup_pen[1] = t;
	t = fd->rhs_hist[0], fd->rhs_hist[0] = fd->rhs_hist[1], fd->rhs_hist[1] = t;
	for (int s = 0; s < fd->nsup; s++)
		fd->sup_pen[1][s] = fd->sup_sign[s] * fd->u[fd->sup_eq[s]];
	memcpy(fd->rhs_hist[1], fd->rhs, (size_t)fd->neq * sizeof(double));
	if (fd->sup_hist < 2)
		fd->sup_hist++;
	return 0;
}

/* Mohr–Coulomb at the gravel zones' centres: new plastic strains from the committed ones;
 * returns the number of yielding zones. */
static int plastic_update(struct tw_fd *fd, double *ep_new)
{
	int ny = 0;

	for (int z = 0; z < fd->nzone; z++) {
		const struct tw_elastic *el = &fd->el[fd->zmat[z]];
		double e[6], s[6], st[6];
		const double *po = fd->ep_old + 6 * z;

		if (fd->zmat[z] != 1) {
			memcpy(ep_new + 6 * z, fd->ep + 6 * z, 6 * sizeof(double));
			continue;
		}
		tw_fd_zone_strain(fd, z, e);
		for (int i = 0; i < 6; i++)
			e[i] -= po[i] + fd->xeig[6 * z + i] + (i < 3 ? fd->eps[z] : 0);
		for (int i = 0; i < 6; i++) {
			s[i] = 0;
			for (int k = 0; k < 6; k++)
				s[i] += el->D[i][k] * e[k];
			st[i] = s[i];
		}
		if (tw_mc_return(s, fd->mc_G, fd->mc_K, fd->mc_phi, fd->mc_c, fd->mc_t)) {
			double ds[6], tr, E = el->E, nu = el->nu, G = E / (2 * (1 + nu));

			for (int i = 0; i < 6; i++)
				ds[i] = st[i] - s[i];
			tr = ds[0] + ds[1] + ds[2];
			for (int i = 0; i < 3; i++)
				ep_new[6 * z + i] = po[i] + ((1 + nu) * ds[i] - nu * tr) / E;
			for (int i = 3; i < 6; i++)
				ep_new[6 * z + i] = po[i] + ds[i] / G;
			fd->yield[z] = 1;
			ny++;
		} else {
			memcpy(ep_new + 6 * z, po, 6 * sizeof(double));
			fd->yield[z] = 0;
		}
	}
	return ny;
}

/* Unbalanced force of a change d of the gravel zones' plastic strains (6 per zone), into f. */
static void plastic_load(const struct tw_fd *fd, const double *a, const double *b, double *f)
{
	memset(f, 0, (size_t)fd->neq * sizeof(double));
	for (int z = 0; z < fd->nzone; z++) {
		double d[6];
		int any = 0;

		if (fd->zmat[z] != 1)
			continue;
		for (int i = 0; i < 6; i++) {
			d[i] = a[6 * z + i] - b[6 * z + i];
			any |= d[i] != 0;
		}
		if (any)
			add_eigen_load(fd, z, d, f);
	}
}

/* The linear (no mc) equilibrium: one solve, again while the supports' active set changes
 * (after the forecast's changes). The load is made once: it does not depend on the contacts. */
static int elastic_solve(struct tw_fd *fd, int max_iter)
{
	int it = 0, rc;

	tw_fd_rhs(fd);
	/* not in mc's whole solves: their loads move with the plastic strains, not along a
	 * step's course (the forecast added 21 iterations to the 0 °C program's 765) */
	if (fd->nsup && !fd->mc && forecast_liftoff(fd) < 0)
		return -EDOM;
	for (;;) {
		it++;
		rc = tw_sp_solve(&fd->sp, fd->rhs, fd->u);
		if (rc < 0)
			return rc;
		if (fd->nsup) {
			int ch = update_support(fd);

			if (ch < 0)
				return -EDOM;
			if (ch && it < max_iter)
				continue;
			if (!fd->mc && remember_step(fd) < 0)
				return -ENOMEM;
		}
		return it;
	}
}

/* mc's work arrays, made at its first solve: the committed loads (the last step's isotropic
 * and inelastic eigenstrains), the step's target loads, the return's plastic strains, the
 * last residual of the relaxation, the plastic strains of the last whole solve (mc_buf); that
 * solve's displacements and a load (mc_u0); the gravel's equations (mc_rows, the sparse
 * solve's subset). */
static int mc_alloc(struct tw_fd *fd)
{
	size_t n6 = (size_t)fd->nzone * 6;
	const struct tw_block *B = &fd->blk[1];
	int nn = (B->nx + 1) * (B->ny + 1) * (B->nz + 1), *rows, nr = 0, rc;

	if (fd->mc_buf)
		return 0;
	fd->mc_buf = calloc(n6 * 5 + (size_t)fd->nzone * 2, sizeof(double));
	fd->mc_u0 = calloc((size_t)fd->neq * 2, sizeof(double));
	fd->mc_rows = malloc((size_t)nn * 3 * sizeof(int));
	if (!fd->mc_buf || !fd->mc_u0 || !fd->mc_rows)
		return tc_err(-ENOMEM, "twin: out of memory");
	/* the gravel's equations: where the plastic strains load, and what their return reads */
	rows = fd->mc_rows;
	for (int k = 0; k < nn; k++)
		for (int c = 0; c < 3; c++) {
			int e = fd->eq[3 * (B->node0 + k) + c];

			if (e >= 0)
				rows[nr++] = e;
		}
	fd->mc_nrows = nr;
	rc = tw_sp_subset(&fd->sp, rows, nr);
	return rc < 0 ? rc : 0;
}

/* The displacements of the gravel for the plastic strains now in fd, from the last whole
 * solve's (mc_u0, for the plastic strains ep0): u = u0 + K⁻¹ f(ε − ε0), solved only where a
 * load on the gravel reaches in the factor (its rows and their ancestors, about half the
 * factor: tw_sp_solve_subset); the beam's displacements stay the last whole solve's until the
 * step's final one. If the mould's walls change contact (a change of the factor), the next
 * solve is a whole one (mc_whole). Returns the solves made (1). */
static int plastic_solve(struct tw_fd *fd)
{
	size_t n6 = (size_t)fd->nzone * 6;
	const double *ep0 = fd->mc_buf + 4 * n6 + 2 * (size_t)fd->nzone;
	double *df = fd->mc_u0 + fd->neq;
	int rc;

	plastic_load(fd, fd->ep, ep0, df);
	rc = tw_sp_solve_subset(&fd->sp, df, fd->tmp);
	if (rc < 0)
		return rc;
	for (int k = 0; k < fd->mc_nrows; k++) {
		int e = fd->mc_rows[k];

		fd->u[e] = fd->mc_u0[e] + fd->tmp[e];
	}
	tw_fd_rhs(fd); /* the load the ratio is taken against */
	if (fd->nsup) {
		int ch = update_support(fd);

		if (ch < 0)
			return -EDOM;
		/* the factor changed: the next solve a whole one, from which the next increments
		 * go (the iteration goes on with these displacements meanwhile) */
		fd->mc_whole = ch;
	}
	return 1;
}

/*
 * The initial-strain iteration of one (sub)step from the committed plastic strains, for the
 * loads now in fd: each iteration solves the elastic system for the plastic strains, returns
 * every gravel zone's trial stress to the yield surface and takes the plastic strains that
 * gives (the fixed point G), relaxed by Irons–Tuck's factor ω (vector Aitken on the plastic
 * strains: ω ← ω (1 − (r − r')·r / |r − r'|²), r = G(ε) − ε), which takes the slow
 * contraction where the gravel yields under the beam. Stops when the unbalanced force of
 * G(ε) − ε is at most tol of the load (then ε = G(ε), the return's own state), at max_iter, or
 * earlier when it has stalled: MC_STALL iterations (after the first MC_START) without the
 * ratio falling below 0.95 of the best so far (a yield set cycling, or wandering at a ratio just above the tolerance while
 * hundreds of zones unload: seen at the end of the ramp, where 100 iterations did not get
 * there and the halves then converged in 3–8), or, where the (sub)step can still be halved
 * (can_halve), when the ratio has risen MC_RISE iterations in a row: the fixed point repels
 * the iteration there (the −20 °C program's hold, twin/MC.md), and waiting out the stall watch
 * only made a failure cost 20 solves instead of 4. Returns 1 converged, 0 not, or a negative
 * error; *iters, the solves made; *ratio, the last ratio.
 */
#define MC_START 4  /* the iterations before the stall watch starts */
#define MC_STALL 16 /* iterations without progress that make a stall */
#define MC_RISE 3   /* iterations of a rising ratio that make a repelled iteration */

static int mc_iterate(struct tw_fd *fd, double tol, int max_iter, int can_halve, int *iters,
		      double *ratio)
{
	size_t n6 = (size_t)fd->nzone * 6;
	double *ep_new = fd->mc_buf + 2 * n6, *r_prev = fd->mc_buf + 3 * n6;
	double *ep0 = fd->mc_buf + 4 * n6 + 2 * (size_t)fd->nzone;
	double best = HUGE_VAL, omega = 1.0, last = HUGE_VAL;
	int it = 0, have_prev = 0, rc, since = 0, whole, rises = 0;

	memcpy(fd->ep, fd->ep_old, n6 * sizeof(double));
	*ratio = HUGE_VAL;
	for (;;) {
		double app, unb, dd = 0, dr = 0;

		whole = it == 0 || fd->mc_whole;
		fd->mc_whole = 0;
		rc = whole ? elastic_solve(fd, max_iter) : plastic_solve(fd);
		if (rc < 0)
			return rc;
		if (whole) {
			memcpy(fd->mc_u0, fd->u, (size_t)fd->neq * sizeof(double));
			memcpy(ep0, fd->ep, n6 * sizeof(double));
		}
		it += rc;
		fd->nyield = plastic_update(fd, ep_new);
		/* unbalanced force of the change in plastic strain, against the load */
		app = mean_abs(fd->rhs, fd->neq);
		plastic_load(fd, ep_new, fd->ep, fd->tmp);
		unb = mean_abs(fd->tmp, fd->neq);
		*ratio = unb / fmax(app, 1e-300);
		if (fd->debug)
			fprintf(stderr, "twin: mc iteration %d: %d zones yield, ratio %.3g, ω %.2f%s\n",
				it, fd->nyield, *ratio, omega, whole ? ", whole solve" : "");
		if (unb <= tol * app && !fd->mc_whole) {
			memcpy(fd->ep, ep_new, n6 * sizeof(double));
			*iters = it;
			return 1;
		}
		if (it >= max_iter)
			break;
		/* repelled? the ratio rising MC_RISE iterations in a row */
		rises = *ratio > last ? rises + 1 : 0;
		last = *ratio;
		if (rises >= MC_RISE && can_halve)
			break;
		/* stalled? */
		if (it <= MC_START) {
			best = fmin(best, *ratio);
			since = it;
		} else if (*ratio < 0.95 * best) {
			best = *ratio;
			since = it;
		} else if (it - since >= MC_STALL) {
			break;
		}
		/* Irons–Tuck on r = G(ε) − ε over the gravel zones */
		for (int z = 0; z < fd->nzone; z++) {
			if (fd->zmat[z] != 1)
				continue;
			for (int i = 6 * z; i < 6 * z + 6; i++) {
				double r = ep_new[i] - fd->ep[i];

				if (have_prev) {
					dd += (r - r_prev[i]) * r;
					dr += (r - r_prev[i]) * (r - r_prev[i]);
				}
				r_prev[i] = r;
			}
		}
		if (have_prev && dr > 0)
			omega *= 1 - dd / dr;
		if (!(omega > 0.2 && omega < 20))
			omega = 1.0;
		have_prev = 1;
		for (int z = 0; z < fd->nzone; z++) {
			if (fd->zmat[z] != 1)
				continue;
			for (int i = 6 * z; i < 6 * z + 6; i++)
				fd->ep[i] += omega * r_prev[i];
		}
	}
	/* not converged: the return's own state of the last iteration */
	memcpy(fd->ep, ep_new, n6 * sizeof(double));
	*iters = it;
	return 0;
}

/*
 * mc: the step from the committed state (the last step's loads and plastic strains) to the
 * loads now in fd, in sub-steps: a (sub)step whose iteration does not converge is halved and
 * tried again from the committed state (the loads in between taken linearly), down to
 * 1/2^mc_max_halvings of the step (twin.conf's mc_max_halvings; 0, no halving, by default),
 * where it is accepted as it stands and counted (mc_unconverged); each one that converges is
 * committed.
 * A sub-step twice as long is tried after mc_wait of them have converged in a row: one at
 * first, twice as many each time the longer one fails, half as many each time it converges
 * (MC_WAIT_MAX at most); the size reached carries into the next step. Where the iteration
 * hovers at the tolerance (the −20 °C program's tension cut-off, twin/MC.md), every step then
 * goes at its finest sub-step without failing the longer ones over and over (each failure
 * costs a stalled iteration, ~20 solves). There, though, each committed sub-step is one more
 * iteration of a slowly contracting fixed point as much as a finer path, and the answer moves
 * with the halvings allowed (docs/twin.md: how far mc's answer is known); halving pays where steps
 * are coarse and the iteration cycles well above the tolerance.
 */
#define MC_WAIT_MAX 16

void tw_mc_next_size(struct tw_fd *fd, int ok, int grew)
{
	if (!ok) {
		if (grew && fd->mc_wait < MC_WAIT_MAX)
			fd->mc_wait *= 2;
		fd->mc_h /= 2;
		fd->mc_streak = 0;
		return;
	}
	if (grew && fd->mc_wait > 1)
		fd->mc_wait /= 2;
	if (fd->mc_h < 1 && ++fd->mc_streak >= fd->mc_wait) {
		fd->mc_h *= 2;
		fd->mc_streak = 0;
	}
}

static int mc_solve(struct tw_fd *fd, double tol, int max_iter)
{
	size_t nz = (size_t)fd->nzone, n6 = nz * 6;
	double *eps_c, *xeig_c, *eps_t, *xeig_t, a = 0, finest = 1.0 / (1 << fd->mc_max_halvings);
	int total = 0, rc = mc_alloc(fd), grew = 0;

	if (rc < 0)
		return rc;
	xeig_c = fd->mc_buf;
	xeig_t = fd->mc_buf + n6;
	eps_c = fd->mc_buf + 4 * n6;
	eps_t = eps_c + nz;
	memcpy(eps_t, fd->eps, nz * sizeof(double));
	memcpy(xeig_t, fd->xeig, n6 * sizeof(double));
	if (fd->mc_h < finest)
		fd->mc_h = finest;
	while (a < 1) {
		double h = fd->mc_h, b = a + h > 1 - 1e-12 ? 1 : a + h, ratio;
		int iters = 0, ok;

		for (size_t z = 0; z < nz; z++)
			fd->eps[z] = eps_c[z] + b * (eps_t[z] - eps_c[z]);
		for (size_t i = 0; i < n6; i++)
			fd->xeig[i] = xeig_c[i] + b * (xeig_t[i] - xeig_c[i]);
		ok = mc_iterate(fd, tol, max_iter, h > finest, &iters, &ratio);
		if (ok < 0)
			return ok;
		total += iters;
		if (!ok && h > finest) {
			tw_mc_next_size(fd, 0, grew);
			grew = 0;
			fd->mc_halvings++;
			if (fd->debug)
				fprintf(stderr, "twin: mc sub-step %.4f..%.4f did not converge "
						"(ratio %.3g): halved\n",
					a, b, ratio);
			continue;
		}
		if (!ok)
			fd->mc_unconverged++;
		fd->mc_worst = fmax(fd->mc_worst, ok ? fmin(ratio, tol) : ratio);
		/* the final displacements for the plastic strains reached, at the step's end; a
		 * sub-step short of it is committed as it stands: the next one's first iteration
		 * solves for the plastic strains committed, whatever the displacements before */
		if (b >= 1) {
			rc = elastic_solve(fd, max_iter);
			if (rc < 0)
				return rc;
			total += rc;
		}
		memcpy(fd->ep_old, fd->ep, n6 * sizeof(double));
		if (b < 1)
			fd->mc_substeps++;
		a = b;
		if (ok) {
			double was = fd->mc_h;

			tw_mc_next_size(fd, 1, grew);
			grew = fd->mc_h > was;
		}
	}
	memcpy(eps_c, fd->eps, nz * sizeof(double));
	memcpy(xeig_c, fd->xeig, n6 * sizeof(double));
	return total;
}

int tw_fd_solve(struct tw_fd *fd, double tol, int max_iter)
{
	return fd->mc ? mc_solve(fd, tol, max_iter) : elastic_solve(fd, max_iter);
}

double tw_fd_disp(const struct tw_fd *fd, int b, int c, const double xin[3])
{
	const struct tw_block *B = &fd->blk[b];
	double x[3] = {xin[0], xin[1], xin[2]}, sign = 1, f[3], v = 0;
	double hz = b == 0 ? fd->h[2] : fd->Hg / B->nz;
	int ix[3], n[3] = {B->nx, B->ny, B->nz};
	double hh[3] = {fd->h[0], fd->h[1], hz};

	if (fd->quarter) {
		for (int d = 0; d < 2; d++)
			if (x[d] < B->origin[d]) {
				x[d] = 2 * B->origin[d] - x[d];
				if (c == d)
					sign = -sign;
			}
	}
	for (int d = 0; d < 3; d++) {
		double s = (x[d] - B->origin[d]) / hh[d];
		int i = (int)floor(s);

		if (i < 0)
			i = 0;
		if (i > n[d] - 1)
			i = n[d] - 1;
		ix[d] = i;
		f[d] = s - i;
	}
	for (int q = 0; q < 8; q++) {
		int a = q & 1, bb = (q >> 1) & 1, e = q >> 2;
		double w = (a ? f[0] : 1 - f[0]) * (bb ? f[1] : 1 - f[1]) * (e ? f[2] : 1 - f[2]);
		int nd = bnode(fd, b, ix[0] + a, ix[1] + bb, ix[2] + e), eqn = fd->eq[3 * nd + c];

		if (eqn >= 0)
			v += w * fd->u[eqn];
	}
	return sign * v;
}
