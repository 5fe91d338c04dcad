/*
 * twin_model.c - the twin as a whole: the three specimens of the rig (free beam, composite,
 * reference beam) built from the rig's and the twin's configuration, advanced together along the
 * air temperature (heat on its own step, mechanics whenever temperatures have moved enough),
 * their gauges and sensors read in the rig's channel order, the effects applied, and whole
 * histories run with α and R computed as the rig computes them.
 *
 * The specimens do not interact: each runs its own heat and mechanics, the composite on a
 * worker thread beside the beams; a whole history, known in advance, runs so from its start to
 * its end without waiting for the other at each heat step (run_parallel).
 */
#include "twin_internal.h"

#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

/* ---- thermal strains with the effects' hooks --------------------------------------------- */

double tw_asphalt_strain(const struct tw_model *m, double T, double d)
{
	double v = m->cfg.alpha0 * (T - m->T0);

	for (int k = 0; k < m->neff; k++) {
		const struct tc_effect_ops *o = m->eff[k];

		if ((o->hooks & TC_HOOK_THERMAL_STRAIN) && o->thermal_strain)
			v = o->thermal_strain(m->cfg.p[tc_effect_index(o->name)], T, m->T0, d, v);
	}
	return v;
}

double tw_gravel_strain(const struct tw_model *m, double T)
{
	double v = 0;

	for (int k = 0; k < m->neff; k++) {
		const struct tc_effect_ops *o = m->eff[k];

		if ((o->hooks & TC_HOOK_GRAVEL) && o->gravel_strain)
			v = o->gravel_strain(m->cfg.p[tc_effect_index(o->name)], T, m->T0, v);
	}
	return v;
}

double tw_particle_strain(const struct tw_model *m, double T)
{
	double v = 0;

	for (int k = 0; k < m->neff; k++) {
		const struct tc_effect_ops *o = m->eff[k];

		if ((o->hooks & TC_HOOK_PARTICLE) && o->particle_strain)
			v = o->particle_strain(m->cfg.p[tc_effect_index(o->name)], T, m->T0, v);
	}
	return v;
}

double tw_particle_radius(const struct tw_model *m, double R, double T)
{
	return R * (1 + 1e-6 * tw_particle_strain(m, T));
}

double tw_gravel_extra_cap(const struct tw_model *m, double T)
{
	double v = 0;

	for (int k = 0; k < m->neff; k++) {
		const struct tc_effect_ops *o = m->eff[k];

		if ((o->hooks & TC_HOOK_GRAVEL) && o->gravel_heat)
			v += o->gravel_heat(m->cfg.p[tc_effect_index(o->name)], T);
	}
	return v;
}

int tw_has_stress_update(const struct tw_model *m)
{
	for (int k = 0; k < m->neff; k++)
		if ((m->eff[k]->hooks & TC_HOOK_STRESS_UPDATE) && m->eff[k]->stress_update)
			return 1;
	return 0;
}

int tw_has_gravel_heat(const struct tw_model *m)
{
	for (int k = 0; k < m->neff; k++)
		if ((m->eff[k]->hooks & TC_HOOK_GRAVEL) && m->eff[k]->gravel_heat)
			return 1;
	return 0;
}

int tw_interlayer_scale(const struct tw_model *m, struct tc_bond_ctx *b)
{
	int any = 0;

	b->kn_scale = b->ks_scale = b->strength_scale = 1.0;
	for (int k = 0; k < m->neff; k++) {
		const struct tc_effect_ops *o = m->eff[k];

		if ((o->hooks & TC_HOOK_INTERLAYER) && o->interlayer) {
			o->interlayer(m->cfg.p[tc_effect_index(o->name)], b);
			any = 1;
		}
	}
	return any;
}

static double gravel_extra_cap_cb(void *arg, double T)
{
	return tw_gravel_extra_cap(arg, T);
}

static void collect_effects(struct tw_model *m)
{
	m->neff = 0;
	for (int e = 0; e < tc_effect_count(); e++)
		if (m->cfg.enabled[e])
			m->eff[m->neff++] = tc_effect_at(e);
}

/* ---- specimens --------------------------------------------------------------------------- */

static int thermal_build(struct tw_specimen *sp)
{
	const struct tw_model *m = sp->model;
	const struct tw_cfg *c = &m->cfg;
	const struct tc_config *rig = m->rig;
	struct tc_thermal_bc bc = c->bc;
	struct tw_thermal_mat mats[2] = {
		{rig->mixture.conductivity_W_mK,
		 rig->mixture.density_kg_m3 * rig->mixture.heat_capacity_J_kgK},
		{rig->gravel.conductivity_W_mK, rig->gravel.density_kg_m3 *
							(1 - rig->gravel.porosity) *
							rig->gravel.heat_capacity_J_kgK},
	};
	int nx = (int)lround(sp->L / 2 / c->zone), ny = (int)lround(sp->W / 2 / c->zone);
	int nzb = (int)lround(sp->H / c->zone), nzg = sp->Hg > 0 ? (int)lround(sp->Hg / c->zone) : 0;
	struct tw_box_faces f = {-1, TC_FACE_EXPOSED, -1, TC_FACE_EXPOSED, TC_FACE_BASE,
				 TC_FACE_EXPOSED, 0};
	int cells[512];

	if (nx < 1 || ny < 1 || nzb < 1 || nzb + nzg > 511)
		return tc_err(-EINVAL, "twin: the zone size %g mm does not fit the specimen",
			      c->zone * 1e3);
	if (nzg > 0 && fabs(sp->Hg / nzg - sp->H / nzb) > 1e-9)
		return tc_err(-EINVAL, "twin: the gravel layer (%g mm) and the beam (%g mm) must both "
				       "be whole numbers of zones (zone_mm = %g)",
			      sp->Hg * 1e3, sp->H * 1e3, c->zone * 1e3);
	for (int k = 0; k < m->neff; k++)
		if ((m->eff[k]->hooks & TC_HOOK_BOUNDARY) && m->eff[k]->boundary)
			m->eff[k]->boundary(c->p[tc_effect_index(m->eff[k]->name)], &bc);
	for (int k = 0; k < nzg + nzb; k++)
		cells[k] = k < nzg ? 1 : 0;
	if (nzg > 0) {
		f.zlo = TC_FACE_MOULD;
		f.side_gravel_below = nzg;
	}
	tw_thermal_free(&sp->th);
	return tw_thermal_init(&sp->th, nx + 1, ny + 1, nzg + nzb + 1, sp->L / 2 / nx,
			       sp->W / 2 / ny, sp->H / nzb, cells, mats, 2, &f, &bc,
			       c->thermal_dt, m->T0);
}

/* The section fit of the zones' eigenstrain at mid-length: a + b (z - z̄) at each gauge's
 * depth, the plane-section estimate that carries a gauge's value between mechanics steps. */
static void section_proxy(struct tw_specimen *sp, double *theta)
{
	const struct tw_model *m = sp->model;
	const struct tw_thermal *th = &sp->th;
	int nzg = sp->Hg > 0 ? (int)lround(sp->Hg / th->dz) : 0, nz = th->nz - 1 - nzg;
	double sw = 0, sz = 0, se = 0, szz = 0, sze = 0;

	for (int k = 0; k < nz; k++) {
		double z = (k + 0.5) * th->dz, d = 1 - z / sp->H;
		for (int j = 0; j + 1 < th->ny; j++) {
			double y = sp->W / 2 + (j + 0.5) * th->dy;
			double T = tw_zone_T(sp, sp->L / 2 + th->dx / 2, y, sp->Hg + z);
			double e = tw_asphalt_strain(m, T, d);

			sw += 1, sz += z, se += e, szz += z * z, sze += z * e;
		}
	}
	{
		double zb = sz / sw, eb = se / sw, b = (sze - sw * zb * eb) / (szz - sw * zb * zb);

		for (int i = 0; i < sp->ng; i++)
			theta[i] = eb + b * (sp->H * (1 - sp->g[i].depth) - zb);
	}
}

static double sensor_T(const struct tw_specimen *sp, int where)
{
	const struct tw_thermal *th = &sp->th;
	int nzg = sp->Hg > 0 ? (int)lround(sp->Hg / th->dz) : 0;

	if (where == 1)
		return tw_thermal_at(th, 0, 0, nzg);
	return tw_thermal_at(th, 0, 0, th->nz - 1);
}

/* A strain gauge's own temperature: the side face at mid-length, at the gauge's depth
 * (between the two node layers around it), what its thermal output follows. */
static double gauge_T(const struct tw_specimen *sp, double depth)
{
	const struct tw_thermal *th = &sp->th;
	int nzg = sp->Hg > 0 ? (int)lround(sp->Hg / th->dz) : 0, nzb = th->nz - 1 - nzg;
	double z = (1 - depth) * nzb;
	int k = (int)floor(z);
	double f;

	if (k >= nzb)
		k = nzb - 1;
	if (k < 0)
		k = 0;
	f = z - k;
	return (1 - f) * tw_thermal_at(th, 0, th->ny - 1, nzg + k) +
	       f * tw_thermal_at(th, 0, th->ny - 1, nzg + k + 1);
}

static void specimen_sample(struct tw_specimen *sp)
{
	memcpy(sp->theta_prev, sp->theta_now, sizeof(sp->theta_now));
	memcpy(sp->T_sensor_prev, sp->T_sensor, sizeof(sp->T_sensor));
	memcpy(sp->T_gauge_prev, sp->T_gauge, sizeof(sp->T_gauge));
	section_proxy(sp, sp->theta_now);
	for (int i = 0; i < sp->ns; i++)
		sp->T_sensor[i] = sensor_T(sp, sp->s[i].where);
	for (int g = 0; g < sp->ng; g++)
		sp->T_gauge[g] = gauge_T(sp, sp->g[g].depth);
}

/* What a gauge reads between mechanics steps: its value at the last step plus its
 * plane-section estimate's change since, scaled by the ratio of the last two steps. */
static double carried_value(const struct tw_specimen *sp, int g, double theta)
{
	double d_last = sp->theta_mech[1][g] - sp->theta_mech[0][g];
	double slope = 1.0;

	if (sp->nmech >= 2 && fabs(d_last) > 1e-3)
		slope = (sp->val_mech[1][g] - sp->val_mech[0][g]) / d_last;
	if (slope < 0)
		slope = 0;
	if (slope > 1.5)
		slope = 1.5;
	return sp->val_mech[1][g] + slope * (theta - sp->theta_mech[1][g]);
}

static double max_change_C(struct tw_specimen *sp);

/*
 * Adaptive mechanics steps. Between steps a gauge carries its value along its plane-section
 * estimate (carried_value); at a step the solved value shows how far that carried value had
 * drifted: the step's error, which grows as the square of the change since the last step. The
 * change that triggers the next step is set so that its error stays near step_tolerance_ue
 * (twin.conf; 0: the configured steps, fixed), never finer than max_dT_C nor more than
 * STEP_MAX_X times coarser. When the air changes course (it is STEP_KINK_OFF_C away from where
 * the last interval's rate would have put it, as at the start and the end of the ramp)
 * the steps start again STEP_KINK_X times finer than max_dT_C and step_s, and may stay that
 * fine until a step's error is back within the tolerance: the field's shape changes fastest
 * there, and at the configured steps a gauge's carried value was 2 µε off in the first ten
 * minutes of the ramp (the calibrated composite's upper gauge; a twin beside the test stepping
 * at other times was 5 µε apart, the deviation band). The time between steps while the field
 * moves at all grows and shrinks with the change, from step_s up to STEP_MAX_X times it. A
 * specimen at rest starts as after a kink.
 * The Mohr–Coulomb gravel keeps the configured steps: its plastic strain is integrated along
 * the path, and coarser steps do not converge (its iteration halves them: on the −20 °C
 * program the adaptive steps made 61 steps but 113 halvings and 5804 solves, against 2080 on
 * the configured ones with the same stall watch; docs/twin.md: speed). So does every specimen while an
 * effect's inelastic strain runs on in time (stress_update), which the carried values cannot
 * see.
 */
#define STEP_MAX_X 8.0
#define STEP_KINK_X 4.0
#define STEP_KINK_OFF_C 0.15

/* Whether this specimen's steps follow their error (adapt_step), or stay the configured ones. */
static int steps_adapt(const struct tw_specimen *sp)
{
	const struct tw_cfg *c = &sp->model->cfg;

	return c->step_tol > 0 && !(sp->kind == TW_COMPOSITE && c->gravel == TC_GRAVEL_MC) &&
	       !tw_has_stress_update(sp->model);
}

static void adapt_step(struct tw_specimen *sp, double change, double interval, double err)
{
	const struct tw_cfg *c = &sp->model->cfg;
	double grow = err > 0 ? 0.9 * sqrt(c->step_tol / err) : 2.0, next;

	if (!steps_adapt(sp))
		return;
	if (sp->kink) {
		/* the step the kink called: what it carried was the old course's error; the
		 * next ones start fine */
		sp->kink = 0;
		sp->dT_next = c->max_dT * sp->step_floor;
		sp->dt_next = c->step_s * sp->step_floor;
		return;
	}
	if (err <= c->step_tol)
		sp->step_floor = 1;
	if (grow > 2)
		grow = 2;
	if (grow < 0.5)
		grow = 0.5;
	next = change * grow;
	if (next < c->max_dT * sp->step_floor)
		next = c->max_dT * sp->step_floor;
	if (next > STEP_MAX_X * c->max_dT)
		next = STEP_MAX_X * c->max_dT;
	sp->dT_next = next;
	next = interval * grow;
	if (next < c->step_s * sp->step_floor)
		next = c->step_s * sp->step_floor;
	if (next > STEP_MAX_X * c->step_s)
		next = STEP_MAX_X * c->step_s;
	sp->dt_next = next;
}

static int specimen_mech_step(struct tw_specimen *sp, double t)
{
	double dt = sp->nmech ? t - sp->t_mech[1] : 0, pred[TC_MAX_CH], change = max_change_C(sp);
	int known = sp->nmech >= 2, rc;

	for (int g = 0; g < sp->ng; g++)
		pred[g] = carried_value(sp, g, sp->theta_now[g]);
	rc = tw_mech_solve(sp, t, dt);
	if (rc < 0)
		return rc;
	sp->t_mech[0] = sp->t_mech[1];
	memcpy(sp->val_mech[0], sp->val_mech[1], sizeof(sp->val_mech[0]));
	memcpy(sp->theta_mech[0], sp->theta_mech[1], sizeof(sp->theta_mech[0]));
	sp->t_mech[1] = t;
	sp->air_mech[0] = sp->air_mech[1];
	sp->air_mech[1] = sp->th.air;
	tw_mech_gauges(sp, sp->val_mech[1]);
	memcpy(sp->theta_mech[1], sp->theta_now, sizeof(sp->theta_now));
	sp->nmech++;
	if (known) {
		double err = 0;

		for (int g = 0; g < sp->ng; g++)
			if (fabs(sp->val_mech[1][g] - pred[g]) > err)
				err = fabs(sp->val_mech[1][g] - pred[g]);
		if (err > sp->step_err_max)
			sp->step_err_max = err;
		if (getenv("TCRIG_TWIN_DEBUG"))
			fprintf(stderr, "twin: specimen %d: step at t=%.0f, change %.3f °C, carried "
					"value off by %.3f µε\n",
				sp->kind, t, change, err);
		adapt_step(sp, change, dt, err);
	}
	return 0;
}

/* The largest change of a zone's eigenstrain since the last mechanics step, as °C. */
static double max_change_C(struct tw_specimen *sp)
{
	const struct tw_model *m = sp->model;
	struct tw_fd *fd = NULL;
	double worst = 0, a = m->cfg.alpha0 > 1 ? m->cfg.alpha0 : 30;
	(void)fd;

	/* sampled over the mid-length section proxy and the sensors: cheap and monotone with the
	 * field's change */
	for (int i = 0; i < sp->ng; i++) {
		double d = fabs(sp->theta_now[i] - sp->theta_mech[1][i]) / a;
		if (d > worst)
			worst = d;
	}
	return worst;
}

/* Advances one specimen's heat through the thermal steps up to t, with mechanics when due. */
static int specimen_advance(struct tw_specimen *sp, double t_from, double t_to, double air)
{
	const struct tw_cfg *c = &sp->model->cfg;
	double dt = c->thermal_dt, t = t_from;

	while (t + dt <= t_to + 1e-9) {
		double ch;

		double w0 = tc_wall_now(), w1;

		if (tw_has_gravel_heat(sp->model))
			tw_thermal_step_latent(&sp->th, air, gravel_extra_cap_cb,
					       (void *)sp->model);
		else
			tw_thermal_step(&sp->th, air);
		t += dt;
		specimen_sample(sp);
		w1 = tc_wall_now();
		sp->wall_thermal += w1 - w0;
		ch = max_change_C(sp);
		if (sp->nmech >= 2 && steps_adapt(sp) && sp->step_floor == 1 &&
		    t > sp->t_mech[1]) {
			double r0 = (sp->air_mech[1] - sp->air_mech[0]) / (sp->t_mech[1] - sp->t_mech[0]);
			double r1 = (air - sp->air_mech[1]) / (t - sp->t_mech[1]);
			/* the air this far from where the last rate would have it (a chamber's air
			 * reads to ±0.05 °C) */
			double off = fabs(r1 - r0) * (t - sp->t_mech[1]);

			if (off > STEP_KINK_OFF_C) {
				sp->step_floor = 1 / STEP_KINK_X;
				sp->dT_next = c->max_dT * sp->step_floor;
				sp->dt_next = c->step_s * sp->step_floor;
				sp->kink = 1;
			}
		}
		/* mechanics when the temperatures have moved; and at least every step_s while an
		 * effect's inelastic strain runs on in time (relaxation, creep in a hold) */
		int due = t - sp->t_mech[1] >= sp->dt_next - 1e-9;

		if (ch >= sp->dT_next || (due && (ch >= 0.002 || tw_has_stress_update(sp->model)))) {
			int rc = specimen_mech_step(sp, t);
			sp->wall_mech += tc_wall_now() - w1;
			if (rc < 0)
				return rc;
		}
	}
	return 0;
}

static void specimen_reset(struct tw_specimen *sp)
{
	tw_thermal_reset(&sp->th, sp->model->T0);
	tw_mech_reset(sp);
	sp->nmech = 0;
	sp->t_mech[0] = sp->t_mech[1] = 0;
	memset(sp->val_mech, 0, sizeof(sp->val_mech));
	specimen_sample(sp);
	specimen_sample(sp);
	memcpy(sp->theta_mech[0], sp->theta_now, sizeof(sp->theta_now));
	memcpy(sp->theta_mech[1], sp->theta_now, sizeof(sp->theta_now));
	sp->iterations = 0;
	sp->steps = 0;
	sp->dT_next = sp->model->cfg.max_dT;
	sp->dt_next = sp->model->cfg.step_s;
	sp->step_floor = 1;
	sp->kink = 0;
	if (steps_adapt(sp)) {
		/* from rest, the first steps are as after a kink: until two steps are solved, a
		 * gauge carries its plane-section estimate whole (slope 1), which the composite's
		 * upper gauge follows only by two thirds at the start of the ramp */
		sp->step_floor = 1 / STEP_KINK_X;
		sp->dT_next *= sp->step_floor;
		sp->dt_next *= sp->step_floor;
	}
	sp->step_err_max = 0;
	sp->air_mech[0] = sp->air_mech[1] = sp->model->T0;
	sp->wall_thermal = sp->wall_mech = 0;
}

/* ---- workers ------------------------------------------------------------------------------ */

static void *worker(void *arg)
{
	struct tw_model *m = arg;
	int seen = 0;

	pthread_mutex_lock(&m->mu);
	for (;;) {
		void (*job)(void *);
		void *job_arg;

		while (m->go_gen == seen && !m->quit)
			pthread_cond_wait(&m->cv_go, &m->mu);
		if (m->quit)
			break;
		seen = m->go_gen;
		job = m->job;
		job_arg = m->job_arg;
		pthread_mutex_unlock(&m->mu);
		job(job_arg);
		pthread_mutex_lock(&m->mu);
		m->done_count++;
		pthread_cond_signal(&m->cv_done);
	}
	pthread_mutex_unlock(&m->mu);
	return NULL;
}

/* Hands job(arg) to the worker thread; worker_wait waits for it to end. */
static void worker_start(struct tw_model *m, void (*job)(void *), void *arg)
{
	pthread_mutex_lock(&m->mu);
	m->job = job;
	m->job_arg = arg;
	m->done_count = 0;
	m->go_gen++;
	pthread_cond_signal(&m->cv_go);
	pthread_mutex_unlock(&m->mu);
}

static void worker_wait(struct tw_model *m)
{
	pthread_mutex_lock(&m->mu);
	while (m->done_count == 0)
		pthread_cond_wait(&m->cv_done, &m->mu);
	pthread_mutex_unlock(&m->mu);
}

/* A specimen's failure: its message kept in it, for the caller's thread if it failed on the
 * worker (tc_err's message is per thread). */
static void keep_worker_err(struct tw_specimen *sp)
{
	tc_strlcpy(sp->err, tc_err_msg(), sizeof(sp->err));
}

/* The worker's failure as the caller's thread's error. */
static int worker_err(const struct tw_specimen *sp)
{
	return tc_err(sp->rc, "%s", sp->err);
}

/* The specimen the worker runs: the composite, when there is a worker and a specimen beside
 * it; -1 when every specimen runs on the caller's thread. */
static int worker_specimen(const struct tw_model *m)
{
	for (int i = 0; m->nthr && m->nsp > 1 && i < m->nsp; i++)
		if (m->sp[i].kind == TW_COMPOSITE)
			return i;
	return -1;
}

/* The time of the last heat step at or before t, the last one having been at t_th. */
static double heat_steps_to(double t_th, double dt, double t)
{
	while (t_th + dt <= t + 1e-9)
		t_th += dt;
	return t_th;
}

static int time_went_backwards(double t, double t_prev)
{
	return tc_err(-EINVAL, "twin: time went backwards (%g after %g s)", t, t_prev);
}

/* The worker's part of tc_twin_advance: the composite's heat and mechanics up to m->t. */
static void advance_job(void *arg)
{
	struct tw_specimen *sp = arg;
	const struct tw_model *m = sp->model;

	sp->rc = specimen_advance(sp, m->t_th, m->t, m->air);
	if (sp->rc < 0)
		keep_worker_err(sp);
}

/* ---- the model ---------------------------------------------------------------------------- */

/* A specimen of this kind in sp: its size and the rig's channels on it; 0 if the rig has
 * none there (then it is not part of the model). */
static int specimen_init(struct tw_model *m, enum tw_kind kind, struct tw_specimen *sp)
{
	const struct tw_cfg *c = &m->cfg;
	const struct tc_config *rig = m->rig;
	static const char *const names[] = {"free", "composite", "reference"};

	memset(sp, 0, sizeof(*sp));
	sp->kind = kind;
	sp->model = m;
	if (kind == TW_REFERENCE) {
		sp->L = c->ref[0], sp->W = c->ref[1], sp->H = c->ref[2];
	} else {
		sp->L = c->beam[0], sp->W = c->beam[1], sp->H = c->beam[2];
	}
	sp->Hg = kind == TW_COMPOSITE ? c->gravel_h : 0;
	for (int i = 0; i < rig->nch; i++) {
		const struct tc_channel_cfg *ch = &rig->ch[i];

		if (ch->kind == TC_CH_STRAIN && strcmp(ch->specimen, names[kind]) == 0) {
			sp->g[sp->ng].ch = i;
			sp->g[sp->ng].depth = ch->depth_frac;
			sp->ng++;
		} else if (ch->kind == TC_CH_TEMPERATURE) {
			int where = -1;

			if (strcmp(ch->specimen, names[kind]) == 0)
				where = 0;
			else if (kind == TW_COMPOSITE && strcmp(ch->specimen, "gravel") == 0)
				where = 1;
			if (where >= 0) {
				sp->s[sp->ns].ch = i;
				sp->s[sp->ns].where = where;
				sp->ns++;
			}
		}
	}
	return sp->ng > 0 || sp->ns > 0;
}

/* A specimen's heat grid and mechanics (its meshes and their factors, or its DEM packing). */
static int specimen_build(struct tw_specimen *sp)
{
	int rc = thermal_build(sp);

	if (rc < 0)
		return rc;
	rc = tw_mech_create(sp);
	if (rc < 0)
		tw_thermal_free(&sp->th);
	return rc;
}

static void build_job(void *arg)
{
	struct tw_specimen *sp = arg;

	sp->rc = specimen_build(sp);
	if (sp->rc < 0)
		keep_worker_err(sp);
}

/*
 * The specimens the rig has gauges or sensors on, built: the composite on the worker thread
 * while the beams are built here (the free beam's factorisation, 0.2 s, is the longest, the
 * composite's 0.09 s; the calibration makes a twin for every run). A specimen that failed to
 * build is freed by model_unbuild with the others.
 */
static int model_build(struct tw_model *m)
{
	static const enum tw_kind kinds[] = {TW_FREE, TW_COMPOSITE, TW_REFERENCE};
	int rc = 0, ci = -1;

	collect_effects(m);
	m->nsp = 0;
	for (int k = 0; k < 3; k++)
		if (specimen_init(m, kinds[k], &m->sp[m->nsp]))
			m->nsp++;
	ci = worker_specimen(m);
	if (ci >= 0)
		worker_start(m, build_job, &m->sp[ci]);
	for (int i = 0; i < m->nsp && rc >= 0; i++)
		if (i != ci)
			rc = specimen_build(&m->sp[i]);
	if (ci >= 0) {
		worker_wait(m);
		if (rc >= 0 && m->sp[ci].rc < 0)
			rc = worker_err(&m->sp[ci]);
	}
	return rc;
}

static void model_unbuild(struct tw_model *m)
{
	for (int i = 0; i < m->nsp; i++) {
		tw_mech_destroy(&m->sp[i]);
		tw_thermal_free(&m->sp[i].th);
	}
	m->nsp = 0;
}

void tc_twin_destroy(struct tc_twin_model *tw)
{
	struct tw_model *m = (struct tw_model *)tw;

	if (!m)
		return;
	if (m->nthr) {
		pthread_mutex_lock(&m->mu);
		m->quit = 1;
		pthread_cond_broadcast(&m->cv_go);
		pthread_mutex_unlock(&m->mu);
		pthread_join(m->thr[0], NULL);
		pthread_mutex_destroy(&m->mu);
		pthread_cond_destroy(&m->cv_go);
		pthread_cond_destroy(&m->cv_done);
	}
	model_unbuild(m);
	if (m->have_pack)
		tw_packing_free(&m->pack);
	free(m->meas_state);
	free(m);
}

int tc_twin_create(struct tc_twin_model **out, const struct tc_config *rig, const struct tc_twin_opts *o)
{
	struct tw_model *m = calloc(1, sizeof(*m));
	int rc;

	*out = NULL;
	if (!m)
		return tc_err(-ENOMEM, "twin: out of memory");
	m->rig = rig;
	m->T0 = rig->program.initial_C;
	rc = tw_cfg_load(&m->cfg, rig, o);
	/* the worker first: it builds the composite */
	if (rc >= 0 && m->cfg.threads > 1) {
		pthread_mutex_init(&m->mu, NULL);
		pthread_cond_init(&m->cv_go, NULL);
		pthread_cond_init(&m->cv_done, NULL);
		if (pthread_create(&m->thr[0], NULL, worker, m) == 0)
			m->nthr = 1;
	}
	if (rc >= 0)
		rc = model_build(m);
	if (rc >= 0) {
		m->meas_state = calloc((size_t)rig->nch * 64, sizeof(double));
		if (!m->meas_state)
			rc = tc_err(-ENOMEM, "twin: out of memory");
	}
	if (rc < 0) {
		tc_twin_destroy((struct tc_twin_model *)m);
		return rc;
	}
	*out = (struct tc_twin_model *)m;
	return tc_twin_reset(*out);
}

static void compute_values(struct tw_model *m, double t, double *v);

int tc_twin_reset(struct tc_twin_model *tw)
{
	struct tw_model *m = (struct tw_model *)tw;

	m->t = m->t_th = 0;
	m->air = m->T0;
	for (int i = 0; i < m->nsp; i++) {
		specimen_reset(&m->sp[i]);
		if (m->sp[i].rc < 0)
			return m->sp[i].rc;
	}
	memset(m->meas_state, 0, (size_t)m->rig->nch * 64 * sizeof(double));
	m->t_last_values = 0;
	compute_values(m, 0, m->last_values);
	return 0;
}

int tc_twin_advance(struct tc_twin_model *tw, double t, double air)
{
	struct tw_model *m = (struct tw_model *)tw;
	double dt = m->cfg.thermal_dt;
	int due, rc = 0;

	if (!(t >= m->t - 1e-9))
		return time_went_backwards(t, m->t);
	if (!isfinite(air))
		air = m->air; /* a missing reading: keep the last */
	due = heat_steps_to(m->t_th, dt, t) > m->t_th;
	m->air = air;
	m->t = t;
	if (due) {
		int ci = worker_specimen(m);

		if (ci >= 0)
			worker_start(m, advance_job, &m->sp[ci]);
		for (int i = 0; i < m->nsp; i++)
			if (i != ci)
				m->sp[i].rc = specimen_advance(&m->sp[i], m->t_th, t, air);
		if (ci >= 0)
			worker_wait(m);
		m->t_th = heat_steps_to(m->t_th, dt, t);
		for (int i = 0; i < m->nsp; i++)
			if (m->sp[i].rc < 0)
				rc = i == ci ? worker_err(&m->sp[i]) : m->sp[i].rc;
		if (rc < 0)
			return rc;
	}
	compute_values(m, t, m->last_values);
	m->t_last_values = t;
	return 0;
}

/* Whether the top face is held at the air (no film between): its sensor then reads the air
 * now, not as of the last heat step. */
static int top_at_air(const struct tw_specimen *sp)
{
	const struct tw_thermal *th = &sp->th;

	return th->fixed[(size_t)(th->nz - 1) * th->nx * th->ny] != 0;
}

/* One specimen's true values at t: its gauges' strains carried from the last steps and its
 * sensors' temperatures, both extrapolated from the last thermal step (at t_th), into v and
 * T_own (each channel's own true temperature) at the specimen's channels. */
static void specimen_values(const struct tw_specimen *sp, double t, double t_th, double air,
			    double *v, double *T_own)
{
	double f = (t - t_th) / sp->model->cfg.thermal_dt; /* beyond the last thermal step */

	for (int g = 0; g < sp->ng; g++) {
		double th = sp->theta_now[g] + f * (sp->theta_now[g] - sp->theta_prev[g]);

		v[sp->g[g].ch] = carried_value(sp, g, th);
		T_own[sp->g[g].ch] = sp->T_gauge[g] + f * (sp->T_gauge[g] - sp->T_gauge_prev[g]);
	}
	for (int k = 0; k < sp->ns; k++) {
		double T = sp->T_sensor[k];

		if (sp->s[k].where == 0 && top_at_air(sp))
			T = air; /* the top surface is at the air (no film) */
		else
			T += f * (sp->T_sensor[k] - sp->T_sensor_prev[k]);
		v[sp->s[k].ch] = T_own[sp->s[k].ch] = T;
	}
}

/* The chamber's channels: the air. */
static void chamber_values(const struct tc_config *rig, double air, double *v, double *T_own)
{
	for (int i = 0; i < rig->nch; i++)
		if (rig->ch[i].kind == TC_CH_TEMPERATURE && strcmp(rig->ch[i].specimen, "chamber") == 0)
			v[i] = T_own[i] = air;
}

/* What the instruments make of the true values v at t (dt_read after the last reading): the
 * effects' measured-value hooks, each channel's state in m->meas_state. */
static void measured_values(struct tw_model *m, double t, double dt_read, double air, double *v,
			    const double *T_own)
{
	const struct tc_config *rig = m->rig;

	for (int k = 0; k < m->neff; k++) {
		const struct tc_effect_ops *o = m->eff[k];
		int e = tc_effect_index(o->name);

		if (!(o->hooks & TC_HOOK_MEASURED) || !o->measured)
			continue;
		for (int i = 0; i < rig->nch; i++) {
			struct tc_reading_ctx r = {0};

			if (!isfinite(v[i]))
				continue;
			r.is_strain = rig->ch[i].kind == TC_CH_STRAIN;
			r.channel = i;
			r.t_s = t;
			r.dt_s = dt_read;
			/* the instrument's own true temperature: not its partner sensor's, nor a
			 * reading an earlier hook has changed (a lagging sensor) */
			r.T_C = isfinite(T_own[i]) ? T_own[i] : air;
			r.T0_C = m->T0;
			r.value = v[i];
			r.state = m->meas_state + (size_t)i * 64 + 8 * k;
			o->measured(m->cfg.p[e], &r);
			v[i] = r.value;
		}
	}
}

/* True values at t from the last steps, then what the instruments make of them. */
static void compute_values(struct tw_model *m, double t, double *v)
{
	const struct tc_config *rig = m->rig;
	double *T_own = m->last_T_own;

	for (int i = 0; i < rig->nch; i++)
		v[i] = T_own[i] = NAN;
	for (int s = 0; s < m->nsp; s++)
		specimen_values(&m->sp[s], t, m->t_th, m->air, v, T_own);
	chamber_values(rig, m->air, v, T_own);
	measured_values(m, t, t - m->t_last_values, m->air, v, T_own);
}

void tc_twin_values(const struct tc_twin_model *tw, double *v)
{
	const struct tw_model *m = (const struct tw_model *)tw;

	memcpy(v, m->last_values, (size_t)m->rig->nch * sizeof(double));
}

void tc_twin_instrument_T(const struct tc_twin_model *tw, double *T)
{
	const struct tw_model *m = (const struct tw_model *)tw;

	memcpy(T, m->last_T_own, (size_t)m->rig->nch * sizeof(double));
}

double tc_twin_time(const struct tc_twin_model *tw)
{
	return ((const struct tw_model *)tw)->t;
}

/* ---- effects ------------------------------------------------------------------------------ */

int tc_twin_set_effect(struct tc_twin_model *tw, const char *name, int enabled, const double *p)
{
	struct tw_model *m = (struct tw_model *)tw;
	const struct tc_effect_ops *ops = tc_effect_find(name);
	int e = tc_effect_index(name), rebuild;

	if (!ops)
		return -ENOENT;
	if (p)
		for (int i = 0; i < ops->nparam; i++)
			if (!(p[i] >= ops->param[i].lo && p[i] <= ops->param[i].hi))
				return tc_err(-EINVAL, "effect %s: %s = %g is outside [%g, %g] %s",
					      name, ops->param[i].name, p[i], ops->param[i].lo,
					      ops->param[i].hi, ops->param[i].unit);
	if (p)
		memcpy(m->cfg.p[e], p, (size_t)ops->nparam * sizeof(double));
	rebuild = (ops->hooks & (TC_HOOK_STRESS_UPDATE | TC_HOOK_INTERLAYER)) &&
		  m->cfg.enabled[e] != !!enabled;
	m->cfg.enabled[e] = !!enabled;
	collect_effects(m);
	if (ops->hooks & TC_HOOK_BOUNDARY)
		for (int i = 0; i < m->nsp; i++) {
			int rc = thermal_build(&m->sp[i]);
			if (rc < 0)
				return rc;
		}
	if (rebuild) {
		model_unbuild(m);
		return model_build(m) < 0 ? -EINVAL : tc_twin_reset(tw);
	}
	return 0;
}

int tc_twin_get_effect(const struct tc_twin_model *tw, const char *name, double *p)
{
	const struct tw_model *m = (const struct tw_model *)tw;
	const struct tc_effect_ops *ops = tc_effect_find(name);
	int e = tc_effect_index(name);

	if (!ops)
		return -ENOENT;
	if (p)
		memcpy(p, m->cfg.p[e], (size_t)ops->nparam * sizeof(double));
	return m->cfg.enabled[e];
}

/* ---- whole histories --------------------------------------------------------------------- */

int tc_twin_program_history(const struct tc_config *rig, double **t, double **air, size_t *n)
{
	const struct tc_program_cfg *p = &rig->program;
	size_t len = (size_t)ceil(tc_program_duration_s(p)) + 1;
	double ramp_end = p->initial_hold_s + (p->final_C - p->initial_C) / p->ramp_C_per_s;

	*t = malloc(len * sizeof(double));
	*air = malloc(len * sizeof(double));
	if (!*t || !*air) {
		free(*t);
		free(*air);
		return tc_err(-ENOMEM, "twin: out of memory");
	}
	for (size_t i = 0; i < len; i++) {
		double s = (double)i;

		(*t)[i] = s;
		if (s <= p->initial_hold_s)
			(*air)[i] = p->initial_C;
		else if (s < ramp_end)
			(*air)[i] = p->initial_C + p->ramp_C_per_s * (s - p->initial_hold_s);
		else
			(*air)[i] = p->final_C;
	}
	*n = len;
	return 0;
}

/* Mean of column c of rows with t in (a, b]. */
static double window_mean(const double *t, const double *out, size_t n, int nch, int c, double a,
			  double b)
{
	double s = 0;
	int k = 0;

	for (size_t i = 0; i < n; i++)
		if (t[i] > a && t[i] <= b && isfinite(out[i * nch + c])) {
			s += out[i * nch + c];
			k++;
		}
	return k ? s / k : NAN;
}

int tc_twin_run(struct tc_twin_model *tw, const double *t, const double *air, size_t n, double *out,
		struct tc_twin_result *res)
{
	return tc_twin_run_T(tw, t, air, n, out, NULL, res);
}

/*
 * A whole history with the worker thread: the composite runs through every sample on the
 * worker while the beams and the chamber run on the caller's thread, each part writing its own
 * specimens' channels of every sample (v and T_own, n × nch); the instruments' hooks then go
 * through the samples in order. The values are those of tc_twin_advance sample by sample (the
 * specimens do not interact, and each part takes the same heat steps), without a handoff at
 * every heat step nor the worker idle while the values are made: the −20 °C program with mc
 * gravel spent 0.33 s of its 2.1 s so.
 */
struct run_part {
	struct tw_model *m;
	const double *t, *air; /* the samples' times and (known) air temperatures */
	size_t n;
	double *v, *T_own;
	int sp[3], nsp;	 /* the specimens of this part */
	int chamber;	 /* and the chamber's channels */
	double t_th;	 /* the last heat step's time, at the end */
	int rc;
	struct tw_specimen *failed; /* the specimen that failed (its message in ->err) */
	atomic_int *stop;	    /* the other part has failed */
};

static void run_part(struct run_part *p)
{
	struct tw_model *m = p->m;
	double dt = m->cfg.thermal_dt, t_th = m->t_th;
	int nch = m->rig->nch;

	for (size_t i = 0; i < p->n && !atomic_load(p->stop); i++) {
		double *v = p->v + i * nch, *T_own = p->T_own + i * nch;

		if (heat_steps_to(t_th, dt, p->t[i]) > t_th) {
			for (int k = 0; k < p->nsp; k++) {
				struct tw_specimen *sp = &m->sp[p->sp[k]];

				sp->rc = specimen_advance(sp, t_th, p->t[i], p->air[i]);
				if (sp->rc < 0) {
					keep_worker_err(sp);
					p->rc = sp->rc;
					p->failed = sp;
					atomic_store(p->stop, 1);
					return;
				}
			}
			t_th = heat_steps_to(t_th, dt, p->t[i]);
		}
		for (int k = 0; k < p->nsp; k++)
			specimen_values(&m->sp[p->sp[k]], p->t[i], t_th, p->air[i], v, T_own);
		if (p->chamber)
			chamber_values(m->rig, p->air[i], v, T_own);
	}
	p->t_th = t_th;
}

static void run_part_job(void *arg)
{
	run_part(arg);
}

static int run_parallel(struct tw_model *m, const double *t, const double *air, size_t n,
			double *v, double *T_own)
{
	int nch = m->rig->nch, rc;
	double *a = malloc(n * sizeof(double)), t_prev = m->t, a_prev = m->air, t_read;
	atomic_int stop = 0;
	struct run_part pw = {.m = m, .t = t, .n = n, .v = v, .T_own = T_own, .stop = &stop};
	struct run_part pc = pw;

	if (!a)
		return tc_err(-ENOMEM, "twin: out of memory");
	for (size_t i = 0; i < n; i++) {
		if (!(t[i] >= t_prev - 1e-9)) {
			free(a);
			return time_went_backwards(t[i], t_prev);
		}
		t_prev = t[i];
		a[i] = a_prev = isfinite(air[i]) ? air[i] : a_prev; /* a missing reading: the last */
	}
	for (size_t i = 0; i < n * (size_t)nch; i++)
		v[i] = T_own[i] = NAN;
	pw.air = pc.air = a;
	pc.chamber = 1;
	for (int i = 0; i < m->nsp; i++) {
		struct run_part *p = i == worker_specimen(m) ? &pw : &pc;

		p->sp[p->nsp++] = i;
	}
	worker_start(m, run_part_job, &pw);
	run_part(&pc);
	worker_wait(m);
	rc = pc.rc < 0 ? pc.rc : pw.rc < 0 ? worker_err(pw.failed) : 0;
	if (rc >= 0) {
		t_read = m->t_last_values;
		for (size_t i = 0; i < n; i++) {
			measured_values(m, t[i], t[i] - t_read, a[i], v + i * nch, T_own + i * nch);
			t_read = t[i];
		}
		m->t = m->t_last_values = t[n - 1];
		m->air = a[n - 1];
		m->t_th = pc.t_th;
		memcpy(m->last_values, v + (n - 1) * nch, (size_t)nch * sizeof(double));
		memcpy(m->last_T_own, T_own + (n - 1) * nch, (size_t)nch * sizeof(double));
	}
	free(a);
	return rc;
}

int tc_twin_run_T(struct tc_twin_model *tw, const double *t, const double *air, size_t n,
		  double *out, double *out_T, struct tc_twin_result *res)
{
	struct tw_model *m = (struct tw_model *)tw;
	const struct tc_config *rig = m->rig;
	int nch = rig->nch, rc;
	double *buf = out, w0 = tc_wall_now();
	double t_cool = rig->program.initial_hold_s, base = rig->alpha_baseline_s;

	if (n < 2)
		return tc_err(-EINVAL, "twin: a history needs at least two points");
	if (!buf) {
		buf = malloc(n * (size_t)nch * sizeof(double));
		if (!buf)
			return tc_err(-ENOMEM, "twin: out of memory");
	}
	rc = tc_twin_reset(tw);
	if (rc >= 0 && worker_specimen(m) >= 0) {
		double *T_own = out_T ? out_T : malloc(n * (size_t)nch * sizeof(double));

		rc = T_own ? run_parallel(m, t, air, n, buf, T_own)
			   : tc_err(-ENOMEM, "twin: out of memory");
		if (T_own != out_T)
			free(T_own);
	} else {
		for (size_t i = 0; i < n && rc >= 0; i++) {
			rc = tc_twin_advance(tw, t[i], air[i]);
			if (rc >= 0)
				tc_twin_values(tw, buf + i * nch);
			if (rc >= 0 && out_T)
				tc_twin_instrument_T(tw, out_T + i * nch);
		}
	}
	if (rc >= 0 && res) {
		double t_end = t[n - 1];
		double af = 0, ac = 0;
		int nf = 0, nc = 0;

		memset(res, 0, sizeof(*res));
		for (int c = 0; c < nch; c++) {
			const struct tc_channel_cfg *ch = &rig->ch[c];
			double e0, e1, T0, T1;
			int p = ch->partner_idx;

			if (ch->kind != TC_CH_STRAIN)
				continue;
			e0 = window_mean(t, buf, n, nch, c, t_cool - base, t_cool);
			e1 = window_mean(t, buf, n, nch, c, t_end - base, t_end);
			T0 = window_mean(t, buf, n, nch, p, t_cool - base, t_cool);
			T1 = window_mean(t, buf, n, nch, p, t_end - base, t_end);
			res->strain_idx[res->nstrain] = c;
			res->alpha[res->nstrain] = fabs(T1 - T0) >= rig->alpha_min_cooling_C
							   ? (e1 - e0) / (T1 - T0)
							   : NAN;
			if (isfinite(res->alpha[res->nstrain])) {
				if (strcmp(ch->specimen, "free") == 0)
					af += res->alpha[res->nstrain], nf++;
				else if (strcmp(ch->specimen, "composite") == 0)
					ac += res->alpha[res->nstrain], nc++;
			}
			res->nstrain++;
		}
		res->alpha_free = nf ? af / nf : NAN;
		res->alpha_comp = nc ? ac / nc : NAN;
		res->R = nf && nc ? (res->alpha_free - res->alpha_comp) / res->alpha_free : NAN;
		res->lift_free_um = res->lift_comp_um = NAN;
		for (int i = 0; i < m->nsp; i++) {
			res->steps += m->sp[i].steps;
			res->iterations += m->sp[i].iterations;
			if (m->sp[i].kind == TW_FREE)
				res->lift_free_um = tw_mech_end_lift_um(&m->sp[i]);
			else if (m->sp[i].kind == TW_COMPOSITE)
				res->lift_comp_um = tw_mech_end_lift_um(&m->sp[i]);
		}
		res->wall_s = tc_wall_now() - w0;
		if (getenv("TCRIG_TWIN_DEBUG"))
			for (int i = 0; i < m->nsp; i++)
				fprintf(stderr, "twin: specimen %d: %d steps, %ld iterations, heat %.3f s, "
						"mechanics %.3f s, carried values off by %.3f µε at "
						"most\n",
					m->sp[i].kind, m->sp[i].steps, m->sp[i].iterations,
					m->sp[i].wall_thermal, m->sp[i].wall_mech,
					m->sp[i].step_err_max);
	}
	if (buf != out)
		free(buf);
	return rc;
}

/* ---- info --------------------------------------------------------------------------------- */

void tc_twin_info(const struct tc_twin_model *tw, struct tc_twin_info *info)
{
	const struct tw_model *m = (const struct tw_model *)tw;

	memset(info, 0, sizeof(*info));
	info->gravel = m->cfg.gravel;
	info->gravel_name = tc_gravel_name(m->cfg.gravel);
	info->zone_mm = m->cfg.zone * 1e3;
	info->composite_xy_mm = m->cfg.gravel == TC_GRAVEL_NONE ? info->zone_mm
								: tw_composite_xy(&m->cfg) * 1e3;
	info->size_cut_mm = m->cfg.size_cut * 1e3;
	tw_cfg_effects_text(&m->cfg, info->effects, sizeof(info->effects));
	tw_cfg_effects_list(&m->cfg, m->cfg.calibrate, info->calibrate, sizeof(info->calibrate));
	for (int i = 0; i < m->nsp; i++)
		if (m->sp[i].kind == TW_COMPOSITE)
			tw_mech_info(&m->sp[i], info);
}

int tc_twin_write_vtk(struct tc_twin_model *tw, const char *dir, int frame)
{
	struct tw_model *m = (struct tw_model *)tw;
	static const char *const names[] = {"free", "composite", "reference"};

	for (int i = 0; i < m->nsp; i++) {
		int rc = tw_mech_vtk(&m->sp[i], dir, names[m->sp[i].kind], frame);
		if (rc < 0)
			return rc;
	}
	return 0;
}
