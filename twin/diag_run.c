/*
 * diag_run.c - the diagnosis engine (see diagnose.h): the twin on a session's own air history,
 * the baseline's calibration, screening and refitting every candidate effect, and the choice of
 * the missing ones.
 */
#include "diagnose.h"
#include "diag_stats.h"
#include "../core/core_program.h"
#include "twin.h"

#include <gsl/gsl_linalg.h>
#include <gsl/gsl_vector.h>
#include <gsl/gsl_errno.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define DEFAULT_STEP_S 10.0
#define FD_STEP 0.02	     /* screening: a parameter step, as a fraction of its range */
#define SCREEN_HALVINGS 3    /* screening: the linearised step halved up to this often */
#define ACCEPT_BIC (-6.0)    /* EFFECTS.md §2 step 5 */
#define ACCEPT_EXPLAINED 0.1 /* and it must remove a real part of the residual */
#define CONFOUND_COS 0.95
#define REFIT_MIN 0.02	     /* screened below this: not refitted, not tried again */
#define FD_ZONE_MM 12.5	     /* the sensitivity model's zones (when the twin's are finer) */
#define AIR_SMOOTH_S 60.0	     /* the chamber's air readings averaged over this */

/* One set of effect settings to evaluate: the candidate (or joint) effects and their vectors. */
struct trial {
	int n;
	const struct tc_effect_ops *ops[TC_DIAG_MAX_MISSING + 1];
	double p[TC_DIAG_MAX_MISSING + 1][TC_EFFECT_MAX_PARAMS];
};

struct ctx {
	const struct tc_diag_opts *o;
	struct tc_session *s;
	struct tc_config cfg;
	struct tc_twin_model *tw;
	/* the sensitivity model: the same twin on a coarser grid, for the finite-difference
	 * columns (what an effect's parameters change), while residuals and every step taken are
	 * evaluated on tw itself; NULL when tw is already that coarse */
	struct tc_twin_model *tw_s;
	int sens;	/* run on tw_s (1) or tw (0) */
	double *base_s;	/* tw_s's baseline prediction */
	size_t n;	/* sampled times */
	size_t *idx;	/* their scans */
	double *t, *air;
	int nch;
	int use[TC_MAX_CH];	 /* the twin predicts it, its sensor is not faulted */
	double w[TC_MAX_CH];	 /* 1/σ */
	double *meas;		 /* nch x n, channel-major */
	double *base;		 /* baseline prediction, nch x n */
	double *rows;		 /* tc_twin_run output, n x nch */
	double *rows_T;		 /* ... and the instruments' own temperatures, n x nch */
	/* those temperatures (nch x n) of the last run, the baseline's and tw_s's baseline's:
	 * what the measured-value effects act with */
	double *T_last, *T_base, *T_base_s;
	const int *phase; /* of each sampled time: 0 initial hold, 1 ramp, 2 final hold, 3 done */
	double rho;
	int runs, runs_s;
	/* calibration */
	int ncal;
	const struct tc_effect_ops *cal[8];
	double cal_p[8][TC_EFFECT_MAX_PARAMS];
};

static double now_wall(void)
{
	return tc_wall_now();
}

static void logf_(const struct ctx *x, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

static void logf_(const struct ctx *x, const char *fmt, ...)
{
	va_list ap;

	if (!x->o->log || x->o->quiet)
		return;
	va_start(ap, fmt);
	fputs("diagnose: ", x->o->log);
	vfprintf(x->o->log, fmt, ap);
	fputc('\n', x->o->log);
	va_end(ap);
}

/* ---- the session's data on the sampled times ---------------------------------------------- */

static double interp(const double *tt, const double *v, size_t m, double t)
{
	size_t lo = 0, hi = m;

	if (m == 0)
		return NAN;
	if (t <= tt[0])
		return v[0];
	if (t >= tt[m - 1])
		return v[m - 1];
	while (hi - lo > 1) {
		size_t mid = (lo + hi) / 2;
		if (tt[mid] <= t)
			lo = mid;
		else
			hi = mid;
	}
	double f = (t - tt[lo]) / (tt[hi] - tt[lo]);
	return v[lo] + f * (v[hi] - v[lo]);
}

/* Mean of the chamber's air readings within ±half of t (NaN if none): the readings carry the
 * controller's sensor noise, which the twin would otherwise feel as air (the small reference
 * beam follows the air within minutes), while the air itself is smooth on this scale. */
static double air_mean(const struct tc_session *s, double t, double half, size_t *lo)
{
	double sum = 0;
	int n = 0;

	while (*lo < s->m && s->ch_time[*lo] < t - half)
		(*lo)++;
	for (size_t k = *lo; k < s->m && s->ch_time[k] <= t + half; k++)
		if (isfinite(s->ch_air[k]))
			sum += s->ch_air[k], n++;
	return n ? sum / n : NAN;
}

/* The air the twin feels: the chamber's readings (smoothed over a minute), else the chamber
 * channel of the rig. */
static int air_history(struct ctx *x)
{
	const struct tc_session *s = x->s;
	int air_ch = -1;
	size_t lo = 0;

	for (int c = 0; c < s->meta.nch; c++)
		if (strcmp(s->meta.ch[c].specimen, "chamber") == 0 &&
		    strcmp(s->meta.ch[c].kind, "temperature") == 0)
			air_ch = c;
	for (size_t i = 0; i < x->n; i++) {
		double a = NAN;

		if (s->m >= 2)
			a = air_mean(s, x->t[i], AIR_SMOOTH_S / 2, &lo);
		if (!isfinite(a) && s->m >= 2)
			a = interp(s->ch_time, s->ch_air, s->m, x->t[i]);
		if (!isfinite(a) && air_ch >= 0)
			a = s->values[x->idx[i] * (size_t)s->meta.nch + (size_t)air_ch];
		if (!isfinite(a))
			a = i ? x->air[i - 1] : x->cfg.program.initial_C;
		x->air[i] = a;
	}
	return 0;
}

static int sample(struct ctx *x, double step_s)
{
	const struct tc_session *s = x->s;
	size_t cap = s->n, k = 0;
	double next = 0;

	x->idx = malloc((cap ? cap : 1) * sizeof(size_t));
	if (!x->idx)
		return -ENOMEM;
	for (size_t i = 0; i < s->n; i++) {
		if (s->time[i] + 1e-9 >= next || i == s->n - 1) {
			x->idx[k++] = i;
			next = s->time[i] + step_s;
		}
	}
	x->n = k;
	if (k < 20)
		return tc_err(-EINVAL, "%s: %zu scans: too short a session to diagnose", s->path, k);
	x->t = malloc(k * sizeof(double));
	x->air = malloc(k * sizeof(double));
	x->meas = malloc((size_t)x->nch * k * sizeof(double));
	x->base = malloc((size_t)x->nch * k * sizeof(double));
	x->rows = malloc((size_t)x->nch * k * sizeof(double));
	x->rows_T = malloc((size_t)x->nch * k * sizeof(double));
	x->T_last = malloc((size_t)x->nch * k * sizeof(double));
	x->T_base = malloc((size_t)x->nch * k * sizeof(double));
	if (!x->t || !x->air || !x->meas || !x->base || !x->rows || !x->rows_T || !x->T_last ||
	    !x->T_base)
		return -ENOMEM;
	for (size_t i = 0; i < k; i++) {
		x->t[i] = s->time[x->idx[i]];
		for (int c = 0; c < x->nch; c++)
			x->meas[(size_t)c * k + i] = s->values[x->idx[i] * (size_t)s->meta.nch + c];
	}
	/* the twin starts at t = 0 */
	if (x->t[0] > 0)
		return tc_err(-EINVAL, "%s: the session's first scan is at %g s, not 0", s->path,
			      x->t[0]);
	return air_history(x);
}

/* ---- running the twin ------------------------------------------------------------------- */

static void remove_offsets(const struct ctx *x, double *pred);

static struct tc_twin_model *model(const struct ctx *x)
{
	return x->sens && x->tw_s ? x->tw_s : x->tw;
}

static int set_trial(struct ctx *x, const struct trial *tr, int enable)
{
	for (int k = 0; k < tr->n; k++) {
		int rc = tc_twin_set_effect(model(x), tr->ops[k]->name, enable,
					    enable ? tr->p[k] : NULL);
		if (rc < 0)
			return rc;
	}
	return 0;
}

/* Runs the twin and writes its prediction (channel-major) to pred, zeroed at t = 0 as the gauges
 * were balanced at the start. */
static int run_twin(struct ctx *x, double *pred)
{
	struct tc_twin_result res;
	int rc = tc_twin_run_T(model(x), x->t, x->air, x->n, x->rows, x->rows_T, &res);

	x->runs++;
	if (model(x) == x->tw_s)
		x->runs_s++;
	if (rc < 0)
		return rc;
	for (int c = 0; c < x->nch; c++) {
		int strain = x->cfg.ch[c].kind == TC_CH_STRAIN;
		double z = strain ? x->rows[c] : 0.0;

		for (size_t i = 0; i < x->n; i++) {
			pred[(size_t)c * x->n + i] = x->rows[i * (size_t)x->nch + c] - z;
			x->T_last[(size_t)c * x->n + i] = x->rows_T[i * (size_t)x->nch + c];
		}
	}
	if (pred == x->base || pred == x->base_s)
		memcpy(pred == x->base ? x->T_base : x->T_base_s, x->T_last,
		       (size_t)x->nch * x->n * sizeof(double));
	remove_offsets(x, pred);
	return 0;
}

/* The gauges were balanced at the start of the test with the noise of that moment, which leaves
 * each strain channel an arbitrary constant against the twin: the prediction takes the
 * measurement's mean over the initial hold (before the ramp) as its zero. */
static void remove_offsets(const struct ctx *x, double *pred)
{
	double t_cool = x->cfg.program.initial_hold_s;

	for (int c = 0; c < x->nch; c++) {
		double s = 0;
		size_t n = 0;

		if (x->cfg.ch[c].kind != TC_CH_STRAIN)
			continue;
		for (size_t i = 0; i < x->n && x->t[i] < t_cool; i++) {
			double e = x->meas[(size_t)c * x->n + i] - pred[(size_t)c * x->n + i];
			if (isfinite(e))
				s += e, n++;
		}
		if (n)
			for (size_t i = 0; i < x->n; i++)
				pred[(size_t)c * x->n + i] += s / (double)n;
	}
}

static int measured_only(const struct tc_effect_ops *o)
{
	return o->hooks == TC_HOOK_MEASURED;
}

/* Applies a measured-value effect to a prediction, as the twin does after its physics, with
 * the instruments' own temperatures T (nch x n) of the run that made it. */
static void apply_measured(const struct ctx *x, const struct tc_effect_ops *o, const double *p,
			   double *pred, const double *T)
{
	double state[TC_MAX_CH][16];

	memset(state, 0, sizeof(state));
	for (size_t i = 0; i < x->n; i++) {
		for (int c = 0; c < x->nch; c++) {
			const struct tc_channel_cfg *ch = &x->cfg.ch[c];
			struct tc_reading_ctx r = {0};
			double *v = &pred[(size_t)c * x->n + i];

			if (!isfinite(*v))
				continue;
			r.is_strain = ch->kind == TC_CH_STRAIN;
			r.channel = c;
			r.t_s = x->t[i];
			r.dt_s = i ? x->t[i] - x->t[i - 1] : 0;
			r.T_C = T[(size_t)c * x->n + i];
			if (!isfinite(r.T_C))
				r.T_C = x->air[i];
			r.T0_C = x->cfg.program.initial_C;
			r.value = *v;
			r.state = state[c];
			o->measured(p, &r);
			*v = r.value;
		}
	}
}

/* The prediction with a trial's effects enabled (the physics re-run unless they only change
 * what the instruments report). */
static int predict_trial(struct ctx *x, const struct trial *tr, double *pred)
{
	struct trial phys = {0}, meas = {0};
	const double *T = x->sens && x->tw_s ? x->T_base_s : x->T_base;
	int rc = 0;

	for (int k = 0; k < tr->n; k++) {
		struct trial *dst = measured_only(tr->ops[k]) ? &meas : &phys;
		dst->ops[dst->n] = tr->ops[k];
		memcpy(dst->p[dst->n], tr->p[k], sizeof(tr->p[k]));
		dst->n++;
	}
	if (phys.n) {
		rc = set_trial(x, &phys, 1);
		if (rc >= 0)
			rc = run_twin(x, pred);
		set_trial(x, &phys, 0);
		if (rc < 0)
			return rc;
		T = x->T_last;
	} else {
		memcpy(pred, x->sens && x->tw_s ? x->base_s : x->base,
		       (size_t)x->nch * x->n * sizeof(double));
	}
	for (int k = 0; k < meas.n; k++)
		apply_measured(x, meas.ops[k], meas.p[k], pred, T);
	if (meas.n)
		remove_offsets(x, pred);
	return 0;
}

/* ---- residual vectors -------------------------------------------------------------------- */

static size_t nres(const struct ctx *x)
{
	size_t m = 0;

	for (int c = 0; c < x->nch; c++)
		if (x->use[c])
			m += x->n;
	return m;
}

/* Weighted residual meas − pred of the used channels; missing samples are 0. The fits are
 * ordinary weighted least squares: pre-whitening with the baseline's AR(1) would whiten away
 * the very misfit that a missing effect leaves (its ρ is that of the misfit, ~1, not that of
 * the noise). The correlation enters where it matters, in the evidence: n_eff. */
static void residual(const struct ctx *x, const double *pred, double *r)
{
	size_t k = 0;

	for (int c = 0; c < x->nch; c++) {
		if (!x->use[c])
			continue;
		for (size_t i = 0; i < x->n; i++) {
			double e = (x->meas[(size_t)c * x->n + i] - pred[(size_t)c * x->n + i]) * x->w[c];

			r[k++] = isfinite(e) ? e : 0;
		}
	}
}

/* The pooled lag-1 autocorrelation of a weighted residual (nres values, channel by channel). */
static double pooled_ar1(const struct ctx *x, const double *r)
{
	double sum = 0;
	int k = 0;

	for (int c = 0; c < x->nch; c++) {
		if (!x->use[c])
			continue;
		sum += tc_diag_ar1(r + (size_t)k * x->n, x->n);
		k++;
	}
	return k ? sum / k : 0;
}

static double ssq(const double *r, size_t m)
{
	double s = 0;

	for (size_t i = 0; i < m; i++)
		s += r[i] * r[i];
	return s;
}

static int set_trial(struct ctx *x, const struct trial *tr, int enable);
static int run_twin(struct ctx *x, double *pred);

/* ---- plausibility (diagnose.h, step 5) ----------------------------------------------------- */

enum { G_FREE, G_COMPOSITE, G_REFERENCE, G_TEMPERATURE, G_N };

static const char *const group_name[G_N] = {"free", "composite", "reference", "temperature"};
static const char *const phase_name[TC_DIAG_N_PHASES] = {"initial_hold", "ramp", "final_hold"};

static int group_of(const struct ctx *x, int c)
{
	const struct tc_channel_cfg *cc = &x->cfg.ch[c];

	if (cc->kind != TC_CH_STRAIN)
		return G_TEMPERATURE;
	if (strcmp(cc->specimen, "composite") == 0)
		return G_COMPOSITE;
	if (strcmp(cc->specimen, "reference") == 0)
		return G_REFERENCE;
	return G_FREE;
}

/* Sums of squares per cell (phase × specimen) of the weighted residual before a candidate (r0),
 * after it (r1) and of its change (r0 − r1), with the samples counted. */
struct cells {
	double before[TC_DIAG_N_PHASES][G_N], after[TC_DIAG_N_PHASES][G_N];
	double change[TC_DIAG_N_PHASES][G_N];
	double dot[TC_DIAG_N_PHASES][G_N]; /* residual before · change */
	size_t n[TC_DIAG_N_PHASES][G_N];
};

static void cell_sums(const struct ctx *x, const double *r0, const double *r1, struct cells *s)
{
	size_t k = 0;

	memset(s, 0, sizeof(*s));
	for (int c = 0; c < x->nch; c++) {
		if (!x->use[c])
			continue;
		int g = group_of(x, c);
		for (size_t i = 0; i < x->n; i++, k++) {
			int ph = x->phase[i];
			double a = r0[k], b = r1[k];

			if (ph < 0 || ph >= TC_DIAG_N_PHASES)
				continue;
			s->before[ph][g] += a * a;
			s->after[ph][g] += b * b;
			s->change[ph][g] += (a - b) * (a - b);
			s->dot[ph][g] += a * (a - b);
			s->n[ph][g]++;
		}
	}
}

static double cell_rms(const double v[TC_DIAG_N_PHASES][G_N], const size_t n[TC_DIAG_N_PHASES][G_N],
		       int ph, int g)
{
	return n[ph][g] ? sqrt(v[ph][g] / (double)n[ph][g]) : 0;
}

static struct tc_diag_check *add_check(struct tc_diag_candidate *cd, const char *rule,
				       const char *where)
{
	struct tc_diag_check *ck;

	if (cd->nchecks >= TC_DIAG_MAX_CHECKS)
		return NULL;
	ck = &cd->check[cd->nchecks++];
	memset(ck, 0, sizeof(*ck));
	tc_strlcpy(ck->rule, rule, sizeof(ck->rule));
	tc_strlcpy(ck->where, where, sizeof(ck->where));
	return ck;
}

/* Rule 1, shows_where_it_acts: in every cell where the candidate changes the channels by at
 * least TC_DIAG_CHECK_SIGMA σ (RMS), the residual there goes its way: the cosine between its
 * change and the residual is at least TC_DIAG_CHECK_ALIGNED (scaled at its best in that cell,
 * the change would take at least a quarter of the residual's sum of squares there). Where the
 * data show only noise the cosine is near 0 and the check fails; where the candidate is right
 * in shape but not in size (another form of the same physics) it passes. */
static void check_cells(const struct cells *s, struct tc_diag_candidate *cd)
{
	for (int ph = 0; ph < TC_DIAG_N_PHASES; ph++)
		for (int g = 0; g < G_N; g++) {
			double pred = cell_rms(s->change, s->n, ph, g);
			char where[40];
			struct tc_diag_check *ck;

			if (!s->n[ph][g] || pred < TC_DIAG_CHECK_SIGMA)
				continue;
			snprintf(where, sizeof(where), "%s/%s", phase_name[ph], group_name[g]);
			if (!(ck = add_check(cd, "shows_where_it_acts", where)))
				return;
			ck->predicted = pred;
			ck->residual = cell_rms(s->before, s->n, ph, g);
			ck->explained = s->before[ph][g] > 0 ? 1 - s->after[ph][g] / s->before[ph][g]
							     : -INFINITY;
			ck->aligned = s->before[ph][g] > 0 && s->change[ph][g] > 0
					      ? s->dot[ph][g] / sqrt(s->before[ph][g] * s->change[ph][g])
					      : 0;
			ck->passed = ck->aligned >= TC_DIAG_CHECK_ALIGNED;
		}
}

/* Rule 2, not_composite_only: an instrument effect on the strain gauges (it changes only what
 * they report) is not named for a strain residual confined to the composite after the cooling
 * starts: at the noise on the free and reference beams in every phase and on the composite
 * before the cooling, above it on the composite afterwards. That is interface, base or
 * restraint physics: a gauge's fault shows wherever the gauge is, from the start. */
#define QUIET_SIGMA 1.5
#define LOUD_SIGMA 3.0

static void check_composite_only(const struct tc_effect_ops *o, const struct cells *s,
				 struct tc_diag_candidate *cd)
{
	double strain_change = 0, later_ss = 0, quiet = 0;
	size_t n_strain = 0, later_n = 0;
	struct tc_diag_check *ck;

	if (!measured_only(o))
		return;
	for (int ph = 0; ph < TC_DIAG_N_PHASES; ph++)
		for (int g = 0; g < G_TEMPERATURE; g++) {
			strain_change += s->change[ph][g];
			n_strain += s->n[ph][g];
		}
	if (!n_strain || sqrt(strain_change / (double)n_strain) < 0.5)
		return; /* it does not act on the strains */
	for (int ph = 0; ph < TC_DIAG_N_PHASES; ph++) {
		quiet = fmax(quiet, cell_rms(s->before, s->n, ph, G_FREE));
		quiet = fmax(quiet, cell_rms(s->before, s->n, ph, G_REFERENCE));
		if (ph > 0) {
			later_ss += s->before[ph][G_COMPOSITE];
			later_n += s->n[ph][G_COMPOSITE];
		}
	}
	quiet = fmax(quiet, cell_rms(s->before, s->n, 0, G_COMPOSITE));
	if (!(ck = add_check(cd, "not_composite_only", "strain")))
		return;
	ck->predicted = sqrt(strain_change / (double)n_strain);
	ck->residual = later_n ? sqrt(later_ss / (double)later_n) : 0;
	ck->explained = NAN;
	ck->aligned = NAN;
	ck->passed = !(quiet < QUIET_SIGMA && ck->residual > LOUD_SIGMA);
}

/* The candidate's checks from the weighted residual before it (r0) and with it (r1). */
static void plausibility(const struct ctx *x, const struct tc_effect_ops *o, const double *r0,
			 const double *r1, struct tc_diag_candidate *cd)
{
	struct cells s;

	cd->nchecks = 0;
	cell_sums(x, r0, r1, &s);
	check_cells(&s, cd);
	check_composite_only(o, &s, cd);
	cd->plausible = 1;
	for (int k = 0; k < cd->nchecks; k++)
		if (!cd->check[k].passed)
			cd->plausible = 0;
}


/*
 * Finite-difference columns d(prediction)/dp of the parameters (eff_of[j], par_of[j]) of trial
 * tr, on the sensitivity model: J (m × q), column j = (r(p) − r(p + h_j e_j)) / h_j with h_j 2 %
 * of the parameter's range, and norm2[j] = |column|² h_j² (the change it makes). `enabled`: the
 * trial's effects are the twin's own (a calibration) and stay enabled.
 */
static int fd_columns(struct ctx *x, const struct trial *tr, const int *eff_of,
		      const int *par_of, int q, int enabled, double *J, double *norm2)
{
	size_t m = nres(x);
	struct trial t = *tr;
	double *pred = malloc((size_t)x->nch * x->n * sizeof(double));
	double *r0 = malloc(m * sizeof(double)), *y = malloc(m * sizeof(double));
	int rc = 0;

	x->sens = 1;
	if (!pred || !r0 || !y) {
		rc = -ENOMEM;
		goto out;
	}
	rc = enabled ? set_trial(x, &t, 1) : 0;
	if (rc >= 0)
		rc = enabled ? run_twin(x, pred) : predict_trial(x, &t, pred);
	if (rc < 0)
		goto out;
	residual(x, pred, r0);
	for (int j = 0; j < q; j++) {
		int e = eff_of[j], k = par_of[j];
		const struct tc_effect_param *pp = &t.ops[e]->param[k];
		double h = FD_STEP * (pp->hi - pp->lo), save = t.p[e][k];
		double *col = J + (size_t)j * m;

		if (save + h > pp->hi)
			h = -h;
		t.p[e][k] = save + h;
		rc = enabled ? set_trial(x, &t, 1) : 0;
		if (rc >= 0)
			rc = enabled ? run_twin(x, pred) : predict_trial(x, &t, pred);
		t.p[e][k] = save;
		if (rc < 0)
			goto out;
		residual(x, pred, y);
		norm2[j] = 0;
		for (size_t i = 0; i < m; i++) {
			col[i] = (r0[i] - y[i]) / h;
			norm2[j] += col[i] * col[i] * h * h;
		}
	}
	if (enabled)
		rc = set_trial(x, &t, 1); /* the sensitivity model back at the trial's point */
out:
	x->sens = 0;
	free(pred);
	free(r0);
	free(y);
	return rc;
}

/* RMSE of the strain channels (µε, unweighted) and of the temperatures (°C). */
static void rmse_of(const struct ctx *x, const double *pred, double *ue, double *C)
{
	double ss = 0, sT = 0;
	size_t ms = 0, mT = 0;

	for (int c = 0; c < x->nch; c++) {
		if (!x->use[c])
			continue;
		int strain = x->cfg.ch[c].kind == TC_CH_STRAIN;
		for (size_t i = 0; i < x->n; i++) {
			double e = x->meas[(size_t)c * x->n + i] - pred[(size_t)c * x->n + i];
			if (!isfinite(e))
				continue;
			if (strain)
				ss += e * e, ms++;
			else
				sT += e * e, mT++;
		}
	}
	*ue = ms ? sqrt(ss / (double)ms) : NAN;
	*C = mT ? sqrt(sT / (double)mT) : NAN;
}

/* ---- nonlinear fits (GSL trust region) --------------------------------------------------- */

/* A fit: which effects' which parameters, in [0, 1] scaled units. */
struct fit {
	struct ctx *x;
	struct trial tr;
	int q;
	int eff_of[TC_DIAG_MAX_Q], par_of[TC_DIAG_MAX_Q];
	int calibrate; /* fitting the baseline: the effects stay enabled */
	double gain;   /* converged when an iteration takes off less than this share of SSR */
	double *pred;
	int error;
};

static double unscale(const struct tc_effect_param *pp, double u)
{
	if (u < 0)
		u = 0;
	if (u > 1)
		u = 1;
	return pp->lo + u * (pp->hi - pp->lo);
}

static double scale(const struct tc_effect_param *pp, double v)
{
	return pp->hi > pp->lo ? (v - pp->lo) / (pp->hi - pp->lo) : 0;
}

static void fit_apply(struct fit *f, const double *u)
{
	for (int j = 0; j < f->q; j++) {
		int e = f->eff_of[j], k = f->par_of[j];
		f->tr.p[e][k] = unscale(&f->tr.ops[e]->param[k], u[j]);
	}
}

/* The weighted residual at scaled parameters u (into r); its sum of squares, NaN on error. */
static double fit_eval(struct fit *f, const double *u, double *r)
{
	struct ctx *x = f->x;
	int rc;

	fit_apply(f, u);
	if (f->calibrate) {
		rc = set_trial(x, &f->tr, 1);
		if (rc >= 0)
			rc = run_twin(x, f->pred);
	} else {
		rc = predict_trial(x, &f->tr, f->pred);
	}
	if (rc < 0) {
		f->error = rc;
		return NAN;
	}
	residual(x, f->pred, r);
	return ssq(r, nres(x));
}

/* Solves (A + λ diag A) dx = −g for the q × q normal matrix A (Cholesky; GSL). */
static int lm_step(const double *A, const double *g, int q, double lambda, double *dx)
{
	gsl_matrix *M = gsl_matrix_alloc((size_t)q, (size_t)q);
	gsl_vector *b = gsl_vector_alloc((size_t)q), *xv = gsl_vector_alloc((size_t)q);
	double dmax = 0;
	int rc = -ENOMEM;

	if (M && b && xv) {
		for (int i = 0; i < q; i++)
			dmax = fmax(dmax, A[i * q + i]);
		for (int i = 0; i < q; i++) {
			for (int j = 0; j < q; j++)
				gsl_matrix_set(M, (size_t)i, (size_t)j, A[i * q + j]);
			*gsl_matrix_ptr(M, (size_t)i, (size_t)i) +=
				lambda * fmax(A[i * q + i], 1e-9 * dmax + 1e-300);
			gsl_vector_set(b, (size_t)i, -g[i]);
		}
		gsl_set_error_handler_off();
		rc = gsl_linalg_cholesky_decomp1(M) || gsl_linalg_cholesky_solve(M, b, xv) ? -EDOM : 0;
		for (int i = 0; i < q && rc == 0; i++)
			dx[i] = gsl_vector_get(xv, (size_t)i);
	}
	gsl_matrix_free(M);
	gsl_vector_free(b);
	gsl_vector_free(xv);
	return rc;
}

/*
 * Fits f's parameters from their current values by Levenberg–Marquardt in the scaled [0, 1]
 * units of each parameter's bounds (steps clamped to them), with a finite-difference Jacobian
 * of 2 % of the range: the twin's response is smooth on that scale, while a relative step of a
 * fraction of a percent meets its solver tolerances (GSL's nlinear driver, with its own small
 * difference steps, stalled in the valley that g and τ of relaxation make). The linear algebra
 * is GSL's. Returns the final weighted SSR.
 */
static double run_fit(struct fit *f, int maxiter)
{
	struct ctx *x = f->x;
	size_t m = nres(x);
	int q = f->q;
	double u[TC_DIAG_MAX_Q] = {0}, un[TC_DIAG_MAX_Q] = {0}, dx[TC_DIAG_MAX_Q] = {0};
	double A[TC_DIAG_MAX_Q * TC_DIAG_MAX_Q], g[TC_DIAG_MAX_Q], h[TC_DIAG_MAX_Q];
	double *r = malloc(m * sizeof(double)), *rn = malloc(m * sizeof(double));
	double *J = malloc(m * (size_t)q * sizeof(double)), ssr = NAN, lambda = 1e-3;

	f->pred = malloc((size_t)x->nch * x->n * sizeof(double));
	if (!r || !rn || !J || !f->pred) {
		f->error = -ENOMEM;
		goto out;
	}
	for (int j = 0; j < q; j++)
		u[j] = scale(&f->tr.ops[f->eff_of[j]]->param[f->par_of[j]],
			     f->tr.p[f->eff_of[j]][f->par_of[j]]);
	ssr = fit_eval(f, u, r);
	for (int it = 0; it < maxiter && isfinite(ssr); it++) {
		int accepted = 0;

		/* d(residual)/du on the sensitivity model (FD_STEP of the range is 0.02 of u) */
		fit_apply(f, u);
		if (fd_columns(x, &f->tr, f->eff_of, f->par_of, q, f->calibrate, J, h) < 0) {
			f->error = -EIO;
			goto out;
		}
		for (int j = 0; j < q; j++) {
			const struct tc_effect_param *pp = &f->tr.ops[f->eff_of[j]]->param[f->par_of[j]];
			double span = pp->hi - pp->lo;

			/* fd_columns: d(prediction)/dp; here d(residual)/du = −that × span */
			for (size_t i = 0; i < m; i++)
				J[(size_t)j * m + i] *= -span;
			h[j] = sqrt(h[j]) / (sqrt(ssq(J + (size_t)j * m, m)) + 1e-300);
		}
		for (int a = 0; a < q; a++) {
			g[a] = 0;
			for (size_t i = 0; i < m; i++)
				g[a] += J[(size_t)a * m + i] * r[i];
			for (int b = 0; b <= a; b++) {
				double s = 0;
				for (size_t i = 0; i < m; i++)
					s += J[(size_t)a * m + i] * J[(size_t)b * m + i];
				A[a * q + b] = A[b * q + a] = s;
			}
		}
		/* a parameter the prediction does not feel stays where it is (a drift rate of a
		 * channel that is no strain gauge) */
		for (int a = 0; a < q; a++) {
			if (A[a * q + a] * h[a] * h[a] > 1e-9 * (ssr + 1e-30))
				continue;
			for (int b = 0; b < q; b++)
				A[a * q + b] = A[b * q + a] = 0;
			A[a * q + a] = 1;
			g[a] = 0;
		}
		for (int tries = 0; tries < 8 && !accepted; tries++, lambda *= 10) {
			double moved = 0, s1;

			if (lm_step(A, g, q, lambda, dx) < 0)
				continue;
			for (int j = 0; j < q; j++) {
				un[j] = fmin(1, fmax(0, u[j] + dx[j]));
				moved = fmax(moved, fabs(un[j] - u[j]));
			}
			if (moved < 1e-5)
				break;
			s1 = fit_eval(f, un, rn);
			if (!isfinite(s1))
				goto out;
			if (s1 < ssr) {
				double gain = (ssr - s1) / ssr;

				memcpy(u, un, sizeof(double) * (size_t)q);
				memcpy(r, rn, m * sizeof(double));
				ssr = s1;
				accepted = 1;
				lambda = fmax(lambda / 100, 1e-7);
				if (gain < (f->gain > 0 ? f->gain : 1e-3))
					it = maxiter; /* converged */
			}
		}
		if (!accepted)
			break;
	}
	fit_apply(f, u);
out:
	free(r);
	free(rn);
	free(J);
	free(f->pred);
	f->pred = NULL;
	return f->error < 0 ? NAN : ssr;
}

/* The parameters a fit of effect o takes: the first nfit (0: all), at most TC_DIAG_MAX_Q; the
 * callers drop those the prediction does not feel. */
static int fit_params(const struct tc_effect_ops *o, int *out)
{
	int n = 0, nfit = o->nfit > 0 ? o->nfit : o->nparam;

	for (int k = 0; k < nfit && n < TC_DIAG_MAX_Q; k++)
		out[n++] = k;
	return n;
}

/* ---- the steps ------------------------------------------------------------------------------ */

static int noise_and_faults(struct ctx *x, struct tc_diagnosis *d)
{
	struct tc_diag_problem *p = &d->prob;

	for (int c = 0; c < x->nch; c++)
		x->use[c] = isfinite(x->base[(size_t)c * x->n + x->n / 2]);
	/* the problem the localisation works on: every channel the twin predicts */
	memset(p, 0, sizeof(*p));
	p->n = x->n;
	p->t = x->t;
	p->t_cool = tc_program_phase_end(&x->cfg.program, TC_PHASE_INITIAL_HOLD);
	p->T_start = x->cfg.program.initial_C;
	for (int c = 0; c < x->nch; c++) {
		const struct tc_channel_cfg *cc = &x->cfg.ch[c];
		struct tc_diag_channel *ch;

		if (!x->use[c])
			continue;
		ch = &p->ch[p->nch++];
		tc_strlcpy(ch->name, cc->name, sizeof(ch->name));
		ch->is_strain = cc->kind == TC_CH_STRAIN;
		tc_strlcpy(ch->specimen, cc->specimen, sizeof(ch->specimen));
		ch->depth_frac = cc->depth_frac;
		ch->meas = x->meas + (size_t)c * x->n;
		ch->pred = x->base + (size_t)c * x->n;
		ch->resid = malloc(x->n * sizeof(double));
		if (!ch->resid)
			return -ENOMEM;
		ch->T = x->meas + (size_t)(cc->kind == TC_CH_STRAIN ? cc->partner_idx : c) * x->n;
	}
	return 0;
}

static int phases(struct ctx *x, struct tc_diagnosis *d)
{
	int *ph = malloc(x->n * sizeof(int));

	if (!ph)
		return -ENOMEM;
	/* from the recorded phase events, else the program's clock */
	double t_ramp = NAN, t_final = NAN, t_done = NAN;
	for (size_t e = 0; e < x->s->ne; e++) {
		const struct tc_session_event *ev = &x->s->events[e];
		if (strcmp(ev->kind, "phase") != 0)
			continue;
		if (strcmp(ev->text, "ramp") == 0)
			t_ramp = ev->t;
		else if (strcmp(ev->text, "final_hold") == 0)
			t_final = ev->t;
		else if (strcmp(ev->text, "done") == 0)
			t_done = ev->t;
	}
	if (!isfinite(t_ramp))
		t_ramp = tc_program_phase_end(&x->cfg.program, TC_PHASE_INITIAL_HOLD);
	if (!isfinite(t_final))
		t_final = tc_program_phase_end(&x->cfg.program, TC_PHASE_RAMP);
	if (!isfinite(t_done))
		t_done = tc_program_phase_end(&x->cfg.program, TC_PHASE_FINAL_HOLD);
	for (size_t i = 0; i < x->n; i++)
		ph[i] = x->t[i] < t_ramp ? 0 : x->t[i] < t_final ? 1 : x->t[i] < t_done ? 2 : 3;
	d->prob.phase = ph;
	x->phase = ph;
	d->prob.t_cool = t_ramp;
	return 0;
}

static void weights(struct ctx *x, struct tc_diagnosis *d)
{
	double s_ue = 0;
	int n_ue = 0;

	tc_diag_residuals(&d->prob);
	tc_diag_sensor_faults(&d->prob);
	for (int k = 0, c = 0; c < x->nch; c++) {
		if (!x->use[c])
			continue;
		struct tc_diag_channel *ch = &d->prob.ch[k++];
		double sig = ch->sigma;

		if (!(sig > 0))
			sig = ch->is_strain ? 0.5 : 0.05;
		/* a floor: the instrument's resolution, so an ideal channel does not dominate */
		sig = fmax(sig, ch->is_strain ? 0.05 : 0.005);
		x->w[c] = 1.0 / sig;
		if (ch->fault)
			x->use[c] = 0; /* a broken sensor is not fitted */
		else if (ch->is_strain)
			s_ue += sig * sig, n_ue++;
	}
	d->noise_ue = n_ue ? sqrt(s_ue / n_ue) : NAN;
}

/* Pooled AR(1) of the weighted residuals (per channel, averaged). */
static void autocorrelation(struct ctx *x, struct tc_diagnosis *d)
{
	double sum = 0;
	int k = 0;
	double *e = malloc(x->n * sizeof(double));

	if (!e)
		return;
	for (int c = 0; c < x->nch; c++) {
		if (!x->use[c])
			continue;
		for (size_t i = 0; i < x->n; i++)
			e[i] = (x->meas[(size_t)c * x->n + i] - x->base[(size_t)c * x->n + i]) * x->w[c];
		sum += tc_diag_ar1(e, x->n);
		k++;
	}
	free(e);
	x->rho = k ? sum / k : 0;
	d->rho = x->rho;
	d->n_eff = tc_diag_n_eff(nres(x), x->rho);
}

/* Fits the parameters of the effects given with --effects to the session. */
static int calibrate(struct ctx *x, struct tc_diagnosis *d)
{
	/* the calibration is what the user gets: converged further than a candidate's refit */
	struct fit f = {.x = x, .calibrate = 1, .gain = 1e-6};
	int rc;

	if (x->ncal == 0)
		return 0;
	for (int e = 0; e < x->ncal && e <= TC_DIAG_MAX_MISSING; e++) {
		int pidx[TC_DIAG_MAX_Q], q = fit_params(x->cal[e], pidx);

		f.tr.ops[f.tr.n] = x->cal[e];
		memcpy(f.tr.p[f.tr.n], x->cal_p[e], sizeof(x->cal_p[e]));
		for (int j = 0; j < q && f.q < TC_DIAG_MAX_Q; j++) {
			f.eff_of[f.q] = f.tr.n;
			f.par_of[f.q] = pidx[j];
			f.q++;
		}
		f.tr.n++;
	}
	logf_(x, "calibrating %d parameters of %s", f.q, d->calibrated);
	if (!isfinite(run_fit(&f, 30)))
		return f.error < 0 ? f.error : tc_err(-EIO, "the calibration did not converge");
	for (int e = 0; e < f.tr.n; e++) {
		memcpy(x->cal_p[e], f.tr.p[e], sizeof(f.tr.p[e]));
		memcpy(d->cal_p[e], f.tr.p[e], sizeof(f.tr.p[e]));
	}
	if (set_trial(x, &f.tr, 1) < 0)
		return -EINVAL;
	if (x->tw_s) {
		x->sens = 1;
		rc = set_trial(x, &f.tr, 1);
		x->sens = 0;
		if (rc < 0)
			return rc;
	}
	return run_twin(x, x->base);
}

/* The sensitivity model's own baseline (what measured-only trials start from there). */
static int sensitivity_baseline(struct ctx *x)
{
	int rc;

	if (!x->tw_s)
		return 0;
	x->sens = 1;
	rc = run_twin(x, x->base_s);
	x->sens = 0;
	return rc;
}

/* Direction cosine of two weighted prediction differences. */
static double cosine(const double *a, const double *b, size_t m)
{
	double ab = 0, aa = 0, bb = 0;

	for (size_t i = 0; i < m; i++)
		ab += a[i] * b[i], aa += a[i] * a[i], bb += b[i] * b[i];
	return aa > 0 && bb > 0 ? ab / sqrt(aa * bb) : 0;
}

/* A candidate's screening on top of the effects of `base` (none at first, the accepted ones
 * later): its effect at the defaults, one step per parameter, the linearised least-squares step
 * from there, and the prediction at that step evaluated for real, so that a poor linearisation
 * cannot claim what the twin does not do. r0: the residual with base alone. shape (m) gets what
 * the effect at its defaults takes off r0. */
static int screen(struct ctx *x, const struct trial *base, struct tc_diag_candidate *cd,
		  const struct tc_effect_ops *o, const double *r0, double *shape)
{
	size_t m = nres(x);
	struct trial tr = *base;
	int me = tr.n++;
	double *pred = malloc((size_t)x->nch * x->n * sizeof(double));
	double *rd = malloc(m * sizeof(double)), *J = NULL, *y = malloc(m * sizeof(double));
	double *y_best = malloc(m * sizeof(double));
	double beta[TC_DIAG_MAX_Q], ssr0 = ssq(r0, m), ssr1, ssr_def, ssr_lin;
	int q, pidx[TC_DIAG_MAX_Q], rc = 0, kept = 0;

	tr.ops[me] = o;
	if (!pred || !rd || !y || !y_best) {
		rc = -ENOMEM;
		goto out;
	}
	for (int k = 0; k < o->nparam; k++)
		tr.p[me][k] = o->param[k].def;
	rc = predict_trial(x, &tr, pred);
	if (rc < 0)
		goto out;
	residual(x, pred, rd);
	ssr_def = ssq(rd, m);
	memcpy(y_best, rd, m * sizeof(double));
	for (size_t i = 0; i < m; i++)
		shape[i] = r0[i] - rd[i]; /* what the effect at its defaults takes off the residual */
	q = fit_params(o, pidx);
	J = malloc(m * (size_t)(q ? q : 1) * sizeof(double));
	if (!J) {
		rc = -ENOMEM;
		goto out;
	}
	{
		int eff_of[TC_DIAG_MAX_Q];
		double norm2[TC_DIAG_MAX_Q];

		for (int j = 0; j < q; j++)
			eff_of[j] = me;
		if ((rc = fd_columns(x, &tr, eff_of, pidx, q, 0, J, norm2)) < 0)
			goto out;
		/* a parameter the prediction does not feel (a drift rate of a channel that is not
		 * a strain gauge, a freezing point when nothing freezes) is not fitted */
		for (int j = 0; j < q; j++) {
			if (!(norm2[j] > 1e-9 * (ssr0 + 1e-30)))
				continue;
			if (kept != j)
				memcpy(J + (size_t)kept * m, J + (size_t)j * m, m * sizeof(double));
			cd->pidx[kept++] = pidx[j];
		}
	}
	cd->q = kept;
	memcpy(cd->p, tr.p[me], sizeof(double) * (size_t)o->nparam);
	/* from the defaults, the step δ that best removes what remains: rd ≈ J δ, evaluated for
	 * real. Where the effect is far from linear over the step (a bond that lets go), the
	 * whole step can miss what its linearisation promised while a fraction of it finds it:
	 * the step is halved (up to SCREEN_HALVINGS times) until the twin gives at least a
	 * quarter of the decrease the linearisation promised for that fraction. */
	ssr_lin = kept ? tc_diag_lsq(rd, m, J, kept, beta) : NAN;
	if (isfinite(ssr_lin)) {
		double best = ssr_def, frac = 1, p_best[TC_EFFECT_MAX_PARAMS];
		/* a linearisation that promises under a tenth of the residual is not chased */
		int halvings = ssr_def - ssr_lin >= ACCEPT_EXPLAINED * ssr0 ? SCREEN_HALVINGS : 0;

		memcpy(p_best, cd->p, sizeof(double) * (size_t)o->nparam);
		for (int h = 0; h <= halvings; h++, frac /= 2) {
			/* the linearised SSR is quadratic along the step: at a fraction f of it the
			 * decrease is (2f − f²) of the whole one */
			double promised = (2 * frac - frac * frac) * (ssr_def - ssr_lin), ssr_est;

			for (int j = 0; j < kept; j++) {
				const struct tc_effect_param *pp = &o->param[cd->pidx[j]];
				double v = cd->p[cd->pidx[j]] + frac * beta[j];
				tr.p[me][cd->pidx[j]] = v < pp->lo ? pp->lo : v > pp->hi ? pp->hi : v;
			}
			rc = predict_trial(x, &tr, pred);
			if (rc < 0)
				goto out;
			residual(x, pred, y);
			ssr_est = ssq(y, m);
			if (ssr_est < best) {
				best = ssr_est;
				memcpy(p_best, tr.p[me], sizeof(double) * (size_t)o->nparam);
				memcpy(y_best, y, m * sizeof(double));
			}
			if (ssr_def - ssr_est >= 0.25 * promised)
				break; /* enough of what was promised */
		}
		memcpy(cd->p, p_best, sizeof(double) * (size_t)o->nparam);
		ssr1 = best;
	} else {
		ssr1 = ssr_def;
	}
	/* and the effect off is always possible */
	if (ssr1 > ssr0) {
		ssr1 = ssr0;
		memcpy(y_best, r0, m * sizeof(double));
	}
	cd->explained = ssr0 > 0 ? 1 - ssr1 / ssr0 : 0;
	plausibility(x, o, r0, y_best, cd);
out:
	free(pred);
	free(rd);
	free(y);
	free(y_best);
	free(J);
	return rc;
}

static int cmp_candidate(const void *a, const void *b)
{
	const struct tc_diag_candidate *x = a, *y = b;
	double kx = x->refitted ? x->delta_bic : 1e300, ky = y->refitted ? y->delta_bic : 1e300;

	/* the plausible first; of those refitted, the ones inside their bounds (a fit at a bound
	 * is a form that does not reach the data), then by evidence */
	if (x->plausible != y->plausible)
		return x->plausible ? -1 : 1;
	if (x->refitted != y->refitted)
		return x->refitted ? -1 : 1;
	if (x->refitted && x->at_bound != y->at_bound)
		return x->at_bound ? 1 : -1;
	if (x->refitted != y->refitted)
		return x->refitted ? -1 : 1;
	if (x->refitted)
		return kx < ky ? -1 : kx > ky;
	return x->explained < y->explained ? 1 : x->explained > y->explained ? -1 : 0;
}

/* A full fit of one or more candidates together; returns the weighted SSR. */
static double refit(struct ctx *x, struct tc_diag_candidate *const *cs, int nc, int maxiter)
{
	struct fit f = {.x = x};

	for (int e = 0; e < nc; e++) {
		const struct tc_effect_ops *o = tc_effect_find(cs[e]->effect);
		f.tr.ops[e] = o;
		memcpy(f.tr.p[e], cs[e]->p, sizeof(double) * (size_t)o->nparam);
		for (int j = 0; j < cs[e]->q && f.q < TC_DIAG_MAX_Q; j++) {
			f.eff_of[f.q] = e;
			f.par_of[f.q] = cs[e]->pidx[j];
			f.q++;
		}
	}
	f.tr.n = nc;
	if (f.q == 0)
		return NAN;
	double ssr = run_fit(&f, maxiter);
	for (int e = 0; e < nc; e++)
		memcpy(cs[e]->p, f.tr.p[e], sizeof(double) * (size_t)f.tr.ops[e]->nparam);
	return ssr;
}

/* The evidence for a fitted trial: ΔBIC against ssr0, with n_eff from the AR(1) of what the
 * fit leaves (white noise if the trial explains the misfit: n_eff ≈ n; a smooth leftover: few
 * independent samples, weak evidence). Also the strain RMSE with the trial. */
static double evidence(struct ctx *x, const struct trial *tr, double ssr0, double ssr1, int q,
		       double *rmse_ue, double *n_eff, double *r_fit)
{
	size_t m = nres(x);
	double *pred = malloc((size_t)x->nch * x->n * sizeof(double)), *r = malloc(m * sizeof(double));
	double dbic = NAN, dummy;

	if (pred && r && predict_trial(x, tr, pred) >= 0) {
		residual(x, pred, r);
		*n_eff = tc_diag_n_eff(m, pooled_ar1(x, r));
		dbic = tc_diag_delta_bic(ssr0, ssr1, q, *n_eff);
		rmse_of(x, pred, rmse_ue, &dummy);
		if (r_fit)
			memcpy(r_fit, r, m * sizeof(double));
	}
	free(pred);
	free(r);
	return dbic;
}

static int at_bound(const struct tc_diag_candidate *c)
{
	const struct tc_effect_ops *o = tc_effect_find(c->effect);

	for (int j = 0; j < c->q; j++) {
		const struct tc_effect_param *pp = &o->param[c->pidx[j]];
		double v = c->p[c->pidx[j]], eps = 1e-3 * (pp->hi - pp->lo);
		if (v <= pp->lo + eps || v >= pp->hi - eps)
			return 1;
	}
	return 0;
}

static int candidates(struct ctx *x, struct tc_diagnosis *d)
{
	size_t m = nres(x);
	double *r0 = malloc(m * sizeof(double)), ssr0, *r_fit = malloc(m * sizeof(double));
	double **shape = calloc(TC_DIAG_MAX_CAND, sizeof(double *));
	int rc = 0, n = 0;

	if (!r0 || !shape || !r_fit) {
		free(r0);
		free(r_fit);
		free(shape);
		return -ENOMEM;
	}
	residual(x, x->base, r0);
	ssr0 = ssq(r0, m);
	for (int i = 0; i < tc_effect_count() && n < TC_DIAG_MAX_CAND; i++) {
		const struct tc_effect_ops *o = tc_effect_at(i);
		struct tc_diag_candidate *cd = &d->cand[n];

		if (tc_twin_get_effect(x->tw, o->name, NULL) == 1)
			continue; /* enabled already */
		memset(cd, 0, sizeof(*cd));
		tc_strlcpy(cd->effect, o->name, sizeof(cd->effect));
		cd->delta_bic = cd->rmse_ue = NAN;
		shape[n] = malloc(m * sizeof(double));
		if (!shape[n]) {
			rc = -ENOMEM;
			break;
		}
		rc = screen(x, &(struct trial){0}, cd, o, r0, shape[n]);
		if (rc < 0)
			break;
		logf_(x, "screened %-20s explains %5.1f %%", o->name, 100 * cd->explained);
		n++;
	}
	d->ncand = n;
	/* confounded: another candidate's effect on the channels nearly parallel to this one's */
	for (int a = 0; a < n && rc >= 0; a++) {
		size_t len = 0;
		for (int b = 0; b < n; b++) {
			char other[sizeof(d->cand[b].effect)];

			if (a == b || fabs(cosine(shape[a], shape[b], m)) < CONFOUND_COS)
				continue;
			memcpy(other, d->cand[b].effect, sizeof(other));
			len += (size_t)snprintf(d->cand[a].confounded_with + len,
						sizeof(d->cand[a].confounded_with) - len, "%s%s",
						len ? ", " : "", other);
			if (len >= sizeof(d->cand[a].confounded_with))
				break;
		}
	}
	/* refit the best few */
	if (rc >= 0) {
		int order[TC_DIAG_MAX_CAND];
		for (int i = 0; i < n; i++)
			order[i] = i;
		for (int i = 0; i < n; i++)
			for (int j = i + 1; j < n; j++)
				if (d->cand[order[j]].explained > d->cand[order[i]].explained) {
					int t = order[i];
					order[i] = order[j];
					order[j] = t;
				}
		/* the best few by what they explain of those plausible at the screen's step (one
		 * that fails a check there is not named: its refit would be wasted); the checks are
		 * made again at the fit, and they decide */
		int nref = x->o->refit > 0 ? x->o->refit : 3;
		for (int k = 0, done = 0; k < n && done < nref; k++) {
			struct tc_diag_candidate *cd = &d->cand[order[k]];
			double ssr1, neff = NAN;

			if (cd->explained < REFIT_MIN || cd->q == 0 || !cd->plausible)
				continue;
			done++;
			ssr1 = refit(x, &cd, 1, 10);
			if (isfinite(ssr1)) {
				struct trial tr = {.n = 1, .ops = {tc_effect_find(cd->effect)}};
				if (ssr1 > ssr0)
					ssr1 = ssr0;
				cd->refitted = 1;
				cd->explained = ssr0 > 0 ? 1 - ssr1 / ssr0 : 0;
				cd->at_bound = at_bound(cd);
				memcpy(tr.p[0], cd->p, sizeof(tr.p[0]));
				cd->delta_bic = evidence(x, &tr, ssr0, ssr1, cd->q, &cd->rmse_ue, &neff,
							 r_fit);
				if (isfinite(cd->delta_bic))
					plausibility(x, tr.ops[0], r0, r_fit, cd);
				logf_(x, "refitted %-20s explains %5.1f %%, ΔBIC %.1f (n_eff %.0f)%s",
				      cd->effect, 100 * cd->explained, cd->delta_bic, neff,
				      cd->plausible ? "" : ", fails a plausibility check");
			}
		}
	}
	for (int i = 0; i < n; i++)
		free(shape[i]);
	free(shape);
	free(r0);
	free(r_fit);
	if (rc >= 0)
		qsort(d->cand, (size_t)n, sizeof(d->cand[0]), cmp_candidate);
	return rc;
}

static int acceptable(const struct tc_diag_candidate *c)
{
	return c->refitted && c->plausible && c->delta_bic < ACCEPT_BIC &&
	       c->explained >= ACCEPT_EXPLAINED && !c->at_bound;
}

/* The columns d(prediction)/dp of the accepted effects' fitted parameters at their fit (m × k
 * into J, k returned): the freedom they keep when another effect is screened on top of them. */
static int accepted_columns(struct ctx *x, const struct tc_diagnosis *d, const struct trial *cur,
			    double *J, int *eff_of, int *par_of)
{
	double norm2[TC_DIAG_MAX_Q];
	int k = 0, rc;

	for (int e = 0; e < d->nmissing; e++) {
		const struct tc_diag_candidate *c = &d->cand[d->missing[e]];

		for (int j = 0; j < c->q && k < TC_DIAG_MAX_Q; j++) {
			eff_of[k] = e;
			par_of[k] = c->pidx[j];
			k++;
		}
	}
	rc = fd_columns(x, cur, eff_of, par_of, k, 0, J, norm2);
	return rc < 0 ? rc : k;
}

/* Screens candidate o on top of the accepted effects cur, with their parameters free to move
 * with it (a joint linearised step on [J_accepted, J_candidate], then evaluated for real): what
 * it explains of r_cur that re-adjusting the accepted ones alone cannot. cd gets the candidate's
 * parameters at the step; acc gets the accepted effects' moved parameters. */
static int screen_on_top(struct ctx *x, const struct trial *cur, const double *Ja, int ka,
			 const int *eff_of, const int *par_of, const double *r_cur,
			 struct tc_diag_candidate *cd, const struct tc_effect_ops *o, struct trial *acc)
{
	size_t m = nres(x);
	struct trial tr = *cur;
	int me = tr.n++, q, pidx[TC_DIAG_MAX_Q], kc = 0, rc = 0, ktot;
	double *J = malloc(m * (size_t)(ka + TC_DIAG_MAX_Q) * sizeof(double));
	double *pred = malloc((size_t)x->nch * x->n * sizeof(double)), *rd = malloc(m * sizeof(double));
	double *y = malloc(m * sizeof(double)), beta[2 * TC_DIAG_MAX_Q];
	double ssr_cur = ssq(r_cur, m), ssr_acc, ssr_est, ssr_lsq;

	tr.ops[me] = o;
	*acc = *cur;
	cd->explained = 0;
	if (!J || !pred || !rd || !y) {
		rc = -ENOMEM;
		goto out;
	}
	for (int k = 0; k < o->nparam; k++)
		tr.p[me][k] = o->param[k].def;
	if ((rc = predict_trial(x, &tr, pred)) < 0)
		goto out;
	residual(x, pred, rd);
	memcpy(J, Ja, m * (size_t)ka * sizeof(double));
	q = fit_params(o, pidx);
	if (ka + q > 2 * TC_DIAG_MAX_Q - 1)
		q = 2 * TC_DIAG_MAX_Q - 1 - ka;
	{
		int eff_of_c[TC_DIAG_MAX_Q];
		double norm2[TC_DIAG_MAX_Q];

		for (int j = 0; j < q; j++)
			eff_of_c[j] = me;
		if ((rc = fd_columns(x, &tr, eff_of_c, pidx, q, 0, J + (size_t)ka * m, norm2)) < 0)
			goto out;
		for (int j = 0; j < q; j++) {
			if (!(norm2[j] > 1e-9 * (ssr_cur + 1e-30)))
				continue;
			if (kc != j)
				memcpy(J + (size_t)(ka + kc) * m, J + (size_t)(ka + j) * m,
				       m * sizeof(double));
			cd->pidx[kc++] = pidx[j];
		}
	}
	cd->q = kc;
	memcpy(cd->p, tr.p[me], sizeof(double) * (size_t)o->nparam);
	if (kc == 0)
		goto out;
	/* what the accepted alone can still take off (the baseline of the comparison) */
	ssr_acc = ka ? tc_diag_lsq(r_cur, m, Ja, ka, beta) : ssr_cur;
	if (!isfinite(ssr_acc) || ssr_acc > ssr_cur)
		ssr_acc = ssr_cur;
	/* the joint step from (accepted at their fit, candidate at its defaults): rd ≈ J δ */
	ktot = ka + kc;
	ssr_lsq = tc_diag_lsq(rd, m, J, ktot, beta);
	if (!isfinite(ssr_lsq))
		goto out;
	for (int j = 0; j < ka; j++) {
		const struct tc_effect_param *pp = &tr.ops[eff_of[j]]->param[par_of[j]];
		double v = tr.p[eff_of[j]][par_of[j]] + beta[j];
		tr.p[eff_of[j]][par_of[j]] = v < pp->lo ? pp->lo : v > pp->hi ? pp->hi : v;
	}
	for (int j = 0; j < kc; j++) {
		const struct tc_effect_param *pp = &o->param[cd->pidx[j]];
		double v = tr.p[me][cd->pidx[j]] + beta[ka + j];
		tr.p[me][cd->pidx[j]] = v < pp->lo ? pp->lo : v > pp->hi ? pp->hi : v;
	}
	if ((rc = predict_trial(x, &tr, pred)) < 0)
		goto out;
	residual(x, pred, y);
	ssr_est = ssq(y, m);
	if (ssr_est < ssr_acc) {
		cd->explained = 1 - ssr_est / ssr_acc;
		memcpy(cd->p, tr.p[me], sizeof(double) * (size_t)o->nparam);
		for (int e = 0; e < cur->n; e++)
			memcpy(acc->p[e], tr.p[e], sizeof(tr.p[e]));
	}
out:
	free(J);
	free(pred);
	free(rd);
	free(y);
	return rc;
}

/* The trial of the accepted effects, at their fitted parameters. */
static void accepted_trial(const struct tc_diagnosis *d, struct trial *tr)
{
	memset(tr, 0, sizeof(*tr));
	for (int k = 0; k < d->nmissing; k++) {
		const struct tc_diag_candidate *c = &d->cand[d->missing[k]];

		tr->ops[tr->n] = tc_effect_find(c->effect);
		memcpy(tr->p[tr->n], c->p, sizeof(tr->p[0]));
		tr->n++;
	}
}

/*
 * The missing effects, by forward selection: the best acceptable candidate; then every other
 * candidate is screened again on top of those accepted (what it explains of what they leave),
 * and the best of them is refitted jointly with them and accepted on the same terms (ΔBIC
 * against the accepted set's fit, a real part of what remains, inside its bounds); until one
 * does not pay or three are found.
 */
/* One candidate screened on top of the accepted: what it takes of what they leave. */
struct on_top {
	struct tc_diag_candidate c;
	struct trial acc; /* the accepted effects' parameters moved with it */
	int i;		  /* its index in d->cand */
};

static int cmp_on_top(const void *a, const void *b)
{
	const struct on_top *x = a, *y = b;

	return x->c.explained < y->c.explained ? 1 : x->c.explained > y->c.explained ? -1 : 0;
}

#define ON_TOP_TRIES 2 /* the best few on top are refitted jointly in turn, until one is named */

/* The joint refit of the accepted and candidate t on top of them; 1 (and d updated) where t
 * pays for itself, inside its bounds, and passes the plausibility checks on what it adds.
 * *implausible is set where it failed those checks. The candidate's own checks (against the
 * baseline) stay as they were unless it is accepted: then they are those of what it adds. */
static int try_on_top(struct ctx *x, struct tc_diagnosis *d, struct on_top *t, double ssr_cur,
		      double *r_before, double *r_after, double *pred, int *implausible)
{
	struct tc_diag_candidate joint[TC_DIAG_MAX_MISSING], *jp[TC_DIAG_MAX_MISSING];
	struct tc_diag_candidate *cd = &d->cand[t->i], chk = *cd;
	int nj = d->nmissing, rc;
	double ssr2, dbic, rm, neff, expl;
	struct trial tr = {0}, without;

	for (int k = 0; k < nj; k++) {
		joint[k] = d->cand[d->missing[k]];
		memcpy(joint[k].p, t->acc.p[k], sizeof(joint[k].p));
		jp[k] = &joint[k];
	}
	joint[nj] = t->c;
	jp[nj] = &joint[nj];
	ssr2 = refit(x, jp, nj + 1, 8);
	if (!isfinite(ssr2))
		return 0;
	for (int k = 0; k <= nj; k++) {
		tr.ops[k] = tc_effect_find(joint[k].effect);
		memcpy(tr.p[k], joint[k].p, sizeof(tr.p[k]));
		tr.n++;
	}
	expl = ssr_cur > 0 ? 1 - ssr2 / ssr_cur : 0;
	dbic = evidence(x, &tr, ssr_cur, ssr2, t->c.q, &rm, &neff, r_after);
	/* what it adds: the joint fit against the same fit without it */
	without = tr;
	without.n--;
	if ((rc = predict_trial(x, &without, pred)) < 0)
		return rc;
	residual(x, pred, r_before);
	plausibility(x, tr.ops[nj], r_before, r_after, &chk);
	*implausible = !chk.plausible;
	logf_(x, "with %s added: explains %.1f %% of what remained, ΔBIC %.1f%s", t->c.effect,
	      100 * expl, dbic, chk.plausible ? "" : ", fails a plausibility check");
	if (!(dbic < ACCEPT_BIC) || expl < ACCEPT_EXPLAINED || at_bound(&joint[nj]) ||
	    !chk.plausible)
		return 0;
	cd->nchecks = chk.nchecks;
	memcpy(cd->check, chk.check, sizeof(cd->check));
	for (int k = 0; k < nj; k++)
		memcpy(d->cand[d->missing[k]].p, joint[k].p, sizeof(joint[k].p));
	memcpy(cd->p, joint[nj].p, sizeof(joint[nj].p));
	cd->accepted = 1;
	d->missing[d->nmissing++] = t->i;
	return 1;
}

/*
 * The missing effects, by forward selection: the best acceptable candidate (plausible, paying
 * for itself); then every other candidate is screened again on top of those accepted (what it
 * explains of what they leave), and the best few of them are refitted jointly with them in
 * turn, the first that is accepted on the same terms (ΔBIC against the accepted set's fit, a real
 * part of what remains, inside its bounds, plausible in what it adds) joining them; until none
 * does or three are found.
 */
static int choose_missing(struct ctx *x, struct tc_diagnosis *d)
{
	size_t m = nres(x);
	double *r = malloc(m * sizeof(double)), *r2 = malloc(m * sizeof(double));
	double *pred = malloc((size_t)x->nch * x->n * sizeof(double)), ssr_cur, dummy;
	double *Ja = malloc(m * TC_DIAG_MAX_Q * sizeof(double));
	struct on_top *ot = malloc(TC_DIAG_MAX_CAND * sizeof(*ot));
	struct trial cur;
	int rc = 0, first = -1;

	d->nmissing = 0;
	d->rmse_ue_missing = d->rmse_ue;
	if (!r || !r2 || !pred || !Ja || !ot) {
		rc = -ENOMEM;
		goto out;
	}
	for (int i = 0; i < d->ncand && first < 0; i++)
		if (acceptable(&d->cand[i]))
			first = i;
	if (first < 0)
		goto out;
	d->missing[d->nmissing++] = first;
	d->cand[first].accepted = 1;
	accepted_trial(d, &cur);
	if ((rc = predict_trial(x, &cur, pred)) < 0)
		goto out;
	residual(x, pred, r);
	ssr_cur = ssq(r, m);
	while (d->nmissing < TC_DIAG_MAX_MISSING) {
		int not = 0, ka, eff_of[TC_DIAG_MAX_Q], par_of[TC_DIAG_MAX_Q], named = 0;

		ka = accepted_columns(x, d, &cur, Ja, eff_of, par_of);
		if (ka < 0) {
			rc = ka;
			goto out;
		}
		for (int i = 0; i < d->ncand; i++) {
			struct on_top *t = &ot[not];
			const struct tc_effect_ops *o = tc_effect_find(d->cand[i].effect);

			if (d->cand[i].accepted || d->cand[i].explained < REFIT_MIN || !o)
				continue;
			memset(t, 0, sizeof(*t));
			t->i = i;
			tc_strlcpy(t->c.effect, o->name, sizeof(t->c.effect));
			rc = screen_on_top(x, &cur, Ja, ka, eff_of, par_of, r, &t->c, o, &t->acc);
			if (rc < 0)
				goto out;
			logf_(x, "on top of the accepted, %-20s explains %5.1f %% of what remains",
			      o->name, 100 * t->c.explained);
			if (t->c.q > 0)
				not++;
		}
		qsort(ot, (size_t)not, sizeof(ot[0]), cmp_on_top);
		/* the next one is tried only where the best failed a plausibility check (one that
		 * does not pay for itself leaves the next, which explains less, no better off) */
		int implausible = 1;

		for (int k = 0; k < not && k < ON_TOP_TRIES && !named; k++) {
			if (ot[k].c.explained < ACCEPT_EXPLAINED || !implausible)
				break;
			implausible = 0;
			named = try_on_top(x, d, &ot[k], ssr_cur, r2, r, pred, &implausible);
			if (named < 0) {
				rc = named;
				goto out;
			}
		}
		if (!named)
			break;
		accepted_trial(d, &cur);
		if ((rc = predict_trial(x, &cur, pred)) < 0)
			goto out;
		residual(x, pred, r);
		ssr_cur = ssq(r, m);
	}
	accepted_trial(d, &cur);
	if (cur.n && predict_trial(x, &cur, pred) >= 0)
		rmse_of(x, pred, &d->rmse_ue_missing, &dummy);
out:
	free(r);
	free(r2);
	free(pred);
	free(Ja);
	free(ot);
	return rc;
}

/* ---- confounded candidates, and the test that tells them apart ------------------------------ */

#define CONFOUND_EXPLAINED 0.05 /* refitted, plausible, and explaining the residual within this */

static void add_confounded(struct tc_diag_candidate *c, const char *other)
{
	size_t len = strlen(c->confounded_with);

	if (strstr(c->confounded_with, other))
		return;
	snprintf(c->confounded_with + len, sizeof(c->confounded_with) - len, "%s%s",
		 len ? ", " : "", other);
}

/* Two plausible candidates refitted to explain the residual alike are confounded on this
 * session, whatever the shapes of their changes at their defaults. */
static void confounded_at_fit(struct tc_diagnosis *d)
{
	for (int a = 0; a < d->ncand; a++)
		for (int b = a + 1; b < d->ncand; b++) {
			struct tc_diag_candidate *ca = &d->cand[a], *cb = &d->cand[b];

			if (!ca->refitted || !cb->refitted || !ca->plausible || !cb->plausible ||
			    fabs(ca->explained - cb->explained) > CONFOUND_EXPLAINED ||
			    ca->explained < ACCEPT_EXPLAINED)
				continue;
			add_confounded(ca, cb->effect);
			add_confounded(cb, ca->effect);
		}
}

/* The programs to try: the session's own and its variants that the chamber can run. */
static int program_variants(const struct ctx *x, struct tc_diag_program_trial *tr)
{
	const struct tc_program_cfg *p0 = &x->cfg.program;
	const struct tc_chamber_cfg *ch = &x->cfg.chamber;
	double rate_h = -p0->ramp_C_per_s * 3600.0;
	int n = 0;

#define VARIANT(nm, wh)                                                                          \
	do {                                                                                     \
		memset(&tr[n], 0, sizeof(tr[n]));                                                \
		tc_strlcpy(tr[n].name, nm, sizeof(tr[n].name));                                  \
		tc_strlcpy(tr[n].what, wh, sizeof(tr[n].what));                                  \
		tr[n].prog = *p0;                                                                \
	} while (0)
	VARIANT("session", "the session's own program");
	n++;
	VARIANT("final-hold-x2", "the final hold twice as long");
	tr[n++].prog.final_hold_s *= 2;
	VARIANT("initial-hold-x2", "the initial hold twice as long");
	tr[n++].prog.initial_hold_s *= 2;
	VARIANT("ramp-half", "cooling at half the rate");
	tr[n++].prog.ramp_C_per_s /= 2;
	if (2 * rate_h <= ch->max_rate_C_per_h + 1e-9) {
		VARIANT("ramp-x2", "cooling at twice the rate");
		tr[n++].prog.ramp_C_per_s *= 2;
	}
	if (p0->final_C - 10 >= ch->min_C) {
		VARIANT("final-lower", "a final temperature 10 °C lower");
		tr[n++].prog.final_C -= 10;
	}
	if (p0->final_C - 10 >= ch->min_C) {
		VARIANT("final-lower-hold-x2", "10 °C lower and held twice as long");
		tr[n].prog.final_C -= 10;
		tr[n++].prog.final_hold_s *= 2;
	}
	if (p0->final_C + 10 <= p0->initial_C - 5) {
		VARIANT("final-higher", "a final temperature 10 °C higher");
		tr[n++].prog.final_C += 10;
	}
#undef VARIANT
	for (int k = 0; k < n; k++)
		snprintf(tr[k].prog.name, sizeof(tr[k].prog.name), "propose-%s", tr[k].name);
	return n;
}

/* A context for a run on program prog instead of the session's history: the air at the
 * program's set point every step, no measurement (no offsets to take). */
static int program_ctx(const struct ctx *x, const struct tc_program_cfg *prog, struct ctx *y)
{
	double step = x->o->step_s > 0 ? x->o->step_s : DEFAULT_STEP_S;
	double dur = tc_program_duration_s(prog);
	size_t n = (size_t)(dur / step) + 1, per = (size_t)x->nch * n;

	*y = *x;
	y->sens = 0;
	y->cfg.program = *prog;
	y->n = n;
	y->runs = y->runs_s = 0;
	y->t = malloc(n * sizeof(double));
	y->air = malloc(n * sizeof(double));
	y->meas = malloc(per * sizeof(double));
	y->base = malloc(per * sizeof(double));
	y->rows = malloc(per * sizeof(double));
	y->rows_T = malloc(per * sizeof(double));
	y->T_last = malloc(per * sizeof(double));
	y->T_base = malloc(per * sizeof(double));
	if (!y->t || !y->air || !y->meas || !y->base || !y->rows || !y->rows_T || !y->T_last ||
	    !y->T_base)
		return -ENOMEM;
	for (size_t i = 0; i < n; i++) {
		y->t[i] = (double)i * step;
		y->air[i] = tc_program_setpoint_at(prog, y->t[i]);
	}
	for (size_t i = 0; i < per; i++)
		y->meas[i] = NAN;
	return run_twin(y, y->base);
}

static void program_ctx_free(struct ctx *y)
{
	free(y->t);
	free(y->air);
	free(y->meas);
	free(y->base);
	free(y->rows);
	free(y->rows_T);
	free(y->T_last);
	free(y->T_base);
}

static void candidate_trial(const struct tc_diag_candidate *c, struct trial *tr)
{
	memset(tr, 0, sizeof(*tr));
	tr->ops[0] = tc_effect_find(c->effect);
	memcpy(tr->p[0], c->p, sizeof(tr->p[0]));
	tr->n = 1;
}

/* The two candidates' predictions on one program, and where they part most. */
static int separate_on(struct ctx *x, const struct tc_diag_candidate *a,
		       const struct tc_diag_candidate *b, struct tc_diag_program_trial *pt)
{
	struct ctx y;
	struct trial ta, tb;
	double *pa = NULL, *pb = NULL;
	int rc = program_ctx(x, &pt->prog, &y);

	if (rc >= 0) {
		pa = malloc((size_t)y.nch * y.n * sizeof(double));
		pb = malloc((size_t)y.nch * y.n * sizeof(double));
		rc = pa && pb ? 0 : -ENOMEM;
	}
	candidate_trial(a, &ta);
	candidate_trial(b, &tb);
	if (rc >= 0)
		rc = predict_trial(&y, &ta, pa);
	if (rc >= 0)
		rc = predict_trial(&y, &tb, pb);
	for (int c = 0; rc >= 0 && c < y.nch; c++) {
		double worst = 0, t_worst = 0;
		size_t n = 0;

		if (!x->use[c])
			continue;
		for (size_t i = 0; i < y.n; i++) {
			double e = (pa[(size_t)c * y.n + i] - pb[(size_t)c * y.n + i]) * x->w[c];

			if (!isfinite(e))
				continue;
			n++;
			if (fabs(e) > worst)
				worst = fabs(e), t_worst = y.t[i];
		}
		if (n && worst > pt->separation) {
			pt->separation = worst;
			tc_strlcpy(pt->channel, x->cfg.ch[c].name, sizeof(pt->channel));
			pt->t_max_s = t_worst;
		}
	}
	x->runs += y.runs;
	free(pa);
	free(pb);
	program_ctx_free(&y);
	return rc;
}

/* --propose: the two leading plausible refitted candidates, simulated on each program. */
static int propose(struct ctx *x, struct tc_diagnosis *d)
{
	struct tc_diag_proposal *pr = &d->proposal;
	const struct tc_diag_candidate *ca = NULL, *cb = NULL;

	memset(pr, 0, sizeof(*pr));
	for (int i = 0; i < d->ncand; i++) {
		const struct tc_diag_candidate *c = &d->cand[i];

		if (!c->refitted || !c->plausible || c->explained < ACCEPT_EXPLAINED)
			continue;
		if (!ca)
			ca = c;
		else if (!cb)
			cb = c;
	}
	if (!ca || !cb) {
		snprintf(pr->why_not, sizeof(pr->why_not),
			 "fewer than two plausible candidates explain %.0f %% or more of the residual: "
			 "nothing to tell apart",
			 100 * ACCEPT_EXPLAINED);
		return 0;
	}
	tc_strlcpy(pr->a, ca->effect, sizeof(pr->a));
	tc_strlcpy(pr->b, cb->effect, sizeof(pr->b));
	pr->ntrials = program_variants(x, pr->trial);
	pr->best = 0;
	for (int k = 0; k < pr->ntrials; k++) {
		int rc = separate_on(x, ca, cb, &pr->trial[k]);

		if (rc < 0)
			return tc_err_prefix(rc, "the proposal's program %s", pr->trial[k].name);
		logf_(x, "on %-16s %s and %s part by %.1f σ (%s)", pr->trial[k].name, ca->effect,
		      cb->effect, pr->trial[k].separation, pr->trial[k].channel);
		if (k > 0 && pr->trial[k].separation > pr->trial[pr->best].separation)
			pr->best = k;
	}
	if (pr->best == 0) {
		snprintf(pr->why_not, sizeof(pr->why_not),
			 "no program the chamber can run separates %s from %s better than the "
			 "session's own",
			 ca->effect, cb->effect);
		return 0;
	}
	pr->made = 1;
	return 0;
}

/* ---- the whole ----------------------------------------------------------------------------- */

/* Adds the effects of list ("a,b") to those calibrated; from_config: they are the twin's own
 * (effects.calibrate) and start from their configured values, else from their defaults. */
static int parse_effects(struct ctx *x, struct tc_diagnosis *d, const char *list, int from_config)
{
	char buf[512], *save = NULL;
	size_t len = strlen(d->calibrated);

	if (!list || !list[0])
		return 0;
	tc_strlcpy(buf, list, sizeof(buf));
	for (char *tok = strtok_r(buf, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
		const struct tc_effect_ops *o = tc_effect_find(tok);
		int dup = 0;

		if (!o)
			return tc_err(-EINVAL, "--effects: %s", tc_err_msg());
		for (int e = 0; e < x->ncal; e++)
			dup |= x->cal[e] == o;
		if (dup)
			continue;
		if (x->ncal == 8)
			return tc_err(-EINVAL, "--effects: at most 8 effects");
		x->cal[x->ncal] = o;
		tc_strlcpy(d->cal_effect[x->ncal], o->name, sizeof(d->cal_effect[0]));
		for (int k = 0; k < o->nparam; k++)
			x->cal_p[x->ncal][k] = o->param[k].def;
		if (from_config && tc_twin_get_effect(x->tw, o->name, x->cal_p[x->ncal]) < 0)
			return tc_err(-EINVAL, "effects.calibrate: %s", tc_err_msg());
		x->ncal++;
		len += (size_t)snprintf(d->calibrated + len, sizeof(d->calibrated) - len, "%s%s",
					len ? "," : "", o->name);
	}
	d->ncal = x->ncal;
	return 0;
}

static int setup(struct ctx *x, const char *path, struct tc_diagnosis *d)
{
	struct tc_twin_opts to;
	struct tc_twin_info info;
	char label[600];
	double fd_zone;
	int rc;

	rc = tc_session_read(path, &x->s);
	if (rc < 0)
		return rc;
	if (!x->s->config[0])
		return tc_err(-EINVAL, "%s: /config is empty: the session does not say what it ran "
				       "with",
			      path);
	snprintf(label, sizeof(label), "%s:/config", path);
	rc = tc_config_load_text(&x->cfg, x->s->config, label);
	if (rc < 0)
		return rc;
	if (x->cfg.nch != x->s->meta.nch)
		return tc_err(-EINVAL, "%s: /config has %d channels, /acq/channels %d", path,
			      x->cfg.nch, x->s->meta.nch);
	x->nch = x->cfg.nch;
	rc = sample(x, x->o->step_s > 0 ? x->o->step_s : DEFAULT_STEP_S);
	if (rc < 0)
		return rc;
	tc_twin_opts_init(&to);
	to.config = x->o->twin_config;
	to.gravel = x->o->gravel;
	to.quiet = 1;
	/* a fit needs predictions that move smoothly with the parameters: adaptive mechanics
	 * steps jump with them */
	to.fixed_steps = 1;
	rc = tc_twin_create(&x->tw, &x->cfg, &to);
	if (rc < 0)
		return rc;
	tc_twin_info(x->tw, &info);
	fd_zone = x->o->fd_zone_mm > 0 ? x->o->fd_zone_mm : x->o->fd_zone_mm < 0 ? 0 : FD_ZONE_MM;
	if (fd_zone > 0 && info.zone_mm < fd_zone - 1e-9) {
		to.zone_mm = fd_zone;
		rc = tc_twin_create(&x->tw_s, &x->cfg, &to);
		if (rc < 0)
			return tc_err_prefix(rc, "the twin at %g mm for the sensitivities", fd_zone);
		x->base_s = malloc((size_t)x->nch * x->n * sizeof(double));
		x->T_base_s = malloc((size_t)x->nch * x->n * sizeof(double));
		if (!x->base_s || !x->T_base_s)
			return -ENOMEM;
	}
	d->fd_zone_mm = x->tw_s ? fd_zone : info.zone_mm;
	rc = parse_effects(x, d, x->o->effects, 0);
	/* and those the twin's configuration says to calibrate (effects.calibrate), from their
	 * configured values */
	if (rc >= 0)
		rc = parse_effects(x, d, info.calibrate, 1);
	for (int e = 0; rc >= 0 && e < x->ncal; e++) {
		rc = tc_twin_set_effect(x->tw, x->cal[e]->name, 1, x->cal_p[e]);
		if (rc >= 0 && x->tw_s)
			rc = tc_twin_set_effect(x->tw_s, x->cal[e]->name, 1, x->cal_p[e]);
	}
	if (rc < 0)
		return rc;
	tc_twin_info(x->tw, &info);
	tc_strlcpy(d->gravel, info.gravel_name, sizeof(d->gravel));
	tc_strlcpy(d->enabled, info.effects, sizeof(d->enabled));
	return 0;
}

int tc_diagnose(const char *path, const struct tc_diag_opts *o, struct tc_diagnosis **out)
{
	struct tc_diagnosis *d = calloc(1, sizeof(*d));
	struct ctx x = {.o = o};
	double t0 = now_wall();
	int rc;

	if (!d)
		return tc_err(-ENOMEM, "out of memory");
	tc_strlcpy(d->session, path, sizeof(d->session));
	rc = setup(&x, path, d);
	if (rc >= 0) {
		logf_(&x, "%s: %zu samples every %.0f s, twin with %s gravel, effects %s", path, x.n,
		      o->step_s > 0 ? o->step_s : DEFAULT_STEP_S, d->gravel, d->enabled);
		rc = run_twin(&x, x.base);
	}
	if (rc >= 0)
		rc = noise_and_faults(&x, d);
	if (rc >= 0)
		rc = phases(&x, d);
	if (rc >= 0) {
		weights(&x, d);
		autocorrelation(&x, d);
		rc = calibrate(&x, d);
	}
	if (rc >= 0) {
		/* localisation and signatures on the (calibrated) baseline */
		tc_diag_residuals(&d->prob);
		tc_diag_where(&d->prob, o->window_s > 0 ? o->window_s : 900, &d->where);
		tc_diag_signature(&d->prob, &d->sig);
		rmse_of(&x, x.base, &d->rmse_ue, &d->rmse_C);
		rc = sensitivity_baseline(&x);
		if (rc >= 0)
			rc = candidates(&x, d);
	}
	if (rc >= 0) {
		confounded_at_fit(d);
		rc = choose_missing(&x, d);
	}
	if (rc >= 0 && o->propose)
		rc = propose(&x, d);
	d->runs = x.runs;
	d->runs_fd = x.runs_s;
	d->wall_s = now_wall() - t0;
	/* keep what the problem points to */
	if (rc >= 0) {
		size_t bytes = x.n * (1 + 2 * (size_t)x.nch) * sizeof(double);
		d->buf = malloc(bytes);
		if (!d->buf) {
			rc = -ENOMEM;
		} else {
			double *t = d->buf, *meas = t + x.n, *pred = meas + (size_t)x.nch * x.n;
			memcpy(t, x.t, x.n * sizeof(double));
			memcpy(meas, x.meas, (size_t)x.nch * x.n * sizeof(double));
			memcpy(pred, x.base, (size_t)x.nch * x.n * sizeof(double));
			d->prob.t = t;
			for (int k = 0; k < d->prob.nch; k++) {
				struct tc_diag_channel *ch = &d->prob.ch[k];
				size_t off_m = (size_t)(ch->meas - x.meas);
				size_t off_T = (size_t)(ch->T - x.meas);
				ch->meas = meas + off_m;
				ch->pred = pred + off_m;
				ch->T = meas + off_T;
			}
		}
	}
	if (x.tw)
		tc_twin_destroy(x.tw);
	if (x.tw_s)
		tc_twin_destroy(x.tw_s);
	free(x.base_s);
	free(x.T_base_s);
	tc_config_free(&x.cfg);
	tc_session_free(x.s);
	free(x.idx);
	free(x.t);
	free(x.air);
	free(x.meas);
	free(x.base);
	free(x.rows);
	free(x.rows_T);
	free(x.T_last);
	free(x.T_base);
	if (rc < 0) {
		tc_diagnosis_free(d);
		return rc;
	}
	*out = d;
	return 0;
}

void tc_diagnosis_free(struct tc_diagnosis *d)
{
	if (!d)
		return;
	for (int k = 0; k < d->prob.nch; k++)
		free(d->prob.ch[k].resid);
	free((void *)d->prob.phase);
	free(d->buf);
	free(d);
}
