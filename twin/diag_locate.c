/*
 * diag_locate.c - where the twin fails and what the residual looks like (see diag_locate.h).
 */
#include "diag_locate.h"

#include <stdlib.h>
#include <string.h>

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;

	return x < y ? -1 : x > y;
}

/* σ of white noise from the scan-to-scan differences: MAD / 0.6745 / √2, which a slow misfit
 * does not inflate. */
static double noise_sigma(const double *r, size_t n)
{
	double *d = malloc(n * sizeof(double)), s;
	size_t m = 0;

	if (!d)
		return NAN;
	for (size_t i = 1; i < n; i++)
		if (isfinite(r[i]) && isfinite(r[i - 1]))
			d[m++] = fabs(r[i] - r[i - 1]);
	if (m < 10) {
		free(d);
		return NAN;
	}
	qsort(d, m, sizeof(double), cmp_double);
	s = d[m / 2] / 0.6745 / sqrt(2.0);
	free(d);
	return s;
}

void tc_diag_residuals(struct tc_diag_problem *p)
{
	for (int c = 0; c < p->nch; c++) {
		struct tc_diag_channel *ch = &p->ch[c];

		for (size_t i = 0; i < p->n; i++)
			ch->resid[i] = ch->meas[i] - ch->pred[i];
		ch->sigma = noise_sigma(ch->resid, p->n);
	}
}

static double rms_range(const double *r, size_t a, size_t b, const int *phase, int want)
{
	double s = 0;
	size_t m = 0;

	for (size_t i = a; i < b; i++) {
		if (!isfinite(r[i]) || (want >= 0 && phase[i] != want))
			continue;
		s += r[i] * r[i];
		m++;
	}
	return m ? sqrt(s / (double)m) : NAN;
}

static void bands(const struct tc_diag_problem *p, struct tc_diag_where *w)
{
	double lo = INFINITY, hi = -INFINITY;
	const double *T = NULL;

	/* the bands follow the first strain channel's partner temperature */
	for (int c = 0; c < p->nch && !T; c++)
		if (p->ch[c].is_strain)
			T = p->ch[c].T;
	if (!T)
		return;
	for (size_t i = 0; i < p->n; i++)
		if (isfinite(T[i]))
			lo = fmin(lo, T[i]), hi = fmax(hi, T[i]);
	if (!isfinite(lo))
		return;
	lo = floor(lo / 5.0) * 5.0;
	hi = ceil(hi / 5.0) * 5.0;
	if (hi <= lo)
		hi = lo + 5;
	w->nbands = (int)((hi - lo) / 5.0);
	if (w->nbands > TC_DIAG_MAX_BANDS)
		w->nbands = TC_DIAG_MAX_BANDS;
	for (int b = 0; b < w->nbands; b++) {
		struct tc_diag_band *bd = &w->band[b];

		bd->T_lo = lo + 5.0 * b;
		bd->T_hi = bd->T_lo + 5.0;
		for (int c = 0; c < p->nch; c++) {
			const struct tc_diag_channel *ch = &p->ch[c];
			double s = 0;
			size_t m = 0;

			for (size_t i = 0; i < p->n; i++) {
				double Ti = ch->T ? ch->T[i] : T[i];
				if (!isfinite(ch->resid[i]) || !(Ti >= bd->T_lo) ||
				    !(Ti < bd->T_hi || (b == w->nbands - 1 && Ti <= bd->T_hi)))
					continue;
				s += ch->resid[i] * ch->resid[i];
				m++;
			}
			bd->rmse[c] = m ? sqrt(s / (double)m) : NAN;
		}
	}
}

static int majority_phase(const int *phase, size_t a, size_t b)
{
	int count[4] = {0};

	for (size_t i = a; i < b; i++)
		if (phase[i] >= 0 && phase[i] < 4)
			count[phase[i]]++;
	int best = 0;
	for (int k = 1; k < 4; k++)
		if (count[k] > count[best])
			best = k;
	return best;
}

static int cmp_failure(const void *a, const void *b)
{
	const struct tc_diag_failure *x = a, *y = b;

	return x->rmse < y->rmse ? 1 : x->rmse > y->rmse ? -1 : 0;
}

/* RMS of r over the 60 s from sample i on (forward) or up to it (backward). */
static double rms_minute(const struct tc_diag_problem *p, const double *r, size_t i, int forward)
{
	double s = 0;
	size_t m = 0;

	if (forward) {
		for (size_t k = i; k < p->n && p->t[k] < p->t[i] + 60; k++)
			if (isfinite(r[k]))
				s += r[k] * r[k], m++;
	} else {
		for (size_t k = i + 1; k-- > 0 && p->t[k] > p->t[i] - 60;)
			if (isfinite(r[k]))
				s += r[k] * r[k], m++;
	}
	return m ? sqrt(s / (double)m) : 0;
}

/* Windows of one channel whose RMSE exceeds the threshold, merged where they touch, and
 * trimmed to where the residual's minute-long RMS exceeds it. */
static void channel_failures(const struct tc_diag_problem *p, int c, double window_s,
			     struct tc_diag_failure *out, int *nout, int cap)
{
	const struct tc_diag_channel *ch = &p->ch[c];
	double thr = ch->is_strain ? fmax(3 * ch->sigma, 5.0) : fmax(3 * ch->sigma, 0.2);
	size_t a = 0, open_a = 0;
	int open = 0;

	if (!isfinite(thr) || p->n < 2)
		return;
	while (a < p->n) {
		size_t b = a;
		while (b < p->n && p->t[b] < p->t[a] + window_s)
			b++;
		double r = rms_range(ch->resid, a, b, p->phase, -1);
		int bad = isfinite(r) && r > thr;

		if (bad && !open) {
			open = 1;
			open_a = a;
		}
		if ((!bad || b >= p->n) && open) {
			size_t end = bad ? b : a + (b - a) / 2;
			if (end <= open_a)
				end = open_a + 1;
			while (open_a + 1 < end && rms_minute(p, ch->resid, open_a, 1) <= thr)
				open_a++;
			while (end > open_a + 1 && rms_minute(p, ch->resid, end - 1, 0) <= thr)
				end--;
			if (*nout < cap) {
				struct tc_diag_failure *f = &out[(*nout)++];
				f->channel = c;
				f->t_start = p->t[open_a];
				f->t_end = p->t[end - 1];
				f->phase = majority_phase(p->phase, open_a, end);
				f->rmse = rms_range(ch->resid, open_a, end, p->phase, -1);
				f->T_lo = INFINITY, f->T_hi = -INFINITY;
				for (size_t i = open_a; i < end; i++)
					if (ch->T && isfinite(ch->T[i]))
						f->T_lo = fmin(f->T_lo, ch->T[i]),
						f->T_hi = fmax(f->T_hi, ch->T[i]);
				if (!isfinite(f->T_lo))
					f->T_lo = f->T_hi = NAN;
			}
			open = 0;
		}
		if (b >= p->n)
			break;
		/* half-overlapping windows */
		size_t next = a;
		while (next < p->n && p->t[next] < p->t[a] + window_s / 2)
			next++;
		a = next > a ? next : a + 1;
	}
}

void tc_diag_where(const struct tc_diag_problem *p, double window_s, struct tc_diag_where *w)
{
	struct tc_diag_failure *all;
	double ss = 0;
	size_t ms = 0;
	int nall = 0, cap = 64 * TC_MAX_CH;

	memset(w, 0, sizeof(*w));
	for (int c = 0; c < p->nch; c++) {
		const struct tc_diag_channel *ch = &p->ch[c];

		w->rmse[c] = rms_range(ch->resid, 0, p->n, p->phase, -1);
		for (int ph = 0; ph < TC_DIAG_N_PHASES; ph++)
			w->rmse_phase[c][ph] = rms_range(ch->resid, 0, p->n, p->phase, ph);
		if (!ch->is_strain || ch->fault)
			continue;
		for (size_t i = 0; i < p->n; i++)
			if (isfinite(ch->resid[i]))
				ss += ch->resid[i] * ch->resid[i], ms++;
	}
	w->rmse_strain = ms ? sqrt(ss / (double)ms) : NAN;
	bands(p, w);
	all = calloc((size_t)cap, sizeof(*all));
	if (!all)
		return;
	for (int c = 0; c < p->nch; c++)
		if (!p->ch[c].fault)
			channel_failures(p, c, window_s, all, &nall, cap);
	qsort(all, (size_t)nall, sizeof(*all), cmp_failure);
	w->nfail = nall < TC_DIAG_MAX_FAILURES ? nall : TC_DIAG_MAX_FAILURES;
	memcpy(w->fail, all, (size_t)w->nfail * sizeof(*all));
	free(all);
}

/* ---- signatures --------------------------------------------------------------------------- */

/* What a shape function sees: the problem, each channel's cooling rate, the final hold's start. */
struct shape_ctx {
	const struct tc_diag_problem *p;
	double *rates[TC_MAX_CH];
	double t_hold;
};

typedef double (*shape_fn)(const struct shape_ctx *x, int c, size_t i, double param);

static double shape_time(const struct shape_ctx *x, int c, size_t i, double param)
{
	(void)c, (void)param;
	return x->p->t[i] / 3600.0;
}

static double shape_temperature(const struct shape_ctx *x, int c, size_t i, double param)
{
	const double *T = x->p->ch[c].T;

	(void)param;
	return T ? T[i] - x->p->T_start : NAN;
}

static double shape_rate(const struct shape_ctx *x, int c, size_t i, double param)
{
	(void)param;
	return x->rates[c][i];
}

static double shape_step(const struct shape_ctx *x, int c, size_t i, double param)
{
	const double *T = x->p->ch[c].T;

	return T && isfinite(T[i]) ? (T[i] < param ? 1.0 : 0.0) : NAN;
}

/* In the final hold: decaying as exp(−t/τ) from its start. */
static double shape_hold_decay(const struct shape_ctx *x, int c, size_t i, double param)
{
	(void)c;
	if (x->p->phase[i] != 2 || !isfinite(x->t_hold))
		return 0.0;
	return exp(-(x->p->t[i] - x->t_hold) / param);
}

/* In the final hold: growing as ln(1 + t/τ) from its start (creep, physical hardening). */
static double shape_hold_growth(const struct shape_ctx *x, int c, size_t i, double param)
{
	(void)c;
	if (x->p->phase[i] < 2 || !isfinite(x->t_hold))
		return 0.0;
	return log1p((x->p->t[i] - x->t_hold) / param);
}

/* cooling rate of each channel's temperature, °C/h, over ±5 min */
static double *cooling_rate(const struct tc_diag_problem *p, const double *T)
{
	double *r = calloc(p->n ? p->n : 1, sizeof(double));

	if (!r || !T)
		return r;
	for (size_t i = 0; i < p->n; i++) {
		size_t a = i, b = i;
		while (a > 0 && p->t[i] - p->t[a] < 300)
			a--;
		while (b + 1 < p->n && p->t[b] - p->t[i] < 300)
			b++;
		r[i] = b > a && isfinite(T[a]) && isfinite(T[b])
			       ? (T[b] - T[a]) / (p->t[b] - p->t[a]) * 3600.0
			       : 0.0;
	}
	return r;
}

/* Fits r_c ≈ a_c s_c(t) on every strain channel; returns the fraction of Σr² removed. */
static double fit_shape(const struct shape_ctx *x, shape_fn fn, double param, double *amp,
			double ss_total)
{
	const struct tc_diag_problem *p = x->p;
	double removed = 0;

	for (int c = 0; c < p->nch; c++) {
		const struct tc_diag_channel *ch = &p->ch[c];
		double sr = 0, s2 = 0;

		amp[c] = NAN;
		if (!ch->is_strain || ch->fault)
			continue;
		for (size_t i = 0; i < p->n; i++) {
			double s = fn(x, c, i, param);
			if (!isfinite(s) || !isfinite(ch->resid[i]))
				continue;
			sr += s * ch->resid[i];
			s2 += s * s;
		}
		if (s2 <= 0)
			continue;
		amp[c] = sr / s2;
		removed += sr * sr / s2;
	}
	return ss_total > 0 ? removed / ss_total : 0;
}

/* The best of a hold shape's time constants, 5 min to 2 h: its explained share (amp, tau). */
static double best_time_constant(const struct shape_ctx *x, shape_fn fn, double *amp, double ss,
				 double *tau_out)
{
	double best = -1, a[TC_MAX_CH];

	for (double tau = 300; tau <= 7200; tau *= 2) {
		double e = fit_shape(x, fn, tau, a, ss);

		if (e > best) {
			best = e;
			*tau_out = tau;
			memcpy(amp, a, sizeof(a));
		}
	}
	return best;
}

static int cmp_shape(const void *a, const void *b)
{
	const struct tc_diag_shape *x = a, *y = b;

	return x->explained < y->explained ? 1 : x->explained > y->explained ? -1 : 0;
}

static void add_shape(struct tc_diag_signature *s, const char *name, double expl, double param,
		      const double *amp, int nch, const char *fmt, ...)
	__attribute__((format(printf, 7, 8)));

static void add_shape(struct tc_diag_signature *s, const char *name, double expl, double param,
		      const double *amp, int nch, const char *fmt, ...)
{
	struct tc_diag_shape *sh;
	va_list ap;

	if (s->nshapes == TC_DIAG_MAX_SHAPES)
		return;
	sh = &s->shape[s->nshapes++];
	tc_strlcpy(sh->name, name, sizeof(sh->name));
	sh->explained = expl;
	sh->param = param;
	memcpy(sh->amp, amp, (size_t)nch * sizeof(double));
	va_start(ap, fmt);
	vsnprintf(sh->text, sizeof(sh->text), fmt, ap);
	va_end(ap);
}

static double rms_of(const struct tc_diag_problem *p, const char *specimen, double depth)
{
	double s = 0;
	size_t m = 0;

	for (int c = 0; c < p->nch; c++) {
		const struct tc_diag_channel *ch = &p->ch[c];
		if (!ch->is_strain || ch->fault || strcmp(ch->specimen, specimen) != 0 ||
		    fabs(ch->depth_frac - depth) > 0.05)
			continue;
		for (size_t i = 0; i < p->n; i++)
			if (isfinite(ch->resid[i]))
				s += ch->resid[i] * ch->resid[i], m++;
	}
	return m ? sqrt(s / (double)m) : NAN;
}

void tc_diag_signature(const struct tc_diag_problem *p, struct tc_diag_signature *s)
{
	struct shape_ctx x = {.p = p, .t_hold = NAN};
	double amp[TC_MAX_CH], best_amp[TC_MAX_CH];
	double ss = 0, ss_comp = 0, ss_free = 0, sT = 0, e, best, best_p;
	size_t mT = 0;

	memset(s, 0, sizeof(*s));
	for (size_t i = 0; i < p->n; i++)
		if (p->phase[i] == 2) {
			x.t_hold = p->t[i];
			break;
		}
	for (int c = 0; c < p->nch; c++) {
		const struct tc_diag_channel *ch = &p->ch[c];
		double sc = 0;

		x.rates[c] = cooling_rate(p, ch->T);
		for (size_t i = 0; i < p->n; i++) {
			if (!isfinite(ch->resid[i]))
				continue;
			if (!ch->is_strain) {
				sT += ch->resid[i] * ch->resid[i], mT++;
				continue;
			}
			if (!ch->fault)
				sc += ch->resid[i] * ch->resid[i];
		}
		if (!ch->is_strain || ch->fault)
			continue;
		ss += sc;
		if (strcmp(ch->specimen, "composite") == 0)
			ss_comp += sc;
		else if (strcmp(ch->specimen, "free") == 0)
			ss_free += sc;
	}
	s->composite_share = ss > 0 ? ss_comp / ss : NAN;
	s->free_share = ss > 0 ? ss_free / ss : NAN;
	s->depth_ratio_free = rms_of(p, "free", 0.6) / rms_of(p, "free", 0.2);
	s->depth_ratio_composite = rms_of(p, "composite", 0.6) / rms_of(p, "composite", 0.2);
	s->temperature_rmse_C = mT ? sqrt(sT / (double)mT) : NAN;

	e = fit_shape(&x, shape_time, 0, amp, ss);
	add_shape(s, "time", e, NAN, amp, p->nch, "grows in proportion to time (a drift)");
	e = fit_shape(&x, shape_temperature, 0, amp, ss);
	add_shape(s, "temperature", e, NAN, amp, p->nch,
		  "in proportion to the temperature drop (a missing contraction coefficient)");
	e = fit_shape(&x, shape_rate, 0, amp, ss);
	add_shape(s, "cooling_rate", e, NAN, amp, p->nch,
		  "in proportion to the cooling rate (a lag: present in the ramp, gone in holds)");
	best = -1, best_p = NAN;
	for (double Ts = 7.5; Ts >= p->T_start - 40 && Ts >= -40; Ts -= 2.5) {
		e = fit_shape(&x, shape_step, Ts, amp, ss);
		if (e > best)
			best = e, best_p = Ts, memcpy(best_amp, amp, sizeof(amp));
	}
	if (best >= 0)
		add_shape(s, "step_below", best, best_p, best_amp, p->nch,
			  "a step once the specimen is below %.1f °C", best_p);
	best = best_time_constant(&x, shape_hold_decay, best_amp, ss, &best_p);
	if (best >= 0)
		add_shape(s, "hold_decay", best, best_p, best_amp, p->nch,
			  "decays in the final hold with a time constant of about %.0f min",
			  best_p / 60);
	best = best_time_constant(&x, shape_hold_growth, best_amp, ss, &best_p);
	if (best >= 0)
		add_shape(s, "hold_growth", best, best_p, best_amp, p->nch,
			  "grows through the final hold as ln(1 + t/%.0f min) at a constant "
			  "temperature (creep, physical hardening)",
			  best_p / 60);
	qsort(s->shape, (size_t)s->nshapes, sizeof(s->shape[0]), cmp_shape);
	for (int c = 0; c < p->nch; c++)
		free(x.rates[c]);
}

/* ---- sensor faults ------------------------------------------------------------------------ */

int tc_diag_sensor_faults(struct tc_diag_problem *p)
{
	int nf = 0;

	for (int c = 0; c < p->nch; c++) {
		struct tc_diag_channel *ch = &p->ch[c];
		size_t missing = 0, run = 0, longest = 0, run_start = 0, longest_start = 0;
		double sig = isfinite(ch->sigma) && ch->sigma > 0 ? ch->sigma : 0.1;

		for (size_t i = 0; i < p->n; i++) {
			if (!isfinite(ch->meas[i])) {
				missing++;
				run = 0;
				continue;
			}
			if (i > 0 && ch->meas[i] == ch->meas[i - 1]) {
				if (run == 0)
					run_start = i - 1;
				run++;
				if (run > longest)
					longest = run, longest_start = run_start;
			} else {
				run = 0;
			}
		}
		if (p->n && missing > p->n / 5) {
			ch->fault = 1;
			snprintf(ch->fault_text, sizeof(ch->fault_text),
				 "missing in %.0f %% of the scans (gauge open or disconnected)",
				 100.0 * (double)missing / (double)p->n);
		} else if (longest > 0) {
			/* stuck: the value does not move while the prediction does */
			size_t a = longest_start, b = longest_start + longest;
			double span = p->t[b] - p->t[a];
			double moved = fabs(ch->pred[b] - ch->pred[a]);
			if (span >= 600 && moved > 10 * sig + (ch->is_strain ? 5 : 0.2)) {
				ch->fault = 1;
				snprintf(ch->fault_text, sizeof(ch->fault_text),
					 "stuck at %.2f from %.0f s to %.0f s while it should have "
					 "moved %.1f",
					 ch->meas[a], p->t[a], p->t[b], moved);
			}
		}
		if (!ch->fault) {
			/* a jump between two scans that the prediction does not make */
			double big = fmax(50 * sig, ch->is_strain ? 100 : 3);
			for (size_t i = 1; i < p->n; i++) {
				double dm = ch->meas[i] - ch->meas[i - 1];
				double dp = ch->pred[i] - ch->pred[i - 1];
				if (isfinite(dm) && isfinite(dp) && fabs(dm - dp) > big) {
					ch->fault = 1;
					snprintf(ch->fault_text, sizeof(ch->fault_text),
						 "jumped by %.1f between two scans at %.0f s", dm,
						 p->t[i]);
					break;
				}
			}
		}
		nf += ch->fault;
	}
	return nf;
}
