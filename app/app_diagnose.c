/*
 * app_diagnose.c - `tcrig diagnose SESSION.h5`: where the twin fails on a session, what the
 * residual looks like, which missing effect explains it, and the error history of the session's
 * diagnoses (DESIGN.md "Diagnosis"). The engine is twin/diagnose.h; this file is the command:
 * its text and JSON output, the history kept beside the session (SESSION.h5.diagnosis.json),
 * and the report's diagnosis sections (`--report out.html`).
 */
#include "app.h"
#include "app_watch.h"
#include "../twin/diagnose.h"
#include "../twin/twin_effects.h"

#include <getopt.h>
#include <jansson.h>
#include <libgen.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define HISTORY_FORMAT "tcrig-diagnosis-history 1"
#define PLOT_POINTS 1500
#define UNEXPLAINED_X_NOISE 1.5 /* above this, the library does not explain the residual */

static const char *const phase_names[TC_DIAG_N_PHASES] = {"initial_hold", "ramp", "final_hold"};

struct diag_args {
	const char *session, *report, *history, *propose;
	int json, force;
	struct tc_diag_opts o;
};

/* What a run of the command knows besides the engine's result: α, the history. */
struct diag_view {
	const struct tc_diagnosis *d;
	struct tc_config cfg; /* the session's */
	int have_cfg;
	double alpha_meas[TC_MAX_CH], alpha_pred[TC_MAX_CH]; /* per problem channel */
	double R_meas, R_pred;
	json_t *history; /* array of runs, the current one last */
	char history_path[TC_PATH_LEN + 32];
	char history_note[3 * TC_PATH_LEN + 512];
	char incomplete[512]; /* why the session is not a whole test; "" when it is */
};

static json_t *proposal_json(const struct tc_diag_proposal *pr);
static void print_proposal(FILE *out, const struct tc_diag_proposal *pr);

static void usage(FILE *f)
{
	fprintf(f,
		"usage: tcrig diagnose SESSION.h5 [-c twin.conf] [--effects a,b] [--json]\n"
		"                      [--report out.html] [--gravel dem|linear|mc] [--step S]\n"
		"                      [--window S] [--fd-zone MM] [--propose FILE.conf]\n"
		"                      [--quiet] [--force]\n\n"
		"Runs the twin on the session's own chamber history and reports where it fails\n"
		"(channel, phase, temperature band, worst windows), what the residual looks like,\n"
		"which effect not enabled explains it (each fitted, ranked by the residual it\n"
		"removes and by ΔBIC; nothing is named when nothing pays), sensor faults, and the\n"
		"error of every earlier diagnosis of the session (SESSION.h5.diagnosis.json).\n"
		"  -c FILE         the twin's configuration (default: the twin.conf the session\n"
		"                  carries, else twin.conf beside the default rig)\n"
		"  --effects a,b   enable these effects and calibrate their parameters to the session\n"
		"  --json          one JSON object (DESIGN.md \"Diagnosis\")\n"
		"  --report FILE   the session's report with the diagnosis's sections (an existing\n"
		"                  FILE is refused unless --force)\n"
		"  --propose FILE  simulate the two leading candidates on programs the chamber can\n"
		"                  run and write the one where they part most to FILE, a program\n"
		"                  file to run next (rig.conf's program = \"FILE\"; an existing\n"
		"                  FILE is refused unless --force)\n"
		"  --force         replace an existing --report or --propose FILE\n"
		"  --gravel G      the twin's gravel model for this diagnosis\n"
		"  --step S        use a sample every S seconds of the session (default 10)\n"
		"  --window S      length of the worst windows reported (default 900)\n"
		"  --history FILE  the error history (default SESSION.h5.diagnosis.json)\n"
		"  --fd-zone MM    zone size of the twin the sensitivities are taken on (default\n"
		"                  12.5 when the twin's zones are finer; 0: the twin itself)\n"
		"  --quiet         no progress on stderr\n"
		"Exit 0; 1 when the session is not a whole test (its recording incomplete, or it\n"
		"ends before its program does: said at the top of the output and of the report);\n"
		"2 on an error.\n");
}

static int parse_number(const char *opt, const char *s, double lo, double *out)
{
	char *end;
	double v = strtod(s, &end);

	if (end == s || *end || !(v >= lo) || !isfinite(v))
		return tc_err(-EINVAL, "%s %s: expected a finite number of at least %g", opt, s,
			      lo);
	*out = v;
	return 0;
}

static int parse_args(int argc, char **argv, struct diag_args *a)
{
	static const struct option lo[] = {
		{"effects", required_argument, NULL, 'e'}, {"json", no_argument, NULL, 'j'},
		{"report", required_argument, NULL, 'r'},  {"gravel", required_argument, NULL, 'g'},
		{"step", required_argument, NULL, 's'},	   {"window", required_argument, NULL, 'w'},
		{"history", required_argument, NULL, 'H'}, {"quiet", no_argument, NULL, 'q'},
		{"fd-zone", required_argument, NULL, 'z'}, {"force", no_argument, NULL, 'F'},
		{"propose", required_argument, NULL, 'P'}, {"help", no_argument, NULL, 'h'},
		{NULL, 0, NULL, 0}};
	int c, rc;

	memset(a, 0, sizeof(*a));
	a->o.log = stderr;
	optind = 1;
	while ((c = getopt_long(argc, argv, "c:h", lo, NULL)) != -1) {
		switch (c) {
		case 'c':
			a->o.twin_config = optarg;
			break;
		case 'e':
			a->o.effects = optarg;
			break;
		case 'j':
			a->json = 1;
			break;
		case 'r':
			a->report = optarg;
			break;
		case 'g':
			a->o.gravel = optarg;
			break;
		case 's':
			if ((rc = parse_number("--step", optarg, 1, &a->o.step_s)) < 0)
				return rc;
			break;
		case 'w':
			if ((rc = parse_number("--window", optarg, 60, &a->o.window_s)) < 0)
				return rc;
			break;
		case 'H':
			a->history = optarg;
			break;
		case 'z':
			if ((rc = parse_number("--fd-zone", optarg, 0, &a->o.fd_zone_mm)) < 0)
				return rc;
			if (a->o.fd_zone_mm == 0)
				a->o.fd_zone_mm = -1; /* the twin itself */
			break;
		case 'q':
			a->o.quiet = 1;
			break;
		case 'F':
			a->force = 1;
			break;
		case 'P':
			a->propose = optarg;
			a->o.propose = 1;
			break;
		case 'h':
			usage(stdout);
			return 1;
		default:
			usage(stderr);
			return tc_err(-EINVAL, "diagnose: bad usage");
		}
	}
	if (optind >= argc)
		return tc_err(-EINVAL, "diagnose: which session? (tcrig diagnose SESSION.h5)");
	a->session = argv[optind++];
	if (optind < argc)
		return tc_err(-EINVAL, "diagnose: unexpected argument \"%s\"", argv[optind]);
	return 0;
}

/* twin.conf beside the default rig file: for a session that carries none. */
static const char *default_twin_config(char *buf, size_t n)
{
	char tmp[TC_PATH_LEN];

	tc_strlcpy(tmp, tc_default_config(), sizeof(tmp));
	snprintf(buf, n, "%s/twin.conf", dirname(tmp));
	return buf;
}

/* Why a session is not a whole test, in why[n]; "" when it is one. done: its program reached
 * its "done" phase. */
static void incomplete_reason(const struct tc_session *s, int done, char *why, size_t n)
{
	why[0] = 0;
	if (s->complete == 0)
		snprintf(why, n, "the recording is incomplete (%s); diagnosed on the %zu scans it "
				 "holds",
			 s->incomplete_reason, s->n);
	else if (s->truncated)
		snprintf(why, n, "its datasets disagree in length (%s); diagnosed on the %zu scans "
				 "they have in common",
			 s->uneven, s->n);
	else if (!done)
		snprintf(why, n, "the recording ends at %.0f s, before its program's end (no "
				 "\"done\" phase)",
			 s->n ? s->time[s->n - 1] : 0.0);
	for (size_t i = s->ne; why[0] && !done && i-- > 0;) {
		if (strcmp(s->events[i].kind, "operator") == 0) {
			size_t len = strlen(why);
			snprintf(why + len, n - len, "; the operator's last action: %s",
				 s->events[i].text);
			break;
		}
	}
}

/*
 * Which twin.conf the diagnosis runs with, said once on stderr when it is not the session's:
 * -c FILE when given; else the copy the session carries (its /config's files.twin: the twin it
 * ran with); else (a session recorded before sessions kept it) twin.conf beside the default
 * rig. Also finds whether the session is incomplete (marked so by its writer, its datasets
 * of different lengths, or a recording that ends before its program) and puts why in
 * why[nw] ("" when it is a whole test). Returns what o->twin_config should be (NULL: the
 * session's own).
 */
static const char *choose_twin_config(const char *session, const char *given, char *buf, size_t n,
				      char *why, size_t nw)
{
	struct tc_session *s = NULL;
	struct tc_config cfg;
	const char *path = NULL, *text;
	char label[TC_PATH_LEN + 16];
	int carried = 0, done = 0;

	if (tc_session_read(session, &s) < 0)
		return given ? given : default_twin_config(buf, n); /* the engine says why */
	snprintf(label, sizeof(label), "%s:/config", session);
	if (s->config[0] && tc_config_load_text(&cfg, s->config, label) == 0) {
		carried = tc_config_file(&cfg, "twin", &path, &text) == 0;
		if (carried && given)
			fprintf(stderr,
				"tcrig: diagnose: the twin is -c %s, not the twin.conf the session "
				"carries (from %s)\n",
				given, path);
		tc_config_free(&cfg);
	} else {
		tc_err_clear();
	}
	for (size_t i = 0; i < s->ne; i++)
		done |= strcmp(s->events[i].kind, "phase") == 0 &&
			strcmp(s->events[i].text, "done") == 0;
	incomplete_reason(s, done, why, nw);
	if (why[0])
		fprintf(stderr, "tcrig: diagnose: %s: incomplete: %s\n", session, why);
	tc_session_free(s);
	if (given || carried)
		return given;
	default_twin_config(buf, n);
	fprintf(stderr, "tcrig: diagnose: %s carries no twin.conf (recorded before sessions kept "
			"it): the twin is %s\n",
		session, buf);
	return buf;
}

/* ---- α and R, measured and predicted --------------------------------------------------------- */

/* Mean of v over [a, b) of the problem's times (NaN if no sample). */
static double mean_over(const struct tc_diag_problem *p, const double *v, double a, double b)
{
	double s = 0;
	int n = 0;

	for (size_t i = 0; i < p->n; i++)
		if (p->t[i] >= a && p->t[i] < b && isfinite(v[i]))
			s += v[i], n++;
	return n ? s / n : NAN;
}

/* α of each strain channel over the cooling (10 min before the ramp against the last 10 min of
 * the final hold), from the measured strain and from the twin's, both against the measured
 * temperature of the gauge's partner sensor; R from the free and composite means. */
static void compute_alpha(struct diag_view *v)
{
	const struct tc_diag_problem *p = &v->d->prob;
	double t_end = -INFINITY, win = 600, fm = 0, fp = 0, cm = 0, cp = 0;
	int nf = 0, nc = 0;

	for (size_t i = 0; i < p->n; i++)
		if (p->phase[i] <= 2 && p->t[i] > t_end)
			t_end = p->t[i];
	for (int k = 0; k < p->nch; k++) {
		const struct tc_diag_channel *ch = &p->ch[k];
		double T0, T1;

		v->alpha_meas[k] = v->alpha_pred[k] = NAN;
		if (!ch->is_strain || ch->fault)
			continue;
		T0 = mean_over(p, ch->T, p->t_cool - win, p->t_cool);
		T1 = mean_over(p, ch->T, t_end - win, t_end + 1);
		if (!(fabs(T1 - T0) > 1))
			continue;
		v->alpha_meas[k] = (mean_over(p, ch->meas, t_end - win, t_end + 1) -
				    mean_over(p, ch->meas, p->t_cool - win, p->t_cool)) /
				   (T1 - T0);
		v->alpha_pred[k] = (mean_over(p, ch->pred, t_end - win, t_end + 1) -
				    mean_over(p, ch->pred, p->t_cool - win, p->t_cool)) /
				   (T1 - T0);
		if (!isfinite(v->alpha_meas[k]) || !isfinite(v->alpha_pred[k]))
			continue;
		if (strcmp(ch->specimen, "free") == 0)
			fm += v->alpha_meas[k], fp += v->alpha_pred[k], nf++;
		else if (strcmp(ch->specimen, "composite") == 0)
			cm += v->alpha_meas[k], cp += v->alpha_pred[k], nc++;
	}
	v->R_meas = v->R_pred = NAN;
	if (nf && nc) {
		v->R_meas = (fm / nf - cm / nc) / (fm / nf);
		v->R_pred = (fp / nf - cp / nc) / (fp / nf);
	}
}

/* ---- JSON ---------------------------------------------------------------------------------- */

static json_t *num(double v)
{
	return isfinite(v) ? json_real(v) : json_null();
}

static json_t *list_json(const char *csv)
{
	json_t *a = json_array();
	char buf[512], *save = NULL;

	tc_strlcpy(buf, csv ? csv : "", sizeof(buf));
	for (char *t = strtok_r(buf, ", ", &save); t; t = strtok_r(NULL, ", ", &save))
		json_array_append_new(a, json_string(t));
	return a;
}

/* An effect's parameters as {name: value}: those fitted (fitted[] set) or all. */
static json_t *params_json(const char *effect, const double *p, const int *pidx, int q)
{
	const struct tc_effect_ops *o = tc_effect_find(effect);
	json_t *obj = json_object();

	if (!o)
		return obj;
	for (int j = 0; j < (pidx ? q : o->nparam); j++) {
		int k = pidx ? pidx[j] : j;
		json_object_set_new(obj, o->param[k].name, num(p[k]));
	}
	return obj;
}

static json_t *channels_json(const struct diag_view *v)
{
	const struct tc_diagnosis *d = v->d;
	json_t *o = json_object();

	for (int k = 0; k < d->prob.nch; k++) {
		const struct tc_diag_channel *ch = &d->prob.ch[k];
		json_t *c = json_object(), *ph = json_object();

		json_object_set_new(c, "unit", json_string(ch->is_strain ? "µε" : "°C"));
		json_object_set_new(c, "rmse", num(d->where.rmse[k]));
		json_object_set_new(c, "noise", num(ch->sigma));
		for (int i = 0; i < TC_DIAG_N_PHASES; i++)
			json_object_set_new(ph, phase_names[i], num(d->where.rmse_phase[k][i]));
		json_object_set_new(c, "phases", ph);
		if (ch->is_strain) {
			json_object_set_new(c, "alpha_measured", num(v->alpha_meas[k]));
			json_object_set_new(c, "alpha_predicted", num(v->alpha_pred[k]));
		}
		json_object_set_new(c, "fault", json_boolean(ch->fault));
		json_object_set_new(o, ch->name, c);
	}
	return o;
}

/* Per phase: the strain RMSE over the strain channels and the temperature RMSE. */
static void phase_rmse(const struct tc_diagnosis *d, int ph, double *ue, double *C)
{
	double s = 0, t = 0;
	int ns = 0, nt = 0;

	for (int k = 0; k < d->prob.nch; k++) {
		double r = d->where.rmse_phase[k][ph];

		if (!isfinite(r) || d->prob.ch[k].fault)
			continue;
		if (d->prob.ch[k].is_strain)
			s += r * r, ns++;
		else
			t += r * r, nt++;
	}
	*ue = ns ? sqrt(s / ns) : NAN;
	*C = nt ? sqrt(t / nt) : NAN;
}

static json_t *phases_json(const struct tc_diagnosis *d)
{
	json_t *o = json_object();

	for (int i = 0; i < TC_DIAG_N_PHASES; i++) {
		json_t *p = json_object();
		double ue, C;

		phase_rmse(d, i, &ue, &C);
		json_object_set_new(p, "rmse_ue", num(ue));
		json_object_set_new(p, "rmse_C", num(C));
		json_object_set_new(o, phase_names[i], p);
	}
	return o;
}

static json_t *bands_json(const struct tc_diagnosis *d)
{
	json_t *a = json_array();

	for (int b = 0; b < d->where.nbands; b++) {
		const struct tc_diag_band *bd = &d->where.band[b];
		json_t *o = json_object(), *r = json_object();

		json_object_set_new(o, "T_C", json_pack("[ff]", bd->T_lo, bd->T_hi));
		for (int k = 0; k < d->prob.nch; k++)
			if (isfinite(bd->rmse[k]))
				json_object_set_new(r, d->prob.ch[k].name, json_real(bd->rmse[k]));
		json_object_set_new(o, "rmse", r);
		json_array_append_new(a, o);
	}
	return a;
}

static json_t *failures_json(const struct tc_diagnosis *d)
{
	json_t *a = json_array();

	for (int i = 0; i < d->where.nfail; i++) {
		const struct tc_diag_failure *f = &d->where.fail[i];
		const struct tc_diag_channel *ch = &d->prob.ch[f->channel];
		json_t *o = json_object();

		json_object_set_new(o, "channel", json_string(ch->name));
		json_object_set_new(o, "t_start_s", json_real(f->t_start));
		json_object_set_new(o, "t_end_s", json_real(f->t_end));
		json_object_set_new(o, "phase", json_string(f->phase >= 0 && f->phase < 3
								    ? phase_names[f->phase]
								    : "done"));
		json_object_set_new(o, "T_C", json_pack("[ff]", f->T_lo, f->T_hi));
		json_object_set_new(o, ch->is_strain ? "rmse_ue" : "rmse_C", json_real(f->rmse));
		json_array_append_new(a, o);
	}
	return a;
}

static json_t *signatures_json(const struct tc_diagnosis *d)
{
	const struct tc_diag_signature *s = &d->sig;
	json_t *o = json_object(), *a = json_array();

	for (int i = 0; i < s->nshapes; i++) {
		json_t *sh = json_object();

		json_object_set_new(sh, "shape", json_string(s->shape[i].name));
		json_object_set_new(sh, "explained", num(s->shape[i].explained));
		json_object_set_new(sh, "param", num(s->shape[i].param));
		json_object_set_new(sh, "text", json_string(s->shape[i].text));
		json_array_append_new(a, sh);
	}
	json_object_set_new(o, "shapes", a);
	json_object_set_new(o, "composite_share", num(s->composite_share));
	json_object_set_new(o, "free_share", num(s->free_share));
	json_object_set_new(o, "depth_ratio_free", num(s->depth_ratio_free));
	json_object_set_new(o, "depth_ratio_composite", num(s->depth_ratio_composite));
	json_object_set_new(o, "temperature_rmse_C", num(s->temperature_rmse_C));
	return o;
}

/* A candidate's plausibility checks (diagnose.h, step 5): each rule, the cell it looked at,
 * the change the candidate makes and the residual there (noise σ, RMS), what it takes of it. */
static json_t *checks_json(const struct tc_diag_candidate *c)
{
	json_t *a = json_array();

	for (int k = 0; k < c->nchecks; k++) {
		const struct tc_diag_check *ck = &c->check[k];
		json_t *o = json_object();

		json_object_set_new(o, "rule", json_string(ck->rule));
		json_object_set_new(o, "where", json_string(ck->where));
		json_object_set_new(o, "predicted_sigma", num(ck->predicted));
		json_object_set_new(o, "residual_sigma", num(ck->residual));
		json_object_set_new(o, "explained", num(ck->explained));
		json_object_set_new(o, "aligned", num(ck->aligned));
		json_object_set_new(o, "passed", json_boolean(ck->passed));
		json_array_append_new(a, o);
	}
	return a;
}

static json_t *candidates_json(const struct tc_diagnosis *d)
{
	json_t *a = json_array();

	for (int i = 0; i < d->ncand; i++) {
		const struct tc_diag_candidate *c = &d->cand[i];
		json_t *o = json_object();

		json_object_set_new(o, "rank", json_integer(i + 1));
		json_object_set_new(o, "effect", json_string(c->effect));
		json_object_set_new(o, "explained", num(c->explained));
		json_object_set_new(o, "delta_bic", num(c->delta_bic));
		json_object_set_new(o, "params", params_json(c->effect, c->p, c->pidx, c->q));
		json_object_set_new(o, "confounded_with", list_json(c->confounded_with));
		json_object_set_new(o, "refitted", json_boolean(c->refitted));
		json_object_set_new(o, "at_bound", json_boolean(c->at_bound));
		json_object_set_new(o, "missing", json_boolean(c->accepted));
		json_object_set_new(o, "rmse_ue", num(c->rmse_ue));
		json_object_set_new(o, "plausible", json_boolean(c->plausible));
		json_object_set_new(o, "checks", checks_json(c));
		json_array_append_new(a, o);
	}
	return a;
}

static json_t *faults_json(const struct tc_diagnosis *d)
{
	json_t *a = json_array();

	for (int k = 0; k < d->prob.nch; k++)
		if (d->prob.ch[k].fault)
			json_array_append_new(a, json_pack("{s:s,s:s}", "channel", d->prob.ch[k].name,
							   "what", d->prob.ch[k].fault_text));
	return a;
}

static json_t *calibrated_json(const struct tc_diagnosis *d)
{
	json_t *o = json_object();

	for (int e = 0; e < d->ncal; e++)
		json_object_set_new(o, d->cal_effect[e], params_json(d->cal_effect[e], d->cal_p[e],
								      NULL, 0));
	return o;
}

/* What the library's effects cannot explain: with every effect concluded missing enabled, the
 * strain error still well above the noise. */
static int outside_library(const struct tc_diagnosis *d)
{
	return isfinite(d->rmse_ue_missing) && isfinite(d->noise_ue) &&
	       d->rmse_ue_missing > UNEXPLAINED_X_NOISE * d->noise_ue;
}

static json_t *diagnosis_json(const struct diag_view *v)
{
	const struct tc_diagnosis *d = v->d;
	json_t *o = json_object(), *miss = json_array(), *tw = json_object();

	json_object_set_new(o, "session", json_string(d->session));
	json_object_set_new(o, "incomplete",
			    v->incomplete[0] ? json_string(v->incomplete) : json_null());
	json_object_set_new(tw, "gravel", json_string(d->gravel));
	json_object_set_new(tw, "effects", list_json(d->enabled));
	json_object_set_new(tw, "calibrated", calibrated_json(d));
	json_object_set_new(o, "twin", tw);
	json_object_set_new(o, "rmse_ue", num(d->rmse_ue));
	json_object_set_new(o, "rmse_C", num(d->rmse_C));
	json_object_set_new(o, "noise_ue", num(d->noise_ue));
	json_object_set_new(o, "channels", channels_json(v));
	json_object_set_new(o, "phases", phases_json(d));
	json_object_set_new(o, "bands", bands_json(d));
	json_object_set_new(o, "failures", failures_json(d));
	json_object_set_new(o, "R", json_pack("{s:o,s:o}", "measured", num(v->R_meas), "predicted",
					      num(v->R_pred)));
	json_object_set_new(o, "signatures", signatures_json(d));
	json_object_set_new(o, "candidates", candidates_json(d));
	for (int i = 0; i < d->nmissing; i++)
		json_array_append_new(miss, json_string(d->cand[d->missing[i]].effect));
	json_object_set_new(o, "missing", miss);
	json_object_set_new(o, "rmse_ue_with_missing", num(d->rmse_ue_missing));
	json_object_set_new(o, "outside_library", json_boolean(outside_library(d)));
	json_object_set_new(o, "sensor_faults", faults_json(d));
	if (d->proposal.a[0] || d->proposal.why_not[0])
		json_object_set_new(o, "proposal", proposal_json(&d->proposal));
	json_object_set_new(o, "history", json_incref(v->history));
	json_object_set_new(o, "autocorrelation", num(d->rho));
	json_object_set_new(o, "n_eff", num(d->n_eff));
	json_object_set_new(o, "twin_runs", json_integer(d->runs));
	json_object_set_new(o, "twin_runs_fd", json_integer(d->runs_fd));
	json_object_set_new(o, "fd_zone_mm", num(d->fd_zone_mm));
	json_object_set_new(o, "wall_s", num(d->wall_s));
	return o;
}

/* ---- the history beside the session ------------------------------------------------------- */

static json_t *history_row(const struct tc_diagnosis *d)
{
	char when[32];
	time_t now = time(NULL);
	struct tm tm;
	json_t *miss = json_array();

	gmtime_r(&now, &tm);
	strftime(when, sizeof(when), "%Y-%m-%dT%H:%M:%SZ", &tm);
	for (int i = 0; i < d->nmissing; i++)
		json_array_append_new(miss, json_string(d->cand[d->missing[i]].effect));
	return json_pack("{s:s,s:o,s:o,s:o,s:o,s:o,s:o}", "time_utc", when, "effects",
			 list_json(d->enabled), "calibrated", calibrated_json(d), "rmse_ue",
			 num(d->rmse_ue), "rmse_C", num(d->rmse_C), "missing", miss,
			 "rmse_ue_with_missing", num(d->rmse_ue_missing));
}

/* Reads the history (an absent file is an empty history). A file that is not a history is
 * moved aside to FILE.bad, not overwritten, and said so. */
static json_t *history_read(const char *path, char *note, size_t nn)
{
	json_error_t err;
	json_t *root, *runs;
	FILE *f = fopen(path, "r");

	note[0] = '\0';
	if (!f)
		return json_array();
	root = json_loadf(f, 0, &err);
	fclose(f);
	runs = root ? json_object_get(root, "runs") : NULL;
	if (!root || !json_is_array(runs) ||
	    !json_is_string(json_object_get(root, "format")) ||
	    strcmp(json_string_value(json_object_get(root, "format")), HISTORY_FORMAT) != 0) {
		char bad[TC_PATH_LEN + 40];

		snprintf(bad, sizeof(bad), "%s.bad", path);
		if (root)
			snprintf(note, nn, "%s: not a diagnosis history (format \"%s\" expected); kept "
					   "as %s, a new history begins",
				 path, HISTORY_FORMAT, bad);
		else
			snprintf(note, nn, "%s:%d:%d: %s; kept as %s, a new history begins", path,
				 err.line, err.column, err.text, bad);
		rename(path, bad);
		json_decref(root);
		return json_array();
	}
	json_incref(runs);
	json_decref(root);
	return runs;
}

static int history_write(const char *path, const char *session, json_t *runs)
{
	char tmp[TC_PATH_LEN + 48];
	json_t *root = json_pack("{s:s,s:s,s:O}", "format", HISTORY_FORMAT, "session", session,
				 "runs", runs);
	int rc;

	snprintf(tmp, sizeof(tmp), "%s.part", path);
	rc = json_dump_file(root, tmp, JSON_INDENT(1) | JSON_REAL_PRECISION(8));
	json_decref(root);
	if (rc != 0 || rename(tmp, path) != 0) {
		remove(tmp);
		return tc_err(-EIO, "%s: cannot write the diagnosis history: %s", path,
			      strerror(errno));
	}
	return 0;
}

/* ---- text ------------------------------------------------------------------------------------ */


/* Under a candidate that fails a plausibility check: where, and what the data show there. */
static void print_failed_checks(FILE *out, const struct tc_diag_candidate *c)
{
	for (int k = 0; k < c->nchecks; k++) {
		const struct tc_diag_check *ck = &c->check[k];

		if (ck->passed)
			continue;
		if (strcmp(ck->rule, "not_composite_only") == 0)
			fprintf(out, "         not plausible: the residual is the composite's alone, after "
				     "the cooling starts (%.1f σ there, at the noise elsewhere): "
				     "interface, base or restraint physics, not an instrument\n",
				ck->residual);
		else
			fprintf(out, "         not plausible: in %s it changes the readings by %.1f σ "
				     "where the residual is %.1f σ and does not go its way (cosine "
				     "%.2f)\n",
				ck->where, ck->predicted, ck->residual, ck->aligned);
	}
}

static void print_text(FILE *out, const struct diag_view *v, const char *twin_flag)
{
	const struct tc_diagnosis *d = v->d;
	size_t nh = json_array_size(v->history);

	if (v->incomplete[0])
		fprintf(out, "INCOMPLETE: not a whole test: %s\n", v->incomplete);
	fprintf(out, "diagnosis of %s (twin: %s gravel, effects %s%s%s)\n", d->session, d->gravel,
		d->enabled[0] ? d->enabled : "none", d->ncal ? "; calibrated to the session: " : "",
		d->ncal ? d->calibrated : "");
	fprintf(out, "  strain RMSE %.2f µε (noise %.2f µε), temperature RMSE %.3f °C\n", d->rmse_ue,
		d->noise_ue, d->rmse_C);
	if (isfinite(v->R_meas))
		fprintf(out, "  R measured %.3f, predicted %.3f\n", v->R_meas, v->R_pred);
	fprintf(out, "\nwhere it fails (RMSE per channel and phase):\n  %-15s    %9s", "channel",
		"all");
	for (int i = 0; i < TC_DIAG_N_PHASES; i++)
		fprintf(out, " %12s", phase_names[i]);
	fprintf(out, "  %s\n", "α meas / twin (10⁻⁶/°C)");
	for (int k = 0; k < d->prob.nch; k++) {
		const struct tc_diag_channel *ch = &d->prob.ch[k];

		fprintf(out, "  %-15s %s %9.3f", ch->name, ch->is_strain ? "µε" : "°C",
			d->where.rmse[k]);
		for (int i = 0; i < TC_DIAG_N_PHASES; i++)
			fprintf(out, " %12.3f", d->where.rmse_phase[k][i]);
		if (ch->is_strain && isfinite(v->alpha_meas[k]))
			fprintf(out, "  %.2f / %.2f", v->alpha_meas[k], v->alpha_pred[k]);
		fprintf(out, "%s\n", ch->fault ? "  SENSOR FAULT" : "");
	}
	if (d->where.nfail) {
		fprintf(out, "\nworst windows:\n");
		for (int i = 0; i < d->where.nfail && i < 8; i++) {
			const struct tc_diag_failure *f = &d->where.fail[i];
			const struct tc_diag_channel *ch = &d->prob.ch[f->channel];

			fprintf(out, "  %-15s %6.2f-%5.2f h  %-12s %6.1f..%5.1f °C  RMSE %.3f %s\n",
				ch->name, f->t_start / 3600, f->t_end / 3600,
				f->phase >= 0 && f->phase < 3 ? phase_names[f->phase] : "done", f->T_lo,
				f->T_hi, f->rmse, ch->is_strain ? "µε" : "°C");
		}
	}
	fprintf(out, "\nwhat the residual looks like (%.0f %% of it in the composite):\n",
		100 * d->sig.composite_share);
	for (int i = 0; i < d->sig.nshapes && i < 4; i++)
		fprintf(out, "  %-13s %5.1f %%  %s\n", d->sig.shape[i].name,
			100 * d->sig.shape[i].explained, d->sig.shape[i].text);
	for (int k = 0; k < d->prob.nch; k++)
		if (d->prob.ch[k].fault)
			fprintf(out, "\nsensor fault: %s: %s (not fitted; not physics)\n",
				d->prob.ch[k].name, d->prob.ch[k].fault_text);
	fprintf(out, "\ncandidates (every effect not enabled, its parameters fitted):\n");
	fprintf(out, "  %-4s %-20s %9s %9s  %s\n", "rank", "effect", "explained", "ΔBIC", "fitted");
	for (int i = 0; i < d->ncand; i++) {
		const struct tc_diag_candidate *c = &d->cand[i];
		const struct tc_effect_ops *o = tc_effect_find(c->effect);

		fprintf(out, "  %-4d %-20s %8.1f%% ", i + 1, c->effect, 100 * c->explained);
		if (isfinite(c->delta_bic))
			fprintf(out, "%9.1f  ", c->delta_bic);
		else
			fprintf(out, "%9s  ", "-");
		for (int j = 0; o && j < c->q; j++)
			fprintf(out, "%s%s=%.4g", j ? ", " : "", o->param[c->pidx[j]].name,
				c->p[c->pidx[j]]);
		if (c->at_bound)
			fprintf(out, " (at a bound)");
		if (c->confounded_with[0])
			fprintf(out, " (confounded with %s)", c->confounded_with);
		fputc('\n', out);
		print_failed_checks(out, c);
	}
	if (d->nmissing) {
		fprintf(out, "\nmissing:");
		for (int i = 0; i < d->nmissing; i++)
			fprintf(out, "%s %s", i ? "," : "", d->cand[d->missing[i]].effect);
		fprintf(out, "  (with it the strain RMSE would be %.2f µε)\n", d->rmse_ue_missing);
		fprintf(out, "  enable it: tcrig diagnose %s%s%s --effects ", d->session,
			twin_flag ? " -c " : "", twin_flag ? twin_flag : "");
		if (d->ncal)
			fprintf(out, "%s,", d->calibrated);
		for (int i = 0; i < d->nmissing; i++)
			fprintf(out, "%s%s", i ? "," : "", d->cand[d->missing[i]].effect);
		fputc('\n', out);
		for (int i = 0; i < d->nmissing; i++) {
			const struct tc_diag_candidate *c = &d->cand[d->missing[i]];

			if (c->confounded_with[0] && !d->proposal.a[0])
				fprintf(out, "  %s is confounded with %s on this session: tcrig diagnose "
					     "%s --propose next.conf writes a test that tells them "
					     "apart\n",
					c->effect, c->confounded_with, d->session);
		}
	} else {
		fprintf(out, "\nmissing: none (no effect pays for its parameters)\n");
	}
	if (outside_library(d))
		fprintf(out,
			"\noutside the library: with %s the strain RMSE is still %.2f µε, %.1f× the "
			"noise:\n  what is missing is not (only) an effect of twin/effects/. Its "
			"signature: %s.\n",
			d->nmissing ? "the effects above" : "no effect", d->rmse_ue_missing,
			d->rmse_ue_missing / d->noise_ue,
			d->sig.nshapes ? d->sig.shape[0].text : "none fits");
	print_proposal(out, &d->proposal);
	fprintf(out, "\nerror history (%s):\n", v->history_path);
	for (size_t i = 0; i < nh; i++) {
		json_t *r = json_array_get(v->history, i), *ef = json_object_get(r, "effects");
		char names[256] = "";
		size_t len = 0;

		for (size_t k = 0; k < json_array_size(ef); k++)
			len += (size_t)snprintf(names + len, len < sizeof(names) ? sizeof(names) - len : 0,
						"%s%s", k ? "," : "",
						json_string_value(json_array_get(ef, k)));
		fprintf(out, "  %2zu  %s  %8.2f µε  %s%s\n", i + 1,
			json_string_value(json_object_get(r, "time_utc")),
			json_number_value(json_object_get(r, "rmse_ue")), names[0] ? names : "none",
			i + 1 == nh ? "   <- this run" : "");
	}
	if (d->runs_fd)
		fprintf(out, "(%d twin runs, %d of them for sensitivities at %g mm zones; %.1f s)\n",
			d->runs, d->runs_fd, d->fd_zone_mm, d->wall_s);
	else
		fprintf(out, "(%d twin runs, %.1f s)\n", d->runs, d->wall_s);
}

/* ---- the report's sections ------------------------------------------------------------------ */

/* A dygraph of the residuals of one kind of channel against time, phases shaded. */
static void residual_plot(FILE *out, const struct tc_diagnosis *d, int strain, const char *id)
{
	const struct tc_diag_problem *p = &d->prob;
	size_t stride = p->n > PLOT_POINTS ? (p->n + PLOT_POINTS - 1) / PLOT_POINTS : 1;
	double ph_t[4] = {0, NAN, NAN, NAN};
	int first = 1;

	for (size_t i = 1; i < p->n; i++)
		if (p->phase[i] != p->phase[i - 1] && p->phase[i] < 4)
			ph_t[p->phase[i]] = p->t[i] / 3600;
	fprintf(out, "<div id=\"%s\" class=\"plot\" style=\"height:300px\"></div>\n", id);
	fprintf(out, "<script>window.addEventListener(\"load\", function () {\n"
		     "var labels = [\"t (h)\"");
	for (int k = 0; k < p->nch; k++)
		if (p->ch[k].is_strain == strain && !p->ch[k].fault) {
			fputs(", ", out);
			fputc('"', out);
			tc_report_escape(out, p->ch[k].name);
			fputc('"', out);
		}
	fputs("];\nvar rows = [", out);
	for (size_t i = 0; i < p->n; i += stride) {
		fprintf(out, "%s[%.4f", first ? "" : ",", p->t[i] / 3600);
		first = 0;
		for (int k = 0; k < p->nch; k++) {
			if (p->ch[k].is_strain != strain || p->ch[k].fault)
				continue;
			if (isfinite(p->ch[k].resid[i]))
				fprintf(out, ",%.4g", p->ch[k].resid[i]);
			else
				fputs(",null", out);
		}
		fputc(']', out);
	}
	fprintf(out, "];\nvar ph = [%.4f, %.4f, %.4f, %.4f];\n", ph_t[0],
		isfinite(ph_t[1]) ? ph_t[1] : -1, isfinite(ph_t[2]) ? ph_t[2] : -1,
		isfinite(ph_t[3]) ? ph_t[3] : -1);
	fprintf(out,
		"new Dygraph(document.getElementById(\"%s\"), rows, {labels: labels,\n"
		" ylabel: \"measured − twin (%s)\", xlabel: \"time (h)\", legend: \"always\",\n"
		" underlayCallback: function (ctx, area, g) {\n"
		"  var shade = [\"rgba(120,160,255,0.10)\", \"rgba(255,170,90,0.14)\", "
		"\"rgba(120,200,140,0.12)\"];\n"
		"  for (var i = 0; i < 3; i++) {\n"
		"   if (ph[i] < 0) continue;\n"
		"   var end = ph[i + 1] > 0 ? ph[i + 1] : g.xAxisRange()[1];\n"
		"   var a = g.toDomXCoord(ph[i]), b = g.toDomXCoord(end);\n"
		"   ctx.fillStyle = shade[i]; ctx.fillRect(a, area.y, b - a, area.h);\n"
		"  }\n"
		" }});\n"
		"document.getElementById(\"%s\").setAttribute(\"data-ready\", \"1\");\n"
		"});</script>\n",
		id, strain ? "µε" : "°C", id);
}

static int sec_where(struct tc_report *rep, FILE *out, void *ctx)
{
	const struct diag_view *v = ctx;
	const struct tc_diagnosis *d = v->d;
	static const char *const hdr[] = {"channel", "RMSE", "initial hold", "ramp", "final hold",
					  "α measured", "α twin"};

	(void)rep;
	fprintf(out, "<p>The twin (%s gravel, effects ", d->gravel);
	tc_report_escape(out, d->enabled[0] ? d->enabled : "none");
	fprintf(out, ") on this session's own chamber air: strain RMSE <b id=\"diag-rmse\">%.2f</b> "
		     "µε against a noise of %.2f µε; temperatures %.3f °C. R measured %.3f, twin "
		     "%.3f. Shaded: initial hold (blue), ramp (orange), final hold (green).</p>\n",
		d->rmse_ue, d->noise_ue, d->rmse_C, v->R_meas, v->R_pred);
	tc_report_table_begin(out, "diag-channels", hdr, (int)TC_ARRAY_SIZE(hdr));
	for (int k = 0; k < d->prob.nch; k++) {
		const struct tc_diag_channel *ch = &d->prob.ch[k];

		fputs("<tr><td>", out);
		tc_report_escape(out, ch->name);
		if (ch->fault)
			fputs(" <b>(sensor fault)</b>", out);
		fprintf(out, "</td><td>%.3f %s</td>", d->where.rmse[k], ch->is_strain ? "µε" : "°C");
		for (int i = 0; i < TC_DIAG_N_PHASES; i++)
			fprintf(out, "<td>%.3f</td>", d->where.rmse_phase[k][i]);
		if (ch->is_strain && isfinite(v->alpha_meas[k]))
			fprintf(out, "<td>%.2f</td><td>%.2f</td></tr>\n", v->alpha_meas[k],
				v->alpha_pred[k]);
		else
			fputs("<td></td><td></td></tr>\n", out);
	}
	tc_report_table_end(out);
	fputs("<h3>Strain residuals</h3>\n", out);
	residual_plot(out, d, 1, "diag-res-strain");
	fputs("<h3>Temperature residuals</h3>\n", out);
	residual_plot(out, d, 0, "diag-res-temp");
	if (d->where.nfail) {
		static const char *const fh[] = {"channel", "from (h)", "to (h)", "phase",
						 "temperature (°C)", "RMSE"};
		fputs("<h3>Worst windows</h3>\n", out);
		tc_report_table_begin(out, "diag-failures", fh, (int)TC_ARRAY_SIZE(fh));
		for (int i = 0; i < d->where.nfail; i++) {
			const struct tc_diag_failure *f = &d->where.fail[i];

			fputs("<tr><td>", out);
			tc_report_escape(out, d->prob.ch[f->channel].name);
			fprintf(out, "</td><td>%.2f</td><td>%.2f</td><td>%s</td><td>%.1f … %.1f</td>"
				     "<td>%.3f</td></tr>\n",
				f->t_start / 3600, f->t_end / 3600,
				f->phase >= 0 && f->phase < 3 ? phase_names[f->phase] : "done", f->T_lo,
				f->T_hi, f->rmse);
		}
		tc_report_table_end(out);
	}
	return 0;
}

static int sec_signature(struct tc_report *rep, FILE *out, void *ctx)
{
	const struct tc_diagnosis *d = ((const struct diag_view *)ctx)->d;
	static const char *const hdr[] = {"shape", "explains", "what it means"};

	(void)rep;
	fprintf(out, "<p>%.0f %% of the strain residual is in the composite, %.0f %% in the free "
		     "beam; the 3/5 gauge's residual is %.2f× the 1/5 gauge's in the free beam and "
		     "%.2f× in the composite.</p>\n",
		100 * d->sig.composite_share, 100 * d->sig.free_share, d->sig.depth_ratio_free,
		d->sig.depth_ratio_composite);
	tc_report_table_begin(out, "diag-shapes", hdr, (int)TC_ARRAY_SIZE(hdr));
	for (int i = 0; i < d->sig.nshapes; i++) {
		fputs("<tr><td>", out);
		tc_report_escape(out, d->sig.shape[i].name);
		fprintf(out, "</td><td>%.1f %%</td><td>", 100 * d->sig.shape[i].explained);
		tc_report_escape(out, d->sig.shape[i].text);
		fputs("</td></tr>\n", out);
	}
	tc_report_table_end(out);
	return 0;
}

/* The candidates as a ranked bar chart (inline SVG: explained residual, ΔBIC beside). */
static int sec_candidates(struct tc_report *rep, FILE *out, void *ctx)
{
	const struct tc_diagnosis *d = ((const struct diag_view *)ctx)->d;
	int row = 26, w = 760, left = 170, barw = 420, h = row * d->ncand + 30;

	(void)rep;
	if (d->nmissing) {
		fputs("<p>Missing: <b id=\"diag-missing\">", out);
		for (int i = 0; i < d->nmissing; i++) {
			if (i)
				fputs(", ", out);
			tc_report_escape(out, d->cand[d->missing[i]].effect);
		}
		fprintf(out, "</b>; with it the strain RMSE would be %.2f µε.</p>\n",
			d->rmse_ue_missing);
	} else {
		fputs("<p>Missing: <b id=\"diag-missing\">none</b>: no effect explains enough of the "
		      "residual to pay for its parameters (ΔBIC &lt; −6, ≥ 10 % explained).</p>\n",
		      out);
	}
	if (outside_library(d)) {
		fprintf(out, "<p id=\"diag-outside\"><b>Outside the library:</b> with %s the strain "
			     "RMSE is still %.2f µε, %.1f× the noise; what is missing is not (only) an "
			     "effect of twin/effects/. The residual's signature: ",
			d->nmissing ? "the effects above" : "no effect", d->rmse_ue_missing,
			d->rmse_ue_missing / d->noise_ue);
		tc_report_escape(out, d->sig.nshapes ? d->sig.shape[0].text : "none fits");
		fputs(".</p>\n", out);
	}
	fprintf(out, "<svg id=\"diag-candidates\" width=\"%d\" height=\"%d\" role=\"img\" "
		     "aria-label=\"candidates ranked\">\n",
		w, h);
	fprintf(out, "<text x=\"%d\" y=\"14\" font-size=\"12\">residual explained (%%), ΔBIC</text>\n",
		left);
	for (int i = 0; i < d->ncand; i++) {
		const struct tc_diag_candidate *c = &d->cand[i];
		double e = c->explained > 0 ? c->explained : 0;
		int y = 22 + i * row;
		const char *col = c->accepted ? "#c0392b" : c->refitted ? "#e59866" : "#aab7c4";

		fprintf(out, "<g class=\"cand\" data-effect=\"%s\" data-rank=\"%d\">", c->effect, i + 1);
		fprintf(out, "<text x=\"%d\" y=\"%d\" font-size=\"13\" text-anchor=\"end\">%d. %s</text>",
			left - 6, y + 15, i + 1, c->effect);
		fprintf(out, "<rect x=\"%d\" y=\"%d\" width=\"%.1f\" height=\"18\" fill=\"%s\"/>", left,
			y + 2, barw * (e > 1 ? 1 : e), col);
		fprintf(out, "<text x=\"%.1f\" y=\"%d\" font-size=\"12\">%.1f %%", left + barw * e + 6,
			y + 15, 100 * c->explained);
		if (isfinite(c->delta_bic))
			fprintf(out, ", ΔBIC %.0f", c->delta_bic);
		if (c->confounded_with[0])
			fprintf(out, " (≈ %s)", c->confounded_with);
		if (!c->plausible)
			fputs(" (not plausible)", out);
		fputs("</text></g>\n", out);
	}
	fputs("</svg>\n<p>Red: concluded missing; orange: refitted fully; grey: screened only "
	      "(finite-difference sensitivities, one linearised step). Not plausible: its fitted "
	      "change acts where the data show nothing (the text and JSON say where).</p>\n",
	      out);
	return 0;
}

static int sec_history(struct tc_report *rep, FILE *out, void *ctx)
{
	const struct diag_view *v = ctx;
	size_t n = json_array_size(v->history);
	static const char *const hdr[] = {"run", "time (UTC)", "effects", "strain RMSE (µε)",
					  "temperature RMSE (°C)"};

	(void)rep;
	fputs("<p>Every diagnosis of this session, oldest first: the error as effects were "
	      "enabled.</p>\n<div id=\"diag-history\" class=\"plot\" style=\"height:260px\"></div>\n",
	      out);
	fputs("<script>window.addEventListener(\"load\", function () {\nvar rows = [", out);
	for (size_t i = 0; i < n; i++) {
		double r = json_number_value(json_object_get(json_array_get(v->history, i), "rmse_ue"));
		fprintf(out, "%s[%zu, %.6g]", i ? "," : "", i + 1, r);
	}
	fprintf(out, "];\nnew Dygraph(document.getElementById(\"diag-history\"), rows, {labels: "
		     "[\"run\", \"strain RMSE (µε)\"], drawPoints: true, pointSize: 4, "
		     "includeZero: true, xlabel: \"diagnosis\", ylabel: \"µε\", "
		     "axes: {x: {pixelsPerLabel: 40, axisLabelFormatter: function (x) { "
		     "return Math.abs(x - Math.round(x)) < 1e-9 ? String(Math.round(x)) : ''; }}}, "
		     "dateWindow: [0.5, %zu.5]});\n"
		     "document.getElementById(\"diag-history\").setAttribute(\"data-ready\", \"1\");\n"
		     "});</script>\n",
		n);
	tc_report_table_begin(out, "diag-history-table", hdr, (int)TC_ARRAY_SIZE(hdr));
	for (size_t i = 0; i < n; i++) {
		json_t *r = json_array_get(v->history, i), *ef = json_object_get(r, "effects");

		fprintf(out, "<tr><td>%zu</td><td>", i + 1);
		tc_report_escape(out, json_string_value(json_object_get(r, "time_utc")));
		fputs("</td><td>", out);
		for (size_t k = 0; k < json_array_size(ef); k++) {
			if (k)
				fputs(", ", out);
			tc_report_escape(out, json_string_value(json_array_get(ef, k)));
		}
		if (!json_array_size(ef))
			fputs("none", out);
		fprintf(out, "</td><td>%.3f</td><td>%.4f</td></tr>\n",
			json_number_value(json_object_get(r, "rmse_ue")),
			json_number_value(json_object_get(r, "rmse_C")));
	}
	tc_report_table_end(out);
	return 0;
}

static int write_report(const char *session, const char *path, struct diag_view *v)
{
	struct tc_report *rep;
	int rc = tc_report_create(&rep, session);

	if (rc < 0)
		return rc;
	rc = tc_report_add_standard(rep);
	if (rc >= 0)
		rc = tc_report_add_section(rep, "diag-where", "Diagnosis: where the twin fails",
					   sec_where, v);
	if (rc >= 0)
		rc = tc_report_add_section(rep, "diag-signature",
					   "Diagnosis: what the residual looks like", sec_signature, v);
	if (rc >= 0)
		rc = tc_report_add_section(rep, "diag-candidates",
					   "Diagnosis: which effect is missing", sec_candidates, v);
	if (rc >= 0)
		rc = tc_report_add_section(rep, "diag-history", "Diagnosis: the error history",
					   sec_history, v);
	if (rc >= 0)
		rc = tc_report_write(rep, path);
	tc_report_free(rep);
	return rc;
}

/* ---- the command ------------------------------------------------------------------------- */

/* ---- the proposed test (--propose) ------------------------------------------------------- */

/* The proposal as a program file the rig runs (rig.conf's program = "FILE"), with why. Nothing
 * is written when no program separates the two. */
static int write_proposal(const char *session, const char *path, int force,
			  const struct tc_diagnosis *d)
{
	const struct tc_diag_proposal *pr = &d->proposal;
	const struct tc_diag_program_trial *b, *s0;
	char tmp[TC_PATH_LEN + 32];
	FILE *f;

	if (!pr->made)
		return 0;
	b = &pr->trial[pr->best];
	s0 = &pr->trial[0];
	f = tc_output_create_temp(path, tmp, sizeof(tmp));
	if (!f)
		return -EIO;
	fprintf(f,
		"# Proposed by tcrig diagnose %s --propose: the test that tells %s from %s.\n"
		"# Each fitted to the session, simulated on this program (%s) they part by %.1f σ\n"
		"# of the noise at %s, most at %.2f h; on the session's own program by %.1f σ.\n"
		"# Run it (rig.conf: program = \"%s\"), then diagnose that session.\n",
		session, pr->a, pr->b, b->what, b->separation, b->channel, b->t_max_s / 3600.0,
		s0->separation, path);
	fprintf(f,
		"program = {\n  name = \"%s\";\n  initial_C = %.6g;\n  initial_hold_h = %.6g;\n"
		"  ramp_C_per_h = %.6g;\n  final_C = %.6g;\n  final_hold_h = %.6g;\n};\n",
		b->prog.name, b->prog.initial_C, b->prog.initial_hold_s / 3600.0,
		b->prog.ramp_C_per_s * 3600.0, b->prog.final_C, b->prog.final_hold_s / 3600.0);
	if (fclose(f) != 0) {
		remove(tmp);
		return tc_err(-EIO, "%s: could not be written", tmp);
	}
	return tc_output_commit(tmp, path, force);
}

static json_t *proposal_json(const struct tc_diag_proposal *pr)
{
	json_t *o = json_object(), *a = json_array();

	json_object_set_new(o, "made", json_boolean(pr->made));
	if (pr->why_not[0])
		json_object_set_new(o, "why_not", json_string(pr->why_not));
	json_object_set_new(o, "candidates", json_pack("[s,s]", pr->a, pr->b));
	for (int k = 0; k < pr->ntrials; k++) {
		const struct tc_diag_program_trial *t = &pr->trial[k];

		json_array_append_new(
			a, json_pack("{s:s,s:s,s:o,s:s,s:o,s:{s:o,s:o,s:o,s:o,s:o}}", "name", t->name,
				     "what", t->what, "separation_sigma", num(t->separation),
				     "channel", t->channel, "t_max_s", num(t->t_max_s), "program",
				     "initial_C", num(t->prog.initial_C), "initial_hold_h",
				     num(t->prog.initial_hold_s / 3600.0), "ramp_C_per_h",
				     num(t->prog.ramp_C_per_s * 3600.0), "final_C",
				     num(t->prog.final_C), "final_hold_h",
				     num(t->prog.final_hold_s / 3600.0)));
	}
	json_object_set_new(o, "programs", a);
	if (pr->made)
		json_object_set_new(o, "best", json_string(pr->trial[pr->best].name));
	return o;
}

/* The proposal in the text output. */
static void print_proposal(FILE *out, const struct tc_diag_proposal *pr)
{
	if (!pr->a[0] && !pr->why_not[0])
		return;
	if (!pr->made && !pr->ntrials) {
		fprintf(out, "\nproposed test: none (%s)\n", pr->why_not);
		return;
	}
	fprintf(out, "\nproposed test: %s and %s, each fitted, simulated on programs the chamber can "
		     "run (where they part most, in noise σ):\n",
		pr->a, pr->b);
	for (int k = 0; k < pr->ntrials; k++) {
		const struct tc_diag_program_trial *t = &pr->trial[k];

		fprintf(out, "  %-19s %6.1f σ  %-14s at %5.2f h  %s%s\n", t->name, t->separation,
			t->channel, t->t_max_s / 3600.0, t->what,
			pr->made && k == pr->best ? "   <- proposed" : "");
	}
	if (!pr->made)
		fprintf(out, "  none proposed: %s\n", pr->why_not);
}

int tc_cmd_diagnose(int argc, char **argv)
{
	struct diag_args a;
	struct diag_view v;
	struct tc_diagnosis *d = NULL;
	char twin_conf[TC_PATH_LEN + 16];
	int exists, rc = parse_args(argc, argv, &a);
	const char *twin_flag = a.o.twin_config;

	if (rc)
		return rc > 0 ? 0 : (fprintf(stderr, "tcrig: %s\n", tc_err_msg()), 2);
	if (a.report && tc_output_check(a.report, a.force, &exists) < 0) {
		fprintf(stderr, "tcrig: diagnose: --report: %s\n", tc_err_msg());
		return 2;
	}
	if (a.propose && tc_output_check(a.propose, a.force, &exists) < 0) {
		fprintf(stderr, "tcrig: diagnose: --propose: %s\n", tc_err_msg());
		return 2;
	}
	memset(&v, 0, sizeof(v));
	a.o.twin_config = choose_twin_config(a.session, a.o.twin_config, twin_conf,
					     sizeof(twin_conf), v.incomplete, sizeof(v.incomplete));
	rc = tc_diagnose(a.session, &a.o, &d);
	if (rc < 0) {
		fprintf(stderr, "tcrig: diagnose: %s\n", tc_err_msg());
		return 2;
	}
	v.d = d;
	compute_alpha(&v);
	if (a.history)
		tc_strlcpy(v.history_path, a.history, sizeof(v.history_path));
	else
		snprintf(v.history_path, sizeof(v.history_path), "%s.diagnosis.json", a.session);
	v.history = history_read(v.history_path, v.history_note, sizeof(v.history_note));
	if (v.history_note[0])
		fprintf(stderr, "tcrig: diagnose: %s\n", v.history_note);
	json_array_append_new(v.history, history_row(d));
	rc = history_write(v.history_path, a.session, v.history);
	if (rc < 0)
		fprintf(stderr, "tcrig: diagnose: %s\n", tc_err_msg());
	if (a.json) {
		json_t *o = diagnosis_json(&v);
		json_dumpf(o, stdout, JSON_INDENT(1) | JSON_REAL_PRECISION(8));
		fputc('\n', stdout);
		json_decref(o);
	} else {
		print_text(stdout, &v, twin_flag);
	}
	if (a.propose) {
		int r2 = write_proposal(a.session, a.propose, a.force, d);
		if (r2 < 0) {
			fprintf(stderr, "tcrig: diagnose: --propose %s: %s\n", a.propose,
				tc_err_msg());
			rc = r2;
		} else if (!a.json) {
			printf(d->proposal.made ? "proposed program: %s\n"
						: "proposed program: none (%s not written)\n",
			       a.propose);
		}
	}
	if (a.report) {
		int r2 = write_report(a.session, a.report, &v);
		if (r2 < 0) {
			fprintf(stderr, "tcrig: diagnose: --report %s: %s\n", a.report, tc_err_msg());
			rc = r2;
		} else if (!a.json) {
			printf("report: %s\n", a.report);
		}
	}
	json_decref(v.history);
	tc_diagnosis_free(d);
	if (rc < 0)
		return 2;
	return v.incomplete[0] ? 1 : 0;
}
