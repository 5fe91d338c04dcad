/*
 * twin_mech.c - the mechanics of one specimen, whichever its model: the free and reference
 * beams (asphalt continuum on the lubricated base), the composite with continuum gravel
 * (`linear`, `mc`) or with DEM gravel (twin_dem_couple.c). Builds the model, turns the
 * specimen's temperatures into zone eigenstrains (with the effects' hooks), solves, and reads
 * the gauges.
 */
#include "twin_internal.h"
#include "twin_dem_couple.h"

#include <stdlib.h>
#include <string.h>

struct tw_mech {
	struct tw_fd fd;
	struct tw_demc *dem;	/* DEM composite, or NULL */
	double g0[TC_MAX_CH];	/* gauge readings at rest (t = 0) */
	double lift0;		/* the ends' lift at rest (m) */
	double *zstate;		/* stress_update state: nstate per zone per effect */
	int zstate_n;
	double *il_smax;	/* continuum interlayer: each bond's largest slip (m), committed */
	double *il_buf;		/* and the fixed point's work (2 × neq) */
	double t_last;
};

static struct tw_fd *mech_fd(const struct tw_specimen *sp)
{
	return sp->mech->dem ? tw_demc_fd(sp->mech->dem) : &sp->mech->fd;
}

double tw_zone_T(const struct tw_specimen *sp, double x, double y, double z)
{
	const struct tw_thermal *th = &sp->th;
	double q[3] = {fabs(x - sp->L / 2), fabs(y - sp->W / 2), z}, h[3] = {th->dx, th->dy, th->dz};
	int n[3] = {th->nx, th->ny, th->nz}, ix[3];
	double f[3], v = 0;

	for (int d = 0; d < 3; d++) {
		double s = q[d] / h[d];
		int i = (int)floor(s);

		if (i < 0)
			i = 0;
		if (i > n[d] - 2)
			i = n[d] - 2;
		ix[d] = i;
		f[d] = s - i;
		if (f[d] < 0)
			f[d] = 0;
		if (f[d] > 1)
			f[d] = 1;
	}
	for (int c = 0; c < 8; c++) {
		int a = c & 1, b = (c >> 1) & 1, e = c >> 2;
		double w = (a ? f[0] : 1 - f[0]) * (b ? f[1] : 1 - f[1]) * (e ? f[2] : 1 - f[2]);

		v += w * tw_thermal_at(th, ix[0] + a, ix[1] + b, ix[2] + e);
	}
	return v;
}

static double gauge_strain(const struct tw_specimen *sp, const struct tw_fd *fd, double depth,
			   double len)
{
	double z = fd->Hg + sp->H * (1 - depth), y = sp->W;
	double a[3] = {sp->L / 2 - len / 2, y, z}, b[3] = {sp->L / 2 + len / 2, y, z};

	return (tw_fd_disp(fd, 0, 0, b) - tw_fd_disp(fd, 0, 0, a)) / len;
}

/* The top surface's rise at the beam's end over its middle, on the centreline (m): how much
 * the beam curls (ends up) or is held flat. */
static double end_lift(const struct tw_specimen *sp, const struct tw_fd *fd)
{
	double z = fd->Hg + sp->H, y = sp->W / 2;
	double mid[3] = {sp->L / 2, y, z}, end[3] = {sp->L, y, z};

	return tw_fd_disp(fd, 0, 2, end) - tw_fd_disp(fd, 0, 2, mid);
}

double tw_mech_end_lift_um(const struct tw_specimen *sp)
{
	return (end_lift(sp, mech_fd(sp)) - sp->mech->lift0) * 1e6;
}

void tw_mech_gauges(const struct tw_specimen *sp, double *out)
{
	const struct tw_mech *me = sp->mech;
	double len = sp->kind == TW_REFERENCE ? sp->model->cfg.ref_gauge_len
					      : sp->model->cfg.gauge_len;

	for (int i = 0; i < sp->ng; i++)
		out[i] = gauge_strain(sp, mech_fd(sp), sp->g[i].depth, len) * 1e6 - me->g0[i];
}

/* Eigenstrains of the zones from the current temperatures. */
static void zone_eigenstrains(struct tw_specimen *sp)
{
	struct tw_fd *fd = mech_fd(sp);
	const struct tw_model *m = sp->model;

	for (int z = 0; z < fd->nzone; z++) {
		const double *c = fd->zc + 3 * z;
		double T = tw_zone_T(sp, c[0], c[1], c[2]);

		sp->eps_now[z] = fd->zmat[z] == 0 ? tw_asphalt_strain(m, T, fd->zdepth[z])
						  : tw_gravel_strain(m, T);
		fd->eps[z] = sp->eps_now[z] * 1e-6;
	}
}

/* The stress_update hooks: inelastic strain of each asphalt zone over the step. */
static void stress_updates(struct tw_specimen *sp, double t, double dt)
{
	struct tw_mech *me = sp->mech;
	struct tw_fd *fd = mech_fd(sp);
	const struct tw_model *m = sp->model;
	int off = 0;

	for (int k = 0; k < m->neff; k++) {
		const struct tc_effect_ops *ops = m->eff[k];
		int e = tc_effect_index(ops->name);

		if (!(ops->hooks & TC_HOOK_STRESS_UPDATE) || !ops->stress_update) {
			continue;
		}
		for (int z = 0; z < fd->nzone; z++) {
			const struct tw_elastic *el = &fd->el[fd->zmat[z]];
			struct tc_zone_ctx zc;
			double eps[6], d[6] = {0};

			if (fd->zmat[z] != 0)
				continue;
			tw_fd_zone_strain(fd, z, eps);
			for (int i = 0; i < 6; i++)
				eps[i] -= fd->xeig[6 * z + i] + (i < 3 ? fd->eps[z] : 0);
			for (int i = 0; i < 6; i++) {
				zc.sig[i] = 0;
				for (int j = 0; j < 6; j++)
					zc.sig[i] += el->D[i][j] * eps[j];
			}
			zc.T_C = tw_zone_T(sp, fd->zc[3 * z], fd->zc[3 * z + 1], fd->zc[3 * z + 2]);
			zc.dt_s = dt;
			zc.t_s = t;
			zc.depth_frac = fd->zdepth[z];
			zc.E_Pa = el->E;
			zc.nu = el->nu;
			zc.state = me->zstate ? me->zstate + (size_t)z * me->zstate_n + off : NULL;
			ops->stress_update(m->cfg.p[e], &zc, d);
			for (int i = 0; i < 6; i++)
				fd->xeig[6 * z + i] += d[i];
		}
		off += ops->nstate;
	}
}

/* The interlayer hooks on the continuum composite's bonds (bond_softening): each spring's
 * stiffness scaled by the hooks for its slip, as a corrective load on the factorised system
 * (K keeps the intact stiffness; the load takes away (1 - scale)·k·δ), iterated to a fixed
 * point with the Irons–Tuck (vector Aitken) relaxation, which a softened bond needs: the plain
 * iteration contracts only by the stiffness the bond keeps. Commits the largest slips when
 * `commit`. Returns iterations or a negative error. */
static int interlayer_solve(struct tw_specimen *sp, int commit)
{
	struct tw_mech *me = sp->mech;
	struct tw_fd *fd = &me->fd;
	const struct tw_model *m = sp->model;
	double Tif = tw_zone_T(sp, sp->L / 2, sp->W / 2, sp->Hg), omega = 1.0;
	double *F = me->il_buf, *r_prev = me->il_buf + fd->neq;
	int it, have_prev = 0;

	for (it = 0; it < m->cfg.max_iter; it++) {
		double change = 0, load = 0, dd = 0, dr = 0;

		memset(F, 0, (size_t)fd->neq * sizeof(double));
		for (int k = 0; k < fd->nspr; k++) {
			const struct tw_spring *s = &fd->spr[k];
			struct tc_bond_ctx b = {0};
			double d[3];
			int ea[3], eb[3];

			for (int c = 0; c < 3; c++) {
				ea[c] = fd->eq[3 * s->a + c];
				eb[c] = fd->eq[3 * s->b + c];
				d[c] = (ea[c] < 0 ? 0 : fd->u[ea[c]]) - (eb[c] < 0 ? 0 : fd->u[eb[c]]);
			}
			b.shear_disp_m = hypot(d[0], d[1]);
			b.max_shear_m = fmax(me->il_smax[k], b.shear_disp_m);
			b.T_C = Tif;
			tw_interlayer_scale(m, &b);
			if (commit)
				me->il_smax[k] = b.max_shear_m;
			for (int c = 0; c < 3; c++) {
				double kk = c == 2 ? s->kn * (1 - b.kn_scale) : s->ks * (1 - b.ks_scale);

				if (ea[c] >= 0)
					F[ea[c]] += kk * d[c];
				if (eb[c] >= 0)
					F[eb[c]] -= kk * d[c];
			}
		}
		/* r = F(x) − x; Irons–Tuck: ω ← ω (1 − (r − r_prev)·r / |r − r_prev|²) */
		for (int n = 0; n < fd->neq; n++) {
			double r = F[n] - fd->ext[n];

			change += fabs(r);
			load += fabs(F[n]);
			if (have_prev) {
				dd += (r - r_prev[n]) * r;
				dr += (r - r_prev[n]) * (r - r_prev[n]);
			}
			F[n] = r;
		}
		if (commit || change <= m->cfg.tol * fmax(load, 1e-30))
			break;
		if (have_prev && dr > 0)
			omega *= 1 - dd / dr;
		if (!(omega > 0.05 && omega < 50))
			omega = 1.0;
		for (int n = 0; n < fd->neq; n++) {
			fd->ext[n] += omega * F[n];
			r_prev[n] = F[n];
		}
		have_prev = 1;
		int rc = tw_fd_solve(fd, m->cfg.tol, m->cfg.max_iter);
		if (rc < 0)
			return rc;
	}
	return it;
}

int tw_mech_create(struct tw_specimen *sp)
{
	struct tw_model *m = sp->model;
	const struct tw_cfg *c = &m->cfg;
	const struct tc_config *rig = m->rig;
	struct tw_mech *me = calloc(1, sizeof(*me));
	struct tw_fd_params p = {0};
	int rc, nst = 0;

	if (!me)
		return tc_err(-ENOMEM, "twin: out of memory");
	sp->mech = me;
	p.quarter = 1;
	p.L = sp->L, p.W = sp->W, p.H = sp->H, p.Hg = sp->Hg, p.h = c->zone;
	p.E_a = rig->mixture.E_MPa * 1e6;
	p.nu_a = rig->mixture.nu;
	p.rho_a = rig->mixture.density_kg_m3;
	p.E_g = c->g_E;
	p.nu_g = c->g_nu;
	p.Ev_ratio_g = c->g_Ev_ratio;
	p.rho_g = rig->gravel.density_kg_m3 * (1 - rig->gravel.porosity);
	/* the coarse-grained interlayer: contact and bond moduli in parallel over its thickness */
	p.kn_area = c->il_coverage * (c->il_modulus + c->pb_modulus) / c->il_thickness;
	p.ks_area = p.kn_area / c->pb_kn_ks;
	p.crust_h = c->crust_h;
	p.E_c = c->crust_E;
	p.nu_c = c->crust_nu;
	if (sp->kind == TW_COMPOSITE && c->gravel == TC_GRAVEL_DEM) {
		rc = tw_demc_create(&me->dem, sp);
		if (rc < 0) {
			free(me);
			sp->mech = NULL;
			return rc;
		}
	} else {
		int none = sp->kind == TW_COMPOSITE && c->gravel == TC_GRAVEL_NONE;

		p.support = sp->kind != TW_COMPOSITE || none;
		p.gravel_block = sp->kind == TW_COMPOSITE && !none;
		/* the continuum gravel's composite on the DEM composite's mesh (docs/twin.md: resolution);
		 * gravel "none" is the free beam's, warmed through the gravel: its own mesh */
		if (p.gravel_block)
			p.hxy = tw_composite_xy(c);
		rc = tw_fd_build(&me->fd, &p);
		if (rc < 0) {
			free(me);
			sp->mech = NULL;
			return rc;
		}
		if (none) {
			/* gravel "none": the composite's beam on a frictionless base, warmed and
			 * cooled through its gravel (the thermal part of R alone) */
			me->fd.Hg = sp->Hg;
			me->fd.blk[0].origin[2] = sp->Hg;
			for (int z = 0; z < me->fd.nzone; z++)
				me->fd.zc[3 * z + 2] += sp->Hg;
		}
		if (sp->kind == TW_COMPOSITE && c->gravel == TC_GRAVEL_MC) {
			double E = c->g_E, nu = c->g_nu;

			me->fd.mc = 1;
			me->fd.mc_G = E / (2 * (1 + nu));
			me->fd.mc_K = E / (3 * (1 - 2 * nu));
			me->fd.mc_phi = c->g_phi;
			me->fd.mc_c = c->g_c;
			me->fd.mc_t = c->g_t;
			me->fd.mc_max_halvings = c->mc_max_halvings;
		}
	}
	for (int k = 0; k < m->neff; k++)
		if (m->eff[k]->hooks & TC_HOOK_STRESS_UPDATE)
			nst += m->eff[k]->nstate;
	me->zstate_n = nst;
	sp->nzone = me->dem ? tw_demc_fd(me->dem)->nzone : me->fd.nzone;
	sp->eps_last = calloc((size_t)sp->nzone, sizeof(double));
	sp->eps_now = calloc((size_t)sp->nzone, sizeof(double));
	if (nst)
		me->zstate = calloc((size_t)sp->nzone * nst, sizeof(double));
	if (!me->dem && me->fd.nspr) {
		struct tc_bond_ctx probe = {0};

		if (tw_interlayer_scale(m, &probe)) {
			me->il_smax = calloc((size_t)me->fd.nspr, sizeof(double));
			me->il_buf = calloc((size_t)me->fd.neq * 2, sizeof(double));
			if (!me->il_smax || !me->il_buf)
				return tc_err(-ENOMEM, "twin: out of memory");
		}
	}
	if (!sp->eps_last || !sp->eps_now || (nst && !me->zstate))
		return tc_err(-ENOMEM, "twin: out of memory");
	/* at rest: the model's reset (tc_twin_reset) solves it, after every build */
	return 0;
}

void tw_mech_reset(struct tw_specimen *sp)
{
	struct tw_mech *me = sp->mech;
	struct tw_fd *fd = mech_fd(sp);
	int rc, reset_rc = 0;

	if (me->dem)
		tw_demc_reset(me->dem);
	else
		reset_rc = tw_fd_reset(fd); /* < 0: the factor did not take its supports back */
	if (me->zstate)
		memset(me->zstate, 0, (size_t)sp->nzone * me->zstate_n * sizeof(double));
	if (me->il_smax)
		memset(me->il_smax, 0, (size_t)me->fd.nspr * sizeof(double));
	memset(sp->eps_last, 0, (size_t)sp->nzone * sizeof(double));
	memset(sp->eps_now, 0, (size_t)sp->nzone * sizeof(double));
	memset(me->g0, 0, sizeof(me->g0));
	/* at rest under gravity, at the initial temperature */
	rc = me->dem ? tw_demc_solve(me->dem, 0, 0) : tw_fd_solve(fd, sp->model->cfg.tol,
								 sp->model->cfg.max_iter);
	sp->rc = reset_rc < 0 ? reset_rc : rc < 0 ? rc : 0;
	{
		double g[TC_MAX_CH];
		double len = sp->kind == TW_REFERENCE ? sp->model->cfg.ref_gauge_len
						      : sp->model->cfg.gauge_len;
		for (int i = 0; i < sp->ng; i++) {
			g[i] = gauge_strain(sp, me->dem ? tw_demc_fd(me->dem) : &me->fd,
					    sp->g[i].depth, len) *
			       1e6;
			me->g0[i] = g[i];
		}
		me->lift0 = end_lift(sp, fd);
	}
	me->t_last = 0;
}

int tw_mech_solve(struct tw_specimen *sp, double t, double dt)
{
	struct tw_mech *me = sp->mech;
	int rc;

	/* the inelastic strains over the step from the stresses of the last solve, which are
	 * those of its eigenstrains: then the new temperatures' */
	if (me->zstate_n || sp->model->neff)
		stress_updates(sp, t, dt);
	zone_eigenstrains(sp);
	if (me->dem)
		rc = tw_demc_solve(me->dem, t, dt);
	else
		rc = tw_fd_solve(&me->fd, sp->model->cfg.tol, sp->model->cfg.max_iter);
	if (rc >= 0 && me->il_smax) {
		int n = interlayer_solve(sp, 0);

		rc = n < 0 ? n : interlayer_solve(sp, 1);
	}
	if (rc < 0)
		return rc;
	sp->iterations += rc;
	sp->steps++;
	memcpy(sp->eps_last, sp->eps_now, (size_t)sp->nzone * sizeof(double));
	me->t_last = t;
	return 0;
}

void tw_mech_destroy(struct tw_specimen *sp)
{
	struct tw_mech *me = sp->mech;

	if (!me)
		return;
	if (me->dem)
		tw_demc_destroy(me->dem);
	else
		tw_fd_free(&me->fd);
	free(me->zstate);
	free(me->il_smax);
	free(me->il_buf);
	free(me);
	sp->mech = NULL;
	free(sp->eps_last);
	free(sp->eps_now);
	sp->eps_last = sp->eps_now = NULL;
}

struct tw_demc *tw_mech_dem(const struct tw_specimen *sp)
{
	return sp->mech ? sp->mech->dem : NULL;
}

void tw_mech_info(const struct tw_specimen *sp, struct tc_twin_info *info)
{
	const struct tw_mech *me = sp->mech;

	if (me->dem) {
		tw_demc_info(me->dem, info);
	} else {
		info->zones = me->fd.blk[0].nx * me->fd.blk[0].ny * me->fd.blk[0].nz *
			      (me->fd.quarter ? 4 : 1);
		info->bonds = me->fd.nspr;
		info->worst_ratio = me->fd.mc_worst;
		info->unconverged = me->fd.mc_unconverged;
		info->halvings = me->fd.mc_halvings;
		info->max_halvings = me->fd.mc_max_halvings;
	}
}

int tw_mech_vtk(const struct tw_specimen *sp, const char *dir, const char *prefix, int frame)
{
	const struct tw_mech *me = sp->mech;
	char path[TC_PATH_LEN * 2];
	int rc;

	snprintf(path, sizeof(path), "%s/%s_%04d.vtu", dir, prefix, frame);
	rc = tw_fd_vtk(me->dem ? tw_demc_fd(me->dem) : &me->fd, path, NULL);
	if (rc >= 0 && me->dem) {
		snprintf(path, sizeof(path), "%s/%s_particles_%04d.vtp", dir, prefix, frame);
		rc = tw_demc_vtk(me->dem, path);
	}
	return rc;
}
