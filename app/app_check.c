/*
 * app_check.c - the checked quantities of a regression replay (app_check.h): one provider per
 * group of numbers, each computing them from the replayed session, and the table that lists
 * them. What each group holds is written in its `what`, which the expected file carries too.
 */
#include "app_check.h"
#include "app_watch.h"

#include "../twin/diagnose.h"

#include <libgen.h>
#include <string.h>
#include <unistd.h>

/* ---- helpers ------------------------------------------------------------------------------ */

/* Session time of the recorded phase change into `phase` in s (NaN: none). */
static double phase_time(const struct tc_session *s, const char *phase)
{
	for (size_t i = 0; i < s->ne; i++)
		if (strcmp(s->events[i].kind, "phase") == 0 && strcmp(s->events[i].text, phase) == 0)
			return s->events[i].t;
	return NAN;
}

/*
 * The metrics rows at which live α and R are checked: the last row at or before each whole hour
 * after the ramp began, the last row before the final hold and the last row. Writes row indexes
 * (no duplicates) and returns how many.
 */
static int checkpoints(const struct tc_session *s, size_t *rows, int max)
{
	double t_ramp = phase_time(s, "ramp"), t_final = phase_time(s, "final_hold");
	double marks[64];
	int nm = 0, n = 0;

	if (s->nm == 0)
		return 0;
	if (isfinite(t_ramp))
		for (int h = 1; h < 48 && nm < 60 && t_ramp + 3600.0 * h <= s->mt_time[s->nm - 1]; h++)
			marks[nm++] = t_ramp + 3600.0 * h;
	if (isfinite(t_final))
		marks[nm++] = t_final - 1e-9;
	marks[nm++] = s->mt_time[s->nm - 1];
	for (int i = 1; i < nm; i++) /* in time order */
		for (int j = i; j > 0 && marks[j] < marks[j - 1]; j--) {
			double x = marks[j];
			marks[j] = marks[j - 1];
			marks[j - 1] = x;
		}
	for (int k = 0; k < nm && n < max; k++) {
		size_t lo = 0, hi = s->nm; /* the last row with time <= mark */

		while (lo < hi) {
			size_t mid = (lo + hi) / 2;
			if (s->mt_time[mid] <= marks[k])
				lo = mid + 1;
			else
				hi = mid;
		}
		if (lo == 0)
			continue;
		int dup = 0;
		for (int j = 0; j < n; j++)
			dup |= rows[j] == lo - 1;
		if (!dup)
			rows[n++] = lo - 1;
	}
	return n;
}

static const char *strain_name(const struct tc_session *s, int k)
{
	return s->meta.ch[s->sidx[k]].name;
}

/* ---- α per gauge ------------------------------------------------------------------------- */

static int alpha_compute(const struct tc_check_input *in, struct tc_qgroup *g)
{
	const struct tc_session *o = in->out;
	const struct tc_summary *sum = in->summary;
	struct tc_session_alpha ta;
	size_t rows[64];
	int n = checkpoints(o, rows, 64), rc = 0;

	for (int i = 0; i < sum->n && rc == 0; i++)
		rc = tc_qgroup_addf(g, sum->row[i].alpha, "%s %s", sum->row[i].specimen,
				    sum->row[i].gauge);
	if (rc == 0)
		rc = tc_qgroup_add(g, "free mean", sum->alpha_free);
	if (rc == 0)
		rc = tc_qgroup_add(g, "composite mean", sum->alpha_comp);
	for (int c = 0; c < n && rc == 0; c++)
		for (int k = 0; k < o->ns && rc == 0; k++)
			rc = tc_qgroup_addf(g, o->mt_alpha[rows[c] * (size_t)o->ns + (size_t)k],
					    "%s live @ %.0f s", strain_name(o, k), o->mt_time[rows[c]]);
	if (rc == 0 && o->k && tc_session_alpha(o, in->cfg, 1, &ta) == 0 && ta.ok) {
		for (int k = 0; k < o->ns && rc == 0; k++)
			rc = tc_qgroup_addf(g, ta.alpha[k], "twin %s", strain_name(o, k));
		if (rc == 0)
			rc = tc_qgroup_add(g, "twin free mean", ta.alpha_free);
		if (rc == 0)
			rc = tc_qgroup_add(g, "twin composite mean", ta.alpha_comp);
	}
	return rc;
}

static const struct tc_check_provider check_alpha = {
	.name = "alpha",
	.what = "α (10⁻⁶/°C) per gauge: the end-of-test table, the live /metrics/alpha at every "
		"hour of cooling, before the final hold and at the end, and the twin's",
	.tol = {1e-6, 0},
	.digits = 12,
	.compute = alpha_compute,
};

/* ---- R ------------------------------------------------------------------------------------- */

static int R_compute(const struct tc_check_input *in, struct tc_qgroup *g)
{
	const struct tc_session *o = in->out;
	struct tc_session_alpha ta;
	size_t rows[64];
	int n = checkpoints(o, rows, 64), rc;

	rc = tc_qgroup_add(g, "end", in->summary->R);
	for (int c = 0; c < n && rc == 0; c++)
		rc = tc_qgroup_addf(g, o->mt_R[rows[c]], "live @ %.0f s", o->mt_time[rows[c]]);
	if (rc == 0 && o->k && tc_session_alpha(o, in->cfg, 1, &ta) == 0 && ta.ok)
		rc = tc_qgroup_add(g, "twin end", ta.R);
	return rc;
}

static const struct tc_check_provider check_R = {
	.name = "R",
	.what = "the restraint coefficient R at the end of the test, live at the α checkpoints, "
		"and the twin's",
	.tol = {1e-8, 0},
	.digits = 12,
	.compute = R_compute,
};

/* ---- the flags ----------------------------------------------------------------------------- */

static int flags_compute(const struct tc_check_input *in, struct tc_qgroup *g)
{
	const struct tc_session *o = in->out;
	int nflag[TC_MAX_CH] = {0}, nfault[TC_MAX_CH] = {0}, rc = 0;

	for (size_t i = 0; i < o->ne && rc == 0; i++) {
		const struct tc_session_event *e = &o->events[i];
		int ch = tc_session_channel_index(o, e->channel);

		if (ch < 0)
			continue;
		if (strcmp(e->kind, "deviation") == 0) {
			nflag[ch]++;
			rc = tc_qgroup_addf(g, e->t, "%s flag %d start s", e->channel, nflag[ch]);
			if (rc == 0)
				rc = tc_qgroup_addf(g, e->value, "%s flag %d peak µε", e->channel,
						    nflag[ch]);
		} else if (strncmp(e->text, "sensor fault:", 13) == 0) {
			nfault[ch]++;
			rc = tc_qgroup_addf(g, e->t, "%s fault %d s", e->channel, nfault[ch]);
		}
	}
	for (int c = 0; c < o->meta.nch && rc == 0; c++) {
		if (strcmp(o->meta.ch[c].kind, "strain") == 0)
			rc = tc_qgroup_addf(g, nflag[c], "%s flags", o->meta.ch[c].name);
		if (rc == 0)
			rc = tc_qgroup_addf(g, nfault[c], "%s sensor faults", o->meta.ch[c].name);
	}
	return rc;
}

static const struct tc_check_provider check_flags = {
	.name = "flags",
	.what = "deviation flags (twin vs measured) per strain channel: how many, each one's start "
		"and peak; sensor faults per channel: how many, each one's time",
	.tol = {1e-6, 0},
	.digits = 12,
	.compute = flags_compute,
};

/* ---- the twin ------------------------------------------------------------------------------ */

static int twin_table(const struct tc_session *o, struct tc_qgroup *g, int strain)
{
	const char *cols[TC_MAX_CH];
	int nc = strain ? o->ns : o->nt, rc;
	const int *idx = strain ? o->sidx : o->tidx;
	const double *v = strain ? o->tw_strain : o->tw_temp;

	if (nc == 0)
		return 0;
	for (int j = 0; j < nc; j++)
		cols[j] = o->meta.ch[idx[j]].name;
	if ((rc = tc_qgroup_set_table(g, "t_s", nc, cols)) < 0)
		return rc;
	for (size_t i = 0; i < o->k && rc == 0; i++)
		rc = tc_qgroup_add_row(g, o->tw_time[i], v + i * (size_t)nc);
	return rc;
}

static int twin_strain_compute(const struct tc_check_input *in, struct tc_qgroup *g)
{
	return twin_table(in->out, g, 1);
}

static int twin_temp_compute(const struct tc_check_input *in, struct tc_qgroup *g)
{
	return twin_table(in->out, g, 0);
}

static const struct tc_check_provider check_twin_strain = {
	.name = "twin_strain",
	.what = "the twin's predicted strain (µε) at every strain channel at every scan (/twin)",
	.tol = {1e-6, 1e-9},
	.digits = 12,
	.compute = twin_strain_compute,
};

static const struct tc_check_provider check_twin_temp = {
	.name = "twin_temperature",
	.what = "the twin's predicted temperature (°C) at every temperature sensor at every scan",
	.tol = {1e-7, 1e-9},
	.digits = 12,
	.compute = twin_temp_compute,
};

/* ---- the balance --------------------------------------------------------------------------- */

static int zero_compute(const struct tc_check_input *in, struct tc_qgroup *g)
{
	const struct tc_session *o = in->out;
	int rc = 0;

	for (int c = 0; c < o->meta.nch && rc == 0; c++)
		rc = tc_qgroup_add(g, o->meta.ch[c].name, o->offsets[c]);
	return rc;
}

static const struct tc_check_provider check_zero = {
	.name = "zero",
	.what = "the zero offsets the balance took off each channel (/acq/offsets, µε or °C)",
	.tol = {1e-9, 1e-12},
	.digits = 15,
	.compute = zero_compute,
};

/* ---- what was acquired -------------------------------------------------------------------- */

static int acq_compute(const struct tc_check_input *in, struct tc_qgroup *g)
{
	const struct tc_session *o = in->out;
	int C = o->meta.nch, rc;

	rc = tc_qgroup_add(g, "scans", (double)o->n);
	if (rc == 0)
		rc = tc_qgroup_add(g, "first t s", o->n ? o->time[0] : NAN);
	if (rc == 0)
		rc = tc_qgroup_add(g, "last t s", o->n ? o->time[o->n - 1] : NAN);
	for (int c = 0; c < C && rc == 0; c++) {
		double sum = 0, lo = INFINITY, hi = -INFINITY, last = NAN;
		size_t nv = 0, nst[4] = {0};
		const char *name = o->meta.ch[c].name;

		for (size_t i = 0; i < o->n; i++) {
			double v = o->values[i * (size_t)C + (size_t)c];
			uint8_t st = o->status[i * (size_t)C + (size_t)c];

			for (int b = 0; b < 4; b++)
				nst[b] += (st >> b) & 1;
			if (st || !isfinite(v))
				continue;
			nv++;
			sum += v;
			lo = v < lo ? v : lo;
			hi = v > hi ? v : hi;
			last = v;
		}
		rc = tc_qgroup_addf(g, (double)nv, "%s valid", name);
		if (rc == 0)
			rc = tc_qgroup_addf(g, nv ? sum / (double)nv : NAN, "%s mean", name);
		if (rc == 0)
			rc = tc_qgroup_addf(g, nv ? lo : NAN, "%s min", name);
		if (rc == 0)
			rc = tc_qgroup_addf(g, nv ? hi : NAN, "%s max", name);
		if (rc == 0)
			rc = tc_qgroup_addf(g, last, "%s last", name);
		static const char *const bits[4] = {"missing", "over range", "gauge open",
						    "decode error"};
		for (int b = 0; b < 4 && rc == 0; b++)
			rc = tc_qgroup_addf(g, (double)nst[b], "%s %s", name, bits[b]);
	}
	return rc;
}

static const struct tc_check_provider check_acq = {
	.name = "acq",
	.what = "the scans as the pipeline recorded them (decoded, balanced): how many, their time "
		"span, per channel the valid count, mean, min, max, last value and the status bits",
	.tol = {1e-9, 1e-12},
	.digits = 15,
	.compute = acq_compute,
};

/* ---- phases and events ---------------------------------------------------------------------- */

static int phases_compute(const struct tc_check_input *in, struct tc_qgroup *g)
{
	int rc = 0;

	for (int p = 0; p < TC_N_PHASES && rc == 0; p++)
		rc = tc_qgroup_add(g, tc_phase_name((enum tc_phase)p),
				   phase_time(in->out, tc_phase_name((enum tc_phase)p)));
	return rc;
}

static const struct tc_check_provider check_phases = {
	.name = "phases",
	.what = "when each phase of the program began (s; NaN: not reached)",
	.tol = {1e-6, 0},
	.digits = 15,
	.compute = phases_compute,
};

static int events_compute(const struct tc_check_input *in, struct tc_qgroup *g)
{
	static const char *const kinds[] = {"phase", "deviation", "alarm", "dropout", "operator"};
	const struct tc_session *o = in->out;
	int rc = 0;

	for (size_t k = 0; k < TC_ARRAY_SIZE(kinds) && rc == 0; k++) {
		size_t n = 0;
		for (size_t i = 0; i < o->ne; i++)
			n += strcmp(o->events[i].kind, kinds[k]) == 0;
		rc = tc_qgroup_add(g, kinds[k], (double)n);
	}
	/* alarms and dropouts per channel ("-": none) */
	for (int pass = 0; pass < 2 && rc == 0; pass++) {
		const char *kind = pass ? "dropout" : "alarm";
		for (int c = -1; c < o->meta.nch && rc == 0; c++) {
			const char *ch = c < 0 ? "" : o->meta.ch[c].name;
			size_t n = 0;

			for (size_t i = 0; i < o->ne; i++)
				n += strcmp(o->events[i].kind, kind) == 0 &&
				     strcmp(o->events[i].channel, ch) == 0;
			if (n)
				rc = tc_qgroup_addf(g, (double)n, "%s %s", kind, c < 0 ? "-" : ch);
		}
		size_t nc = 0;
		for (size_t i = 0; i < o->ne; i++)
			nc += strcmp(o->events[i].kind, kind) == 0 &&
			      strcmp(o->events[i].channel, "chamber") == 0;
		if (nc && rc == 0)
			rc = tc_qgroup_addf(g, (double)nc, "%s chamber", kind);
	}
	return rc;
}

static const struct tc_check_provider check_events = {
	.name = "events",
	.what = "how many events of each kind the replay recorded, and alarms and dropouts per "
		"channel",
	.tol = {0, 0},
	.digits = 17,
	.compute = events_compute,
};

/* ---- the decoder ----------------------------------------------------------------------------- */

static int decoder_compute(const struct tc_check_input *in, struct tc_qgroup *g)
{
	const struct tc_source_stats *s = in->source;
	int rc;

	rc = tc_qgroup_add(g, "scans", (double)s->scans);
	if (rc == 0)
		rc = tc_qgroup_add(g, "frames", (double)s->frames);
	if (rc == 0)
		rc = tc_qgroup_add(g, "bad frames", (double)s->bad_frames);
	if (rc == 0)
		rc = tc_qgroup_add(g, "unknown ids", (double)s->unknown_ids);
	if (rc == 0)
		rc = tc_qgroup_add(g, "lost frames", (double)s->lost_frames);
	if (rc == 0)
		rc = tc_qgroup_add(g, "missing values", (double)s->missing);
	if (rc == 0)
		rc = tc_qgroup_add(g, "resets", (double)s->resets);
	return rc;
}

static const struct tc_check_provider check_decoder = {
	.name = "decoder",
	.what = "the source's counters: scans delivered, bus frames decoded, bad, unknown and lost "
		"frames, missing values, bridge resets (frames 0 when the session kept no /raw)",
	.tol = {0, 0},
	.digits = 17,
	.compute = decoder_compute,
};

/* ---- the diagnosis (issue 7) ----------------------------------------------------------------- */

/* The twin a session with a hidden effect is diagnosed with: hidden/NAME.twin.conf beside it
 * (NAME the session's file name without .h5); 0 when the session has none. */
static int diagnosis_twin(const char *session, char *out, size_t n)
{
	char dir[TC_PATH_LEN], base[TC_PATH_LEN];
	size_t len;

	tc_strlcpy(dir, session, sizeof(dir));
	tc_strlcpy(base, session, sizeof(base));
	len = strlen(basename(base));
	if (len < 4 || strcmp(basename(base) + len - 3, ".h5") != 0)
		return 0;
	basename(base)[len - 3] = '\0';
	snprintf(out, n, "%s/hidden/%s.twin.conf", dirname(dir), basename(base));
	return access(out, R_OK) == 0;
}

static int diagnosis_compute(const struct tc_check_input *in, struct tc_qgroup *g)
{
	struct tc_diag_opts o = {0};
	struct tc_diagnosis *d;
	char twin[TC_PATH_LEN * 2 + 32];
	int rc;

	if (!diagnosis_twin(in->session, twin, sizeof(twin)))
		return TC_CHECK_NOT_APPLICABLE;
	o.twin_config = twin;
	o.quiet = 1;
	rc = tc_diagnose(in->session, &o, &d);
	if (rc < 0)
		return rc;
	for (int i = 0; i < d->ncand && rc == 0; i++) {
		const struct tc_diag_candidate *c = &d->cand[i];

		rc = tc_qgroup_addf(g, i + 1, "%s rank", c->effect);
		if (rc == 0)
			rc = tc_qgroup_addf(g, c->explained, "%s explained", c->effect);
		if (rc == 0 && isfinite(c->delta_bic))
			rc = tc_qgroup_addf(g, c->delta_bic, "%s delta_bic", c->effect);
	}
	for (int i = 0; i < d->nmissing && rc == 0; i++)
		rc = tc_qgroup_addf(g, 1, "missing %s", d->cand[d->missing[i]].effect);
	if (rc == 0)
		rc = tc_qgroup_add(g, "rmse_ue", d->rmse_ue);
	if (rc == 0)
		rc = tc_qgroup_add(g, "rmse_ue_with_missing", d->rmse_ue_missing);
	tc_diagnosis_free(d);
	return rc;
}

static const struct tc_check_provider check_diagnosis = {
	.name = "diagnosis",
	.what = "tcrig diagnose with hidden/NAME.twin.conf: each candidate's rank, explained share, "
		"ΔBIC; the effects found missing; the RMSE without and with them",
	.tol = {1e-9, 1e-6},
	.digits = 10,
	.compute = diagnosis_compute,
};

/* ---- the table -------------------------------------------------------------------------------- */

static const struct tc_check_provider *const providers[] = {
	&check_alpha,
	&check_R,
	&check_flags,
	&check_twin_strain,
	&check_twin_temp,
	&check_zero,
	&check_acq,
	&check_phases,
	&check_events,
	&check_decoder,
	&check_diagnosis,
};

const struct tc_check_provider *const *tc_check_providers(int *n)
{
	*n = (int)TC_ARRAY_SIZE(providers);
	return providers;
}

int tc_check_compute(const struct tc_check_input *in, struct tc_qgroup *groups, int *ngroups,
		     int max)
{
	int n = 0, rc = 0;

	for (size_t i = 0; i < TC_ARRAY_SIZE(providers) && n < max; i++) {
		const struct tc_check_provider *p = providers[i];

		tc_qgroup_init(&groups[n], p->name, p->what, p->tol, p->digits);
		rc = p->compute(in, &groups[n]);
		if (rc == TC_CHECK_NOT_APPLICABLE) {
			/* the session has nothing this provider checks: no group at all */
			tc_qgroup_free(&groups[n]);
			rc = 0;
			continue;
		}
		n++;
		if (rc < 0) {
			tc_err_prefix(rc, "checked quantity \"%s\"", p->name);
			break;
		}
	}
	*ngroups = n;
	return rc;
}
