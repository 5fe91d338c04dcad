/*
 * app_report.c - `tcrig report SESSION.h5 -o report.html`: one self-contained HTML file (styles,
 * dygraphs, the plotting code and the data inlined; it opens offline) with the session's summary,
 * a table shaped like RIG.md's Table 3 (α per gauge, the beams' means, R; measured, the twin's
 * and its relative error, and the study's value where it has one), the plots the monitor shows,
 * the deviation flags and sensor faults, and the events.
 *
 * The report is a list of sections; each renders its own HTML. Other parts add sections
 * (tc_report_add_section) before writing, e.g. the diagnosis of issue 7. A test that did not
 * finish (its recording incomplete, its program short of "done", its rows cut) says so at the
 * top, before any number. The report is written under a temporary name and renamed into place
 * whole; `tcrig report` refuses an existing output unless --force.
 */
#include "app_watch.h"

#include <getopt.h>
#include <stdlib.h>
#include <string.h>

#define MAX_SECTIONS 32
#define REPORT_ROWS 6000

struct section {
	char id[48], title[128];
	tc_report_render_fn fn;
	void *ctx;
};

struct tc_report {
	struct tc_session *s;
	struct tc_config cfg;
	int have_cfg;
	struct section sec[MAX_SECTIONS];
	int nsec;
	struct tc_session_alpha meas, twin;
};

/* ---- α at the end of the test, from a session ---------------------------------------------- */

static double ramp_start(const struct tc_session *s, const struct tc_config *cfg)
{
	for (size_t i = 0; i < s->ne; i++)
		if (strcmp(s->events[i].kind, "phase") == 0 && strcmp(s->events[i].text, "ramp") == 0)
			return s->events[i].t;
	return cfg ? cfg->program.initial_hold_s : NAN;
}

static int temp_index(const struct tc_session *s, int ch)
{
	for (int k = 0; k < s->nt; k++)
		if (s->tidx[k] == ch)
			return k;
	return -1;
}

/* Mean of column j over rows with time in (a, b]: measured (twin = 0) or twin rows. */
static double window_mean(const struct tc_session *s, int twin, int strain, int j, double a,
			  double b)
{
	size_t n = twin ? s->k : s->n;
	const double *time = twin ? s->tw_time : s->time;
	double sum = 0;
	int cnt = 0;

	for (size_t i = 0; i < n; i++) {
		double v;

		if (time[i] <= a || time[i] > b)
			continue;
		if (twin)
			v = strain ? s->tw_strain[i * (size_t)s->ns + (size_t)j]
				   : s->tw_temp[i * (size_t)s->nt + (size_t)j];
		else
			v = s->status[i * (size_t)s->meta.nch + (size_t)j] ? NAN
									    : s->values[i * (size_t)s->meta.nch + (size_t)j];
		if (isfinite(v)) {
			sum += v;
			cnt++;
		}
	}
	return cnt ? sum / cnt : NAN;
}

int tc_session_alpha(const struct tc_session *s, const struct tc_config *cfg, int twin,
		     struct tc_session_alpha *out)
{
	double baseline = cfg ? cfg->alpha_baseline_s : 60, min_cool = cfg ? cfg->alpha_min_cooling_C : 1;
	double tc = ramp_start(s, cfg), t_end;
	const char *spec[TC_MAX_CH];

	memset(out, 0, sizeof(*out));
	for (int k = 0; k < TC_MAX_CH; k++)
		out->alpha[k] = NAN;
	out->alpha_free = out->alpha_comp = out->R = NAN;
	out->T0 = cfg ? cfg->program.initial_C : NAN;
	out->T1 = cfg ? cfg->program.final_C : s->meta.final_C;
	if ((twin ? s->k : s->n) == 0 || !isfinite(tc))
		return 0;
	t_end = twin ? s->tw_time[s->k - 1] : s->time[s->n - 1];
	for (int k = 0; k < s->ns; k++) {
		int ch = s->sidx[k], p = tc_session_channel_index(s, s->meta.ch[ch].partner);
		int pj = twin ? temp_index(s, p) : p, sj = twin ? k : ch;
		double e0, e1, T0, T1;

		spec[k] = s->meta.ch[ch].specimen;
		if (p < 0 || pj < 0)
			continue;
		e0 = window_mean(s, twin, 1, sj, tc - baseline, tc);
		T0 = window_mean(s, twin, 0, pj, tc - baseline, tc);
		e1 = window_mean(s, twin, 1, sj, t_end - baseline, t_end);
		T1 = window_mean(s, twin, 0, pj, t_end - baseline, t_end);
		if (isfinite(e0) && isfinite(e1) && T0 - T1 >= min_cool)
			out->alpha[k] = (e1 - e0) / (T1 - T0);
	}
	tc_metrics_means(out->alpha, s->ns, spec, &out->alpha_free, &out->alpha_comp, &out->R);
	out->ok = 1;
	return 0;
}

/* ---- helpers for sections ------------------------------------------------------------------- */

void tc_report_escape(FILE *out, const char *text)
{
	for (const char *p = text; *p; p++) {
		switch (*p) {
		case '<':
			fputs("&lt;", out);
			break;
		case '>':
			fputs("&gt;", out);
			break;
		case '&':
			fputs("&amp;", out);
			break;
		case '"':
			fputs("&quot;", out);
			break;
		default:
			fputc(*p, out);
		}
	}
}

void tc_report_table_begin(FILE *out, const char *id, const char *const *headers, int n)
{
	fputs("<table", out);
	if (id) {
		fputs(" id=\"", out);
		tc_report_escape(out, id);
		fputc('"', out);
	}
	fputs("><thead><tr>", out);
	for (int i = 0; i < n; i++) {
		fputs("<th>", out);
		tc_report_escape(out, headers[i]);
		fputs("</th>", out);
	}
	fputs("</tr></thead><tbody>\n", out);
}

void tc_report_table_end(FILE *out)
{
	fputs("</tbody></table>\n", out);
}

static void cell(FILE *out, const char *cls, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));

static void cell(FILE *out, const char *cls, const char *fmt, ...)
{
	char buf[512];
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(buf, sizeof(buf), fmt, ap);
	va_end(ap);
	fprintf(out, "<td%s%s%s>", cls ? " class=\"" : "", cls ? cls : "", cls ? "\"" : "");
	tc_report_escape(out, buf);
	fputs("</td>", out);
}

static void num_cell(FILE *out, const char *cls, double v, int digits)
{
	if (isfinite(v))
		cell(out, cls, "%.*f", digits, v);
	else
		cell(out, cls, "—");
}

static void clock_text(char *buf, size_t n, double t)
{
	long s;

	if (!isfinite(t)) {
		snprintf(buf, n, "—");
		return;
	}
	s = lround(t);
	snprintf(buf, n, "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
}

const struct tc_session *tc_report_session(const struct tc_report *rep)
{
	return rep->s;
}

const struct tc_config *tc_report_config(const struct tc_report *rep)
{
	return rep->have_cfg ? &rep->cfg : NULL;
}

/* ---- the standard sections ------------------------------------------------------------------ */

static double session_end(const struct tc_session *s)
{
	return s->n ? s->time[s->n - 1] : 0;
}

static int count_kind(const struct tc_session *s, const char *kind, int faults)
{
	int n = 0;

	for (size_t i = 0; i < s->ne; i++) {
		int fault = strncmp(s->events[i].text, "sensor fault:", 13) == 0;
		if (strcmp(s->events[i].kind, kind) == 0 && (!faults || fault))
			n++;
	}
	return n;
}

static int sec_summary(struct tc_report *rep, FILE *out, void *ctx)
{
	const struct tc_session *s = rep->s;
	const struct tc_session_meta *m = &s->meta;
	char dur[32], twin[64] = "—";
	int faults = count_kind(s, "alarm", 1) + count_kind(s, "dropout", 1);

	(void)ctx;
	clock_text(dur, sizeof(dur), session_end(s));
	if (rep->have_cfg) {
		struct tc_twin_cfg tc;
		if (tc_twin_cfg_load(&tc, &rep->cfg) == 0)
			snprintf(twin, sizeof(twin), "%s", tc.model);
	}
	fputs("<table class=\"report-meta\"><tbody>\n", out);
	fputs("<tr><td>session</td>", out);
	cell(out, NULL, "%s", s->path);
	fputs("</tr>\n<tr><td>rig</td>", out);
	cell(out, NULL, "%s", m->rig);
	fputs("</tr>\n<tr><td>mixture</td>", out);
	cell(out, NULL, "%s", m->mixture);
	fputs("</tr>\n<tr><td>program</td>", out);
	if (rep->have_cfg)
		cell(out, NULL, "%s: hold %g °C %.1f h, %g °C/h to %g °C, hold %.1f h", m->program,
		     rep->cfg.program.initial_C, rep->cfg.program.initial_hold_s / 3600,
		     rep->cfg.program.ramp_C_per_s * 3600, rep->cfg.program.final_C,
		     rep->cfg.program.final_hold_s / 3600);
	else
		cell(out, NULL, "%s, final %g °C", m->program, m->final_C);
	fputs("</tr>\n<tr><td>recorded</td>", out);
	cell(out, NULL, "%s, %zu scans over %s, %zu chamber readings, %zu twin rows",
	     m->created_utc, s->n, dur, s->m, s->k);
	fputs("</tr>\n<tr><td>twin</td>", out);
	cell(out, NULL, "%s", twin);
	fputs("</tr>\n<tr><td>flags</td>", out);
	cell(out, count_kind(s, "deviation", 0) ? "err-big" : NULL,
	     "%d deviation flags, %d sensor faults", count_kind(s, "deviation", 0), faults);
	fputs("</tr>\n<tr><td>tcrig</td>", out);
	cell(out, NULL, "recorded by %s, report by %s", m->tcrig_version, TC_VERSION);
	fputs("</tr>\n</tbody></table>\n", out);
	if (s->truncated)
		fputs("<p class=\"err-big\">The session ends unevenly (the writer stopped "
		      "abruptly); its rows are cut to the shortest.</p>\n",
		      out);
	return 0;
}

/* The study's value (RIG.md Table 3) for a gauge, or NaN. */
static double study_value(const struct tc_report *rep, const char *specimen, const char *gauge,
			  int mean)
{
	const struct tc_reference_alpha *r;
	double fin;

	if (!rep->have_cfg)
		return NAN;
	r = &rep->cfg.mixture.ref;
	fin = rep->cfg.program.final_C;
	for (int k = 0; k < TC_N_INTERVALS; k++) {
		if (!(fabs(r->final_C[k] - fin) < 1e-6))
			continue;
		int fr = strcmp(specimen, "free") == 0, co = strcmp(specimen, "composite") == 0;
		const double *a = fr ? r->free_1_5 : co ? r->composite_1_5 : NULL;
		const double *b = fr ? r->free_3_5 : co ? r->composite_3_5 : NULL;
		if (strcmp(specimen, "R") == 0)
			return r->R[k];
		if (!a)
			return NAN;
		if (mean)
			return 0.5 * (a[k] + b[k]);
		if (strcmp(gauge, "1/5") == 0)
			return a[k];
		if (strcmp(gauge, "3/5") == 0)
			return b[k];
	}
	return NAN;
}

static void alpha_row(FILE *out, const char *specimen, const char *gauge, double meas,
		      double twin, double study, int digits, const char *id)
{
	double err = isfinite(meas) && isfinite(twin) && meas != 0 ? 100 * (twin - meas) / meas
								     : NAN;

	fprintf(out, "<tr%s%s%s>", id ? " id=\"" : "", id ? id : "", id ? "\"" : "");
	cell(out, NULL, "%s", specimen);
	cell(out, NULL, "%s", gauge);
	num_cell(out, "num measured", meas, digits);
	num_cell(out, "num twin", twin, digits);
	if (isfinite(err))
		cell(out, fabs(err) > 8.1 ? "num err-big" : "num", "%+.1f %%", err);
	else
		cell(out, "num", "—");
	num_cell(out, "num study", study, digits);
	fputs("</tr>\n", out);
}

static int sec_alpha(struct tc_report *rep, FILE *out, void *ctx)
{
	const struct tc_session *s = rep->s;
	char interval[64];
	const char *headers[6] = {"specimen", "gauge", NULL, "twin", "twin error", "study (RIG.md)"};
	static const char *const specs[] = {"free", "composite", "reference", "gravel"};

	(void)ctx;
	snprintf(interval, sizeof(interval), "measured %g → %g °C", rep->meas.T0, rep->meas.T1);
	headers[2] = interval;
	fputs("<p>Thermal contraction coefficient α in 10⁻⁶/°C at the end of the test, "
	      "α = (ε<sub>t</sub> − ε<sub>0</sub>)/(T<sub>t</sub> − T<sub>0</sub>) against each "
	      "gauge's temperature partner (means over the baseline before cooling and over its "
	      "last seconds); R = (α₁ − α₂)/α₁ from the free (α₁) and composite (α₂) beams' "
	      "means. The twin's values come from /twin the same way; its error is relative to the "
	      "measured value (the study's coupled model was within 8.1 %).</p>\n",
	      out);
	tc_report_table_begin(out, "alpha-table", headers, 6);
	for (size_t sp = 0; sp < TC_ARRAY_SIZE(specs); sp++) {
		int n = 0;
		for (int k = 0; k < s->ns; k++) {
			const struct tc_session_channel *c = &s->meta.ch[s->sidx[k]];
			const char *dash = strchr(c->name, '-');
			char id[64];

			if (strcmp(c->specimen, specs[sp]) != 0)
				continue;
			snprintf(id, sizeof(id), "alpha-%s", c->name);
			alpha_row(out, c->specimen, dash ? dash + 1 : c->name, rep->meas.alpha[k],
				  rep->twin.alpha[k], study_value(rep, c->specimen, dash ? dash + 1 : "", 0),
				  1, id);
			n++;
		}
		if (sp == 0 && n)
			alpha_row(out, "free", "mean", rep->meas.alpha_free, rep->twin.alpha_free,
				  study_value(rep, "free", "", 1), 1, "alpha-free-mean");
		if (sp == 1 && n)
			alpha_row(out, "composite", "mean", rep->meas.alpha_comp, rep->twin.alpha_comp,
				  study_value(rep, "composite", "", 1), 1, "alpha-composite-mean");
	}
	alpha_row(out, "R", "", rep->meas.R, rep->twin.R, study_value(rep, "R", "", 0), 3, "alpha-R");
	tc_report_table_end(out);
	return 0;
}

static int sec_plots(struct tc_report *rep, FILE *out, void *ctx)
{
	(void)rep;
	(void)ctx;
	fputs("<p>Measured (solid) and predicted (dashed) strain of every gauge, deviation flags "
	      "shaded and marked D, sensor faults marked F; the chamber's setpoint and air with the "
	      "specimen surfaces; α per gauge and R as they formed. Drag to zoom, double-click to "
	      "reset.</p>\n<div id=\"plots\" class=\"plots\"></div>\n",
	      out);
	return 0;
}

/* Reads "start X s, end Y s, peak P µε at T s" from a deviation event's text. */
static void parse_deviation(const char *text, double *start, double *end, double *peak)
{
	const char *p;

	*start = *end = *peak = NAN;
	if ((p = strstr(text, "start ")))
		*start = strtod(p + 6, NULL);
	if ((p = strstr(text, "end ")))
		*end = strtod(p + 4, NULL);
	if ((p = strstr(text, "peak ")))
		*peak = strtod(p + 5, NULL);
}

/* The twin's air input lost and restored (app_air.c): its predictions were degraded then and
 * raised no deviation flag, which the reader must know to read "no deviation flag". */
static void twin_input_table(const struct tc_session *s, FILE *out)
{
	static const char *const h[] = {"time", "what"};
	int n = 0;

	for (size_t i = 0; i < s->ne; i++)
		n += strncmp(s->events[i].text, "twin input", 10) == 0;
	if (!n)
		return;
	fputs("<h3>The twin's input</h3>\n<p id=\"twin-input-degraded\" class=\"err-big\">The "
	      "twin's air input was degraded: its predictions then come from another air source "
	      "(marked in /twin/input) and raise no deviation flag.</p>\n",
	      out);
	tc_report_table_begin(out, "twin-input", h, 2);
	for (size_t i = 0; i < s->ne; i++) {
		const struct tc_session_event *e = &s->events[i];
		char t[32];

		if (strncmp(e->text, "twin input", 10) != 0)
			continue;
		clock_text(t, sizeof(t), e->t);
		fputs("<tr class=\"ev-alarm\">", out);
		cell(out, NULL, "%s", t);
		cell(out, NULL, "%s", e->text);
		fputs("</tr>\n", out);
	}
	tc_report_table_end(out);
}

static int sec_deviations(struct tc_report *rep, FILE *out, void *ctx)
{
	const struct tc_session *s = rep->s;
	static const char *const h1[] = {"channel", "start", "end", "duration", "peak (µε)",
					 "details"};
	static const char *const h2[] = {"time", "kind", "channel", "what"};
	int n = 0, nf = 0;

	(void)ctx;
	fputs("<h3>Where twin and measurement part</h3>\n", out);
	for (size_t i = 0; i < s->ne; i++)
		n += strcmp(s->events[i].kind, "deviation") == 0;
	if (!n) {
		fputs("<p id=\"no-deviations\">No deviation flag: on every strain channel the residual "
		      "(measured − predicted) stayed within its band.</p>\n",
		      out);
	} else {
		tc_report_table_begin(out, "deviations", h1, 6);
		for (size_t i = 0; i < s->ne; i++) {
			const struct tc_session_event *e = &s->events[i];
			double a, b, pk;
			char ta[32], tb[32], td[32];
			const char *det;

			if (strcmp(e->kind, "deviation") != 0)
				continue;
			parse_deviation(e->text, &a, &b, &pk);
			clock_text(ta, sizeof(ta), a);
			clock_text(tb, sizeof(tb), b);
			clock_text(td, sizeof(td), b - a);
			det = strstr(e->text, "band ");
			fputs("<tr class=\"ev-deviation\">", out);
			cell(out, NULL, "%s", e->channel);
			cell(out, NULL, "%s", ta);
			cell(out, NULL, "%s", tb);
			cell(out, NULL, "%s", td);
			num_cell(out, "num", pk, 1);
			cell(out, NULL, "%s", det ? det : e->text);
			fputs("</tr>\n", out);
		}
		tc_report_table_end(out);
	}
	twin_input_table(s, out);
	fputs("<h3>Sensor faults (flagged apart: a broken gauge is not missing physics)</h3>\n", out);
	for (size_t i = 0; i < s->ne; i++)
		nf += strncmp(s->events[i].text, "sensor fault", 12) == 0;
	if (!nf) {
		fputs("<p id=\"no-faults\">No sensor fault.</p>\n", out);
		return 0;
	}
	tc_report_table_begin(out, "faults", h2, 4);
	for (size_t i = 0; i < s->ne; i++) {
		const struct tc_session_event *e = &s->events[i];
		char t[32];

		if (strncmp(e->text, "sensor fault", 12) != 0)
			continue;
		clock_text(t, sizeof(t), e->t);
		fputs("<tr class=\"ev-alarm\">", out);
		cell(out, NULL, "%s", t);
		cell(out, NULL, "%s", e->kind);
		cell(out, NULL, "%s", e->channel);
		cell(out, NULL, "%s", e->text);
		fputs("</tr>\n", out);
	}
	tc_report_table_end(out);
	return 0;
}

static int sec_events(struct tc_report *rep, FILE *out, void *ctx)
{
	const struct tc_session *s = rep->s;
	static const char *const h[] = {"time", "s", "kind", "channel", "text"};

	(void)ctx;
	tc_report_table_begin(out, "events", h, 5);
	for (size_t i = 0; i < s->ne; i++) {
		const struct tc_session_event *e = &s->events[i];
		char t[32];

		clock_text(t, sizeof(t), e->t);
		fprintf(out, "<tr class=\"ev-%s\">", e->kind);
		cell(out, NULL, "%s", t);
		cell(out, "num", "%.1f", e->t);
		cell(out, NULL, "%s", e->kind);
		cell(out, NULL, "%s", e->channel);
		cell(out, NULL, "%s", e->text);
		fputs("</tr>\n", out);
	}
	tc_report_table_end(out);
	return 0;
}

/* ---- the report ------------------------------------------------------------------------------ */

int tc_report_create(struct tc_report **out, const char *path)
{
	struct tc_report *rep = calloc(1, sizeof(*rep));
	int rc;

	if (!rep)
		return tc_err(-ENOMEM, "out of memory");
	rc = tc_session_read(path, &rep->s);
	if (rc < 0) {
		free(rep);
		return rc;
	}
	if (rep->s->config[0] && tc_config_load_text(&rep->cfg, rep->s->config, path) == 0)
		rep->have_cfg = 1;
	else
		tc_warn("%s: its /config does not load (%s); the report goes without it", path,
			tc_err_msg());
	tc_session_alpha(rep->s, tc_report_config(rep), 0, &rep->meas);
	tc_session_alpha(rep->s, tc_report_config(rep), 1, &rep->twin);
	*out = rep;
	return 0;
}

int tc_report_add_section(struct tc_report *rep, const char *id, const char *title,
			  tc_report_render_fn fn, void *ctx)
{
	struct section *sc;

	if (rep->nsec == MAX_SECTIONS)
		return tc_err(-ENOSPC, "report: more than %d sections", MAX_SECTIONS);
	sc = &rep->sec[rep->nsec++];
	tc_strlcpy(sc->id, id, sizeof(sc->id));
	tc_strlcpy(sc->title, title, sizeof(sc->title));
	sc->fn = fn;
	sc->ctx = ctx;
	return 0;
}

int tc_report_add_standard(struct tc_report *rep)
{
	int rc;

	if ((rc = tc_report_add_section(rep, "summary", "Summary", sec_summary, NULL)) < 0 ||
	    (rc = tc_report_add_section(rep, "alpha", "Thermal contraction coefficient and "
						     "restraint (RIG.md Table 3)",
					sec_alpha, NULL)) < 0 ||
	    (rc = tc_report_add_section(rep, "plots", "Strains, temperatures, α and R", sec_plots,
					NULL)) < 0 ||
	    (rc = tc_report_add_section(rep, "deviations", "Deviation flags and sensor faults",
					sec_deviations, NULL)) < 0 ||
	    (rc = tc_report_add_section(rep, "events", "Events", sec_events, NULL)) < 0)
		return rc;
	return 0;
}

/* The data the plots need, inlined as JSON (every k-th row: at most REPORT_ROWS). */
static int write_data(struct tc_report *rep, FILE *out)
{
	struct tc_monitor_layout lay;
	double *rows = NULL;
	size_t n = 0, stride;
	int rc = tc_session_rows(rep->s, tc_report_config(rep), &lay, &rows, &n);
	int cols = tc_monitor_cols(&lay);

	if (rc < 0)
		return rc;
	stride = n > REPORT_ROWS ? (n + REPORT_ROWS - 1) / REPORT_ROWS : 1;
	fputs("<script type=\"application/json\" id=\"tc-data\">{", out);
	tc_json_layout(out, &lay);
	fputs(",\"rows\":[", out);
	for (size_t i = 0; i < n; i += stride) {
		if (i)
			fputc(',', out);
		tc_json_row(out, rows + i * (size_t)cols, cols);
	}
	if (n && (n - 1) % stride) {
		fputc(',', out);
		tc_json_row(out, rows + (n - 1) * (size_t)cols, cols);
	}
	fputs("],\"events\":[", out);
	for (size_t i = 0; i < rep->s->ne; i++) {
		const struct tc_session_event *e = &rep->s->events[i];
		if (i)
			fputc(',', out);
		tc_json_event(out, e->t, e->kind, e->channel, e->value, e->text);
	}
	fputs("]}</script>\n", out);
	free(rows);
	return 0;
}

/* The last event of a kind ("phase", "operator"), or NULL. */
static const struct tc_session_event *last_event(const struct tc_session *s, const char *kind)
{
	for (size_t i = s->ne; i-- > 0;)
		if (strcmp(s->events[i].kind, kind) == 0)
			return &s->events[i];
	return NULL;
}

/* Whether the test ran to its end and was recorded whole; if not, what the reader must know
 * before any number, at the top of the report. */
static void write_unfinished(FILE *out, const struct tc_session *s)
{
	const struct tc_session_event *ph = last_event(s, "phase");
	const struct tc_session_event *op = last_event(s, "operator");
	int done = ph && strcmp(ph->text, "done") == 0;

	if (done && s->complete != 0 && !s->truncated)
		return;
	fputs("<div class=\"card wide err-big\" id=\"unfinished\"><p>This test did not finish", out);
	if (s->complete == 0) {
		fputs(": the recording is incomplete (", out);
		tc_report_escape(out, s->incomplete_reason);
		fputs(")", out);
	}
	fputs(".</p>\n<p>", out);
	if (!done && ph)
		fprintf(out, "Its program stops in phase %s, reached at %.0f s, after %.2f h of "
			     "recorded scans.", ph->text, ph->t, s->n ? s->time[s->n - 1] / 3600 : 0.0);
	else if (!done)
		fputs("It records no phase of its program.", out);
	else
		fputs("Its program reached its end.", out);
	if (!done && op) {
		fputs(" The operator's last action: ", out);
		tc_report_escape(out, op->text);
		fputs(".", out);
	}
	if (s->truncated)
		fputs(" Its rows end unevenly (the writer stopped abruptly) and are cut to the "
		      "shortest.",
		      out);
	fputs(" The numbers below are of the part recorded, not of a whole test.</p></div>\n", out);
}

int tc_report_write(struct tc_report *rep, const char *path)
{
	char tmp[TC_PATH_LEN + 32];
	FILE *out;
	int rc;

	if ((rc = tc_web_load_dygraphs()) < 0)
		return rc;
	out = tc_output_create_temp(path, tmp, sizeof(tmp));
	if (!out)
		return -EIO;
	fputs("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
	      "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>",
	      out);
	tc_report_escape(out, "tcrig report: ");
	tc_report_escape(out, rep->s->path);
	fputs("</title>\n", out);
	tc_web_inline(out, "style", "dygraph.min.css");
	tc_web_inline(out, "style", "style.css");
	fputs("</head>\n<body class=\"report\">\n<header class=\"top\"><h1>tcrig report <span "
	      "class=\"source\">",
	      out);
	tc_report_escape(out, rep->s->meta.mixture);
	fprintf(out, ", %g → %g °C, ", rep->meas.T0, rep->meas.T1);
	tc_report_escape(out, rep->s->path);
	fputs("</span></h1></header>\n<main>\n", out);
	write_unfinished(out, rep->s);
	for (int i = 0; i < rep->nsec; i++) {
		struct section *sc = &rep->sec[i];

		fputs("<section class=\"card wide\" id=\"sec-", out);
		tc_report_escape(out, sc->id);
		fputs("\">\n<h2>", out);
		tc_report_escape(out, sc->title);
		fputs("</h2>\n", out);
		rc = sc->fn(rep, out, sc->ctx);
		if (rc < 0) {
			fclose(out);
			remove(tmp);
			return tc_err_prefix(rc, "report section \"%s\"", sc->id);
		}
		fputs("</section>\n", out);
	}
	fputs("</main>\n", out);
	rc = write_data(rep, out);
	tc_web_inline(out, "script", "dygraph.min.js");
	tc_web_inline(out, "script", "plots.js");
	fputs("<script>\n(function () {\n"
	      "\tvar el = document.getElementById(\"plots\");\n"
	      "\tif (!el) return;\n"
	      "\tvar d = JSON.parse(document.getElementById(\"tc-data\").textContent);\n"
	      "\tTcPlots.build(el, TcPlots.model(d));\n"
	      "\tdocument.body.setAttribute(\"data-ready\", \"1\");\n"
	      "})();\n</script>\n</body>\n</html>\n",
	      out);
	if (ferror(out) || rc < 0) {
		fclose(out);
		remove(tmp);
		return rc < 0 ? rc : tc_err(-EIO, "%s: write failed", tmp);
	}
	if (fclose(out) != 0) {
		rc = tc_err(-errno, "%s: cannot write: %s", path, strerror(errno));
		remove(tmp);
		return rc;
	}
	if ((rc = tc_output_commit(tmp, path, 1)) < 0)
		remove(tmp);
	return rc;
}

void tc_report_free(struct tc_report *rep)
{
	if (!rep)
		return;
	tc_session_free(rep->s);
	if (rep->have_cfg)
		tc_config_free(&rep->cfg);
	free(rep);
}

/* ---- the command ------------------------------------------------------------------------------ */

static void usage(FILE *f)
{
	fprintf(f, "usage: tcrig report SESSION.h5 -o report.html [--force]\n"
		   "Writes one self-contained HTML file (it opens offline): the summary, α per gauge,\n"
		   "the beams' means and R measured and predicted by the twin (RIG.md Table 3), the\n"
		   "plots, the deviation flags, the sensor faults and the events. A test that did\n"
		   "not finish says so at the top. An existing report.html is replaced only with\n"
		   "--force.\n");
}

int tc_cmd_report(int argc, char **argv)
{
	static const struct option lo[] = {{"help", no_argument, NULL, 'h'},
					   {"force", no_argument, NULL, 'F'},
					   {NULL, 0, NULL, 0}};
	const char *outp = NULL;
	struct tc_report *rep;
	int c, rc, force = 0, exists;

	optind = 1;
	while ((c = getopt_long(argc, argv, "o:h", lo, NULL)) != -1) {
		if (c == 'o') {
			outp = optarg;
		} else if (c == 'F') {
			force = 1;
		} else if (c == 'h') {
			usage(stdout);
			return 0;
		} else {
			usage(stderr);
			return 2;
		}
	}
	if (optind + 1 != argc || !outp) {
		usage(stderr);
		fprintf(stderr, "tcrig: report: expected a session file and -o report.html\n");
		return 2;
	}
	if (tc_output_check(outp, force, &exists) < 0) {
		fprintf(stderr, "tcrig: %s\n", tc_err_msg());
		return 2;
	}
	rc = tc_report_create(&rep, argv[optind]);
	if (rc < 0) {
		fprintf(stderr, "tcrig: %s\n", tc_err_msg());
		return 2;
	}
	rc = tc_report_add_standard(rep);
	if (rc >= 0)
		rc = tc_report_write(rep, outp);
	if (rc < 0)
		fprintf(stderr, "tcrig: %s\n", tc_err_msg());
	else if (rep->s->complete == 0)
		fprintf(stderr, "tcrig: %s: report of %s, whose recording is incomplete (%s)\n",
			outp, argv[optind], rep->s->incomplete_reason);
	else
		fprintf(stderr, "tcrig: %s: report of %s\n", outp, argv[optind]);
	tc_report_free(rep);
	return rc < 0 ? 2 : 0;
}
