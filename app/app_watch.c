/*
 * app_watch.c - what watches a run: it attaches as one observer of the run (app.h) and, on the
 * loop thread, hands the measured air to the twin alongside, takes the twin's prediction for
 * every recorded scan and appends it to /twin, runs the deviation flags and the sensor-fault
 * detectors on measured vs predicted, computes the twin's own α and R, and feeds the monitor.
 *
 * Scans whose prediction is not ready (the twin is behind, or the twin's zero is not known yet)
 * wait in order in a queue and are completed when it comes: nothing is skipped, and a wait
 * longer than rig.twin.max_lag_s is reported as an `alarm` event. In a --speed max run and in a
 * replay the loop waits for the twin instead (nothing there is real time), and the twin is then
 * deterministic (app_twin.c): the same recording gives the same /twin, flags and events.
 */
#include "app_watch.h"
#include "../drivers/drivers.h"

#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static volatile sig_atomic_t linger_stop;

static void on_linger_signal(int sig)
{
	(void)sig;
	linger_stop = 1;
}

enum air_mode { AIR_AUTO, AIR_CHAMBER, AIR_CHANNEL };

struct waiting {
	struct tc_scan s;
	enum tc_phase phase;
	enum tc_air_quality input; /* how the air of its prediction was had */
	double input_lost_t;	   /* degraded: when the good air was last read */
	uint64_t row; /* its monitor row (if a monitor is attached) */
	int have_pred;
	int late; /* waited for the twin (not for the twin's zero) */
	double wall; /* wall time it started waiting */
	double pred[TC_MAX_CH];
};

/* How often (session seconds) a twin whose input queue stays full is reported again. */
#define QUEUE_FULL_EVERY_S 600.0

/* A twin is behind when a scan has waited max_lag_s of session time and at least this long on
 * the wall: at --speed 1000 a 46 ms scheduling stall is 46 session seconds, and that is not a
 * twin that cannot keep up. */
#define TWIN_BEHIND_MIN_WALL_S 1.0

/* Likewise an air source is not stale in a live run before it has been silent this long on the
 * wall (at --speed 1000 a 13 ms hold-up of the loop is 13 s without a chamber reading). A run
 * whose clock waits for the work (--speed max, a simulated test, a replay) has no such floor:
 * its readings come at their session times whatever the machine does. */
#define AIR_STALE_MIN_WALL_S 1.0

struct tc_watch {
	struct tc_run *run;
	const struct tc_config *cfg;
	struct tc_twin_cfg tcfg;
	struct tc_flags_cfg fcfg;
	struct tc_monitor_cfg mcfg;
	struct tc_twin *twin;
	struct tc_flags flags;
	struct tc_metrics tm; /* α and R of the twin's predictions */
	int have_tm;
	struct tc_monitor *mon;
	struct tc_monitor_layout lay;
	int cols;
	int block;
	double period;

	enum air_mode air_mode;
	int seen_chamber, seen_scan;
	double setpoint, air;
	struct tc_air_input input; /* the twin's air sources (app_air.c) */
	double pushed_t;	   /* time of the last air reading given to the twin */
	double air_min_stale_s;	   /* AIR_STALE_MIN_WALL_S in session seconds (0: none) */
	int flags_paused;	   /* the twin's input is degraded: no deviation flags */

	struct waiting *wq; /* scans waiting for their prediction, oldest at wq_head */
	size_t wq_head, wq_len, wq_cap;
	int need_zero, nzero, zeroed;
	double zsum[TC_MAX_CH], zero[TC_MAX_CH]; /* per strain channel */

	double last_scan_t;
	uint64_t rows;
	int behind;
	double behind_since;
	uint64_t dropped_reported;
	double dropped_reported_t; /* when the last "queue full" alarm was raised */
	int twin_failed;
	int finished;
	double *rowbuf;
};

/* ---- events the watch raises --------------------------------------------------------------- */

static void watch_event(struct tc_watch *w, double t, enum tc_event_kind kind, const char *ch,
			double value, const char *fmt, ...) __attribute__((format(printf, 6, 7)));

static void watch_event(struct tc_watch *w, double t, enum tc_event_kind kind, const char *ch,
			double value, const char *fmt, ...)
{
	struct tc_event ev;
	char text[TC_EV_TEXT_LEN];
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(text, sizeof(text), fmt, ap);
	va_end(ap);
	tc_event_make(&ev, t, kind, ch, value, "%s", text);
	tc_run_event(w->run, &ev);
}

static void flag_emit(void *ctx, const struct tc_event *ev)
{
	struct tc_watch *w = ctx;

	tc_run_event(w->run, ev);
}

/* ---- monitor rows --------------------------------------------------------------------------- */

static void status_now(struct tc_watch *w, double t, struct tc_monitor_status *st)
{
	const struct tc_program *p = tc_run_program(w->run);
	const struct tc_metrics *m = tc_run_metrics(w->run);
	struct tc_twin_stats ts;

	memset(st, 0, sizeof(*st));
	tc_strlcpy(st->phase, tc_phase_name(p->phase), sizeof(st->phase));
	st->t_s = t;
	st->setpoint_C = isfinite(w->setpoint) ? w->setpoint : tc_program_setpoint(p);
	st->air_C = w->air;
	st->remaining_s = tc_program_remaining_s(p);
	st->R = m->R;
	for (int k = 0; k < m->ns; k++) {
		st->alpha[k] = m->alpha[k];
		st->alpha_twin[k] = w->have_tm ? w->tm.alpha[k] : NAN;
	}
	st->R_twin = w->have_tm ? w->tm.R : NAN;
	st->twin_lead_s = NAN;
	if (w->twin) {
		tc_strlcpy(st->twin_input, tc_air_active_name(&w->input), sizeof(st->twin_input));
		st->twin_degraded = (int)tc_air_quality(&w->input);
		tc_twin_get_stats(w->twin, &ts);
		st->twin_lead_s = ts.rows ? ts.twin_t - t : NAN;
	}
	st->finished = w->finished;
}

/* Fills the measured part of a monitor row for scan s. */
static void row_measured(struct tc_watch *w, const struct tc_scan *s, const struct tc_metrics *m,
			 enum tc_phase phase, double *row)
{
	const struct tc_monitor_layout *lay = &w->lay;
	int ns = lay->ns, nt = lay->nt;

	for (int j = 0; j < w->cols; j++)
		row[j] = NAN;
	row[0] = s->t;
	row[1] = w->setpoint;
	row[2] = w->air;
	for (int k = 0; k < ns; k++) {
		row[3 + k] = s->v[lay->sidx[k]];
		row[3 + 2 * ns + 2 * nt + k] = m->alpha[k];
	}
	for (int k = 0; k < nt; k++)
		row[3 + 2 * ns + k] = s->v[lay->tidx[k]];
	row[3 + 4 * ns + 2 * nt] = m->R;
	row[3 + 4 * ns + 2 * nt + 2] = (double)phase;
	row[3 + 4 * ns + 2 * nt + 3] = tc_program_remaining_s(tc_run_program(w->run));
}

static void row_twin(struct tc_watch *w, const double *ps, const double *pt, double *row)
{
	const struct tc_monitor_layout *lay = &w->lay;
	int ns = lay->ns, nt = lay->nt;

	for (int k = 0; k < ns; k++) {
		row[3 + ns + k] = ps[k];
		row[3 + 3 * ns + 2 * nt + k] = w->have_tm ? w->tm.alpha[k] : NAN;
	}
	for (int k = 0; k < nt; k++)
		row[3 + 2 * ns + nt + k] = pt[k];
	row[3 + 4 * ns + 2 * nt + 1] = w->have_tm ? w->tm.R : NAN;
}

/* ---- completing a scan with its prediction -------------------------------------------------- */

/* A degraded prediction raises no deviation flag: the flags pause from the scan the first one
 * belongs to (cutting those that began with the loss) until a good one comes again. */
static void pause_flags(struct tc_watch *w, const struct waiting *e)
{
	int degraded = e->have_pred && e->input != TC_AIR_OK;

	if (degraded && !w->flags_paused)
		tc_flags_twin_degraded(&w->flags, e->input_lost_t, &e->s, e->phase);
	if (e->have_pred)
		w->flags_paused = degraded;
}

/* Appends /twin, updates the twin's α, runs the flags, fills the monitor's twin columns. */
static void complete(struct tc_watch *w, struct waiting *e, int on_time)
{
	const struct tc_config *cfg = w->cfg;
	const struct tc_monitor_layout *lay = &w->lay;
	double ps[TC_MAX_CH], pt[TC_MAX_CH];
	struct tc_scan pseudo;

	for (int k = 0; k < lay->ns; k++)
		ps[k] = e->have_pred ? e->pred[lay->sidx[k]] - w->zero[k] : NAN;
	for (int k = 0; k < lay->nt; k++)
		pt[k] = e->have_pred ? e->pred[lay->tidx[k]] : NAN;
	if (w->twin)
		tc_run_append_twin(w->run, e->s.t, ps, pt, e->have_pred ? (int)e->input : 0);
	if (w->have_tm) {
		tc_scan_init(&pseudo, cfg->nch, e->s.t, e->s.seq);
		for (int k = 0; k < lay->ns; k++)
			pseudo.v[lay->sidx[k]] = ps[k];
		for (int k = 0; k < lay->nt; k++)
			pseudo.v[lay->tidx[k]] = pt[k];
		for (int i = 0; i < cfg->nch; i++)
			pseudo.status[i] = isfinite(pseudo.v[i]) ? 0 : TC_ST_MISSING;
		tc_metrics_update(&w->tm, &pseudo, tc_run_program(w->run)->phase_start[TC_PHASE_RAMP]);
	}
	pause_flags(w, e);
	tc_flags_scan(&w->flags, &e->s, w->twin && !w->flags_paused ? ps : NULL, e->phase);
	if (w->mon) {
		struct tc_flag_info fl[TC_MAX_CH];
		int n = tc_flags_open(&w->flags, fl, TC_MAX_CH);

		tc_monitor_set_flags(w->mon, fl, n);
		if (!on_time) {
			row_twin(w, ps, pt, w->rowbuf);
			tc_monitor_fill_twin(w->mon, e->row, w->rowbuf);
		}
	}
}

static struct waiting *wq_at(struct tc_watch *w, size_t i)
{
	return &w->wq[(w->wq_head + i) % w->wq_cap];
}

static int wq_push(struct tc_watch *w, const struct waiting *e)
{
	if (w->wq_len == w->wq_cap) {
		size_t cap = w->wq_cap ? 2 * w->wq_cap : 64;
		struct waiting *n = malloc(cap * sizeof(*n));

		if (!n)
			return tc_err(-ENOMEM, "out of memory");
		for (size_t i = 0; i < w->wq_len; i++)
			n[i] = *wq_at(w, i);
		free(w->wq);
		w->wq = n;
		w->wq_cap = cap;
		w->wq_head = 0;
	}
	*wq_at(w, w->wq_len) = *e;
	wq_at(w, w->wq_len)->wall = tc_wall_now();
	w->wq_len++;
	return 0;
}

static void twin_failed(struct tc_watch *w, double t)
{
	if (w->twin_failed)
		return;
	w->twin_failed = 1;
	watch_event(w, t, TC_EV_ALARM, NULL, NAN, "twin failed, no more predictions: %s",
		    tc_err_msg());
}

/* Gets the predictions that are ready for the waiting scans, takes the twin's zero from the
 * balance scans, and completes the scans at the head that have everything. */
static void drain(struct tc_watch *w, int wait)
{
	for (size_t i = 0; i < w->wq_len; i++) {
		struct waiting *e = wq_at(w, i);
		int rc;

		if (e->have_pred)
			continue;
		if (!w->twin || w->twin_failed)
			break;
		rc = tc_twin_predict(w->twin, e->s.t, e->pred, wait);
		if (rc == -EAGAIN)
			break;
		if (rc < 0) {
			twin_failed(w, e->s.t);
			break;
		}
		e->have_pred = 1;
		if (!w->zeroed) {
			for (int k = 0; k < w->lay.ns; k++)
				w->zsum[k] += e->pred[w->lay.sidx[k]];
			if (++w->nzero >= w->need_zero) {
				for (int k = 0; k < w->lay.ns; k++)
					w->zero[k] = w->zsum[k] / w->nzero;
				w->zeroed = 1;
			}
		}
	}
	while (w->wq_len > 0) {
		struct waiting *e = wq_at(w, 0);

		if (w->twin && !w->twin_failed && (!e->have_pred || !w->zeroed))
			break;
		if (e->late && w->twin)
			tc_twin_count_late(w->twin, w->last_scan_t - e->s.t);
		complete(w, e, 0);
		w->wq_head = (w->wq_head + 1) % w->wq_cap;
		w->wq_len--;
	}
}

/* Reports a twin that keeps scans waiting longer than max_lag_s (and TWIN_BEHIND_MIN_WALL_S on
 * the wall), and when it has caught up. */
static void watch_lag(struct tc_watch *w, double now)
{
	double lag = w->wq_len ? now - wq_at(w, 0)->s.t : 0;

	if (!w->twin || w->block || w->twin_failed)
		return;
	if (!w->behind && w->wq_len && w->zeroed && lag > w->tcfg.max_lag_s &&
	    tc_wall_now() - wq_at(w, 0)->wall >= TWIN_BEHIND_MIN_WALL_S) {
		struct tc_twin_stats ts;

		tc_twin_get_stats(w->twin, &ts);
		w->behind = 1;
		w->behind_since = wq_at(w, 0)->s.t;
		watch_event(w, now, TC_EV_ALARM, NULL, lag,
			    "twin behind: the scan at %.1f s has waited %.1f s for its prediction "
			    "(%zu scans waiting, twin at %.1f s)",
			    w->behind_since, lag, w->wq_len, ts.twin_t);
	} else if (w->behind && w->wq_len == 0) {
		w->behind = 0;
		watch_event(w, now, TC_EV_ALARM, NULL, now - w->behind_since,
			    "twin caught up: predictions again ahead of the scans (behind from "
			    "%.1f s)",
			    w->behind_since);
	}
	if (w->twin) {
		struct tc_twin_stats ts;

		tc_twin_get_stats(w->twin, &ts);
		/* the first reading dropped, then at most one alarm per QUEUE_FULL_EVERY_S with
		 * the count so far (one a reading made thousands of events in a run whose twin
		 * fell hours behind); the end-of-run line has the total */
		if (ts.dropped_air > w->dropped_reported &&
		    (!w->dropped_reported || now - w->dropped_reported_t >= QUEUE_FULL_EVERY_S)) {
			watch_event(w, now, TC_EV_ALARM, NULL, (double)ts.dropped_air,
				    "twin input queue full: %llu air readings not used (the twin "
				    "holds the last one)",
				    (unsigned long long)ts.dropped_air);
			w->dropped_reported = ts.dropped_air;
			w->dropped_reported_t = now;
		}
	}
}

/* ---- the observer --------------------------------------------------------------------------- */

/* Gives the twin the air of the source chosen at t (readings in time order only). */
static void push_air(struct tc_watch *w, double t, double air_C)
{
	if (!w->twin || !isfinite(air_C) || t < w->pushed_t)
		return;
	w->pushed_t = t;
	tc_twin_push_air(w->twin, t, air_C);
}

/* The queued chamber readings up to upto, in time order: each noted, the source chosen at its
 * time, and given to the twin if the chamber is the source then. */
static void air_from_chamber(struct tc_watch *w, double upto)
{
	double t, air;

	while (tc_air_next_chamber(&w->input, upto, &t, &air))
		if (tc_air_select(&w->input, t)->kind == TC_AIR_SRC_CHAMBER)
			push_air(w, t, air);
}

static void init_air(struct tc_watch *w, int chamber_first)
{
	tc_air_init(&w->input, w->cfg, &w->tcfg, chamber_first, flag_emit, w);
	tc_air_set_min_stale(&w->input, w->air_min_stale_s);
}

static void on_chamber(void *ctx, const struct tc_chamber_reading *rd, double setpoint_C)
{
	struct tc_watch *w = ctx;

	w->seen_chamber = 1;
	w->setpoint = setpoint_C;
	w->air = rd->air_C;
	if (!w->twin || w->twin_failed)
		return;
	if (!w->input.ready)
		init_air(w, w->air_mode != AIR_CHANNEL);
	tc_air_queue_chamber(&w->input, rd->t, rd->air_C);
	if (w->input.qlen == TC_AIR_QUEUE)
		air_from_chamber(w, -INFINITY); /* the scans have stopped: the oldest goes now */
}

/* The air sources are known at the first scan, or the first chamber reading if it comes first:
 * "auto" without a chamber reading before the first scan (a replay) starts from the
 * acquisition system's air sensor. */
static void choose_air(struct tc_watch *w)
{
	if (!w->input.ready)
		init_air(w, w->air_mode == AIR_CHAMBER ||
				    (w->air_mode == AIR_AUTO && w->seen_chamber));
}

/* The scan's part of the twin's air: the chamber readings the scans have reached, then a
 * channel source's reading, or the set point. */
static void air_from_scan(struct tc_watch *w, const struct tc_scan *s)
{
	const struct tc_air_source *src;

	if (!w->twin || w->twin_failed)
		return;
	air_from_chamber(w, s->t);
	tc_air_note_scan(&w->input, s);
	src = tc_air_select(&w->input, s->t);
	if (src->kind == TC_AIR_SRC_CHANNEL)
		push_air(w, s->t, s->v[src->ch]);
	else if (src->kind == TC_AIR_SRC_SETPOINT)
		push_air(w, s->t, w->setpoint);
	if (!w->seen_chamber && src->kind == TC_AIR_SRC_CHANNEL)
		w->air = s->v[src->ch];
}

static void push_row(struct tc_watch *w, double t)
{
	struct tc_monitor_status st;

	if (!w->mon)
		return;
	status_now(w, t, &st);
	tc_monitor_push_row(w->mon, w->rowbuf, &st);
}

static void on_scan(void *ctx, const struct tc_scan *s, const struct tc_metrics *m)
{
	struct tc_watch *w = ctx;
	struct waiting e;

	if (!w->seen_scan) {
		choose_air(w);
		w->seen_scan = 1;
	}
	if (!isfinite(w->setpoint) || !w->seen_chamber)
		w->setpoint = tc_program_setpoint(tc_run_program(w->run));
	air_from_scan(w, s);
	w->last_scan_t = s->t;
	memset(&e, 0, sizeof(e));
	e.s = *s;
	e.phase = tc_run_program(w->run)->phase;
	e.input = tc_air_quality(&w->input);
	e.input_lost_t = w->input.lost_t;
	e.row = w->rows;
	if (w->twin && !w->twin_failed) {
		tc_twin_note_lead(w->twin, s->t);
		/* ready already (the usual case): complete it now */
		if (w->wq_len == 0 && w->zeroed) {
			int rc = tc_twin_predict(w->twin, s->t, e.pred, w->block);
			if (rc == 0)
				e.have_pred = 1;
			else if (rc != -EAGAIN)
				twin_failed(w, s->t);
		}
	}
	if (w->mon)
		row_measured(w, s, m, e.phase, w->rowbuf);
	if (e.have_pred || !w->twin || w->twin_failed) {
		complete(w, &e, 1);
		if (w->mon && e.have_pred) {
			const struct tc_monitor_layout *lay = &w->lay;
			double ps[TC_MAX_CH], pt[TC_MAX_CH];
			for (int k = 0; k < lay->ns; k++)
				ps[k] = e.pred[lay->sidx[k]] - w->zero[k];
			for (int k = 0; k < lay->nt; k++)
				pt[k] = e.pred[lay->tidx[k]];
			row_twin(w, ps, pt, w->rowbuf);
		}
		push_row(w, s->t);
	} else {
		/* the monitor shows the measurement now and the prediction when it comes */
		push_row(w, s->t);
		e.late = w->zeroed;
		if (wq_push(w, &e) < 0)
			complete(w, &e, 1); /* out of memory: record without the twin */
		drain(w, w->block);
	}
	w->rows++;
	watch_lag(w, s->t);
}

static void on_event(void *ctx, const struct tc_event *ev)
{
	struct tc_watch *w = ctx;

	if (ev->kind == TC_EV_ALARM && strcmp(ev->channel, "chamber") == 0)
		tc_air_note_chamber_alarm(&w->input, ev->text);
	if (w->mon)
		tc_monitor_push_event(w->mon, ev);
}

/* The twin's solve over the run and the packing it solves on, as attributes of /twin
 * (docs/twin-dem.md: the coupled solve and its convergence, the packing), for a model that has
 * one. */
static void record_twin_solve(struct tc_watch *w, const struct tc_truth_solve *s)
{
	if (!s->have)
		return;
	tc_run_set_twin_attr(w->run, "solve_steps", (double)s->steps);
	tc_run_set_twin_attr(w->run, "solve_unconverged_steps", (double)s->unconverged);
	tc_run_set_twin_attr(w->run, "solve_worst_ratio", s->worst_ratio);
	tc_run_set_twin_attr(w->run, "solve_worst_ratio_t_s", s->worst_t_s);
	tc_run_set_twin_attr(w->run, "solve_worst_ratio_step", (double)s->worst_step);
	tc_run_set_twin_attr(w->run, "solve_mean_iterations", s->mean_iterations);
	tc_run_set_twin_attr(w->run, "solve_tolerance", s->tolerance);
	tc_run_set_twin_attr(w->run, "solve_max_iterations", (double)s->max_iterations);
	tc_run_set_twin_attr(w->run, "packing_porosity_interior", s->porosity_interior);
	tc_run_set_twin_attr(w->run, "packing_skeleton_porosity_interior",
			     s->skeleton_porosity_interior);
	tc_run_set_twin_attr(w->run, "packing_coordination", s->coordination);
	tc_run_set_twin_attr(w->run, "packing_coordination_mechanical", s->coordination_mech);
	tc_run_set_twin_attr(w->run, "gravel_bonds", (double)s->gravel_bonds);
	tc_run_set_twin_attr(w->run, "gravel_bonds_broken", (double)s->gravel_bonds_broken);
}

static void on_finish(void *ctx)
{
	struct tc_watch *w = ctx;
	struct tc_twin_stats ts;

	if (w->twin && !w->twin_failed && w->wq_len) {
		tc_twin_finish(w->twin, wq_at(w, w->wq_len - 1)->s.t);
		drain(w, 1);
	}
	if (!w->zeroed) {
		for (int k = 0; k < w->lay.ns; k++)
			w->zero[k] = w->nzero ? w->zsum[k] / w->nzero : 0;
		w->zeroed = 1;
		drain(w, 1);
	}
	while (w->wq_len) {
		/* the twin failed: the rest is recorded without predictions */
		struct waiting *e = wq_at(w, 0);
		e->have_pred = 0;
		complete(w, e, 0);
		w->wq_head = (w->wq_head + 1) % w->wq_cap;
		w->wq_len--;
	}
	tc_flags_finish(&w->flags);
	if (w->twin) {
		tc_twin_get_stats(w->twin, &ts);
		record_twin_solve(w, &ts.solve);
		if (w->behind)
			watch_event(w, w->last_scan_t, TC_EV_ALARM, NULL, NAN,
				    "twin caught up at the end of the run (behind from %.1f s)",
				    w->behind_since);
	}
	w->finished = 1;
	if (w->mon) {
		struct tc_monitor_status st;
		struct tc_flag_info fl[TC_MAX_CH];

		status_now(w, w->last_scan_t, &st);
		st.finished = 1;
		tc_strlcpy(st.phase, tc_phase_name(tc_run_program(w->run)->phase), sizeof(st.phase));
		tc_monitor_set_status(w->mon, &st);
		tc_monitor_set_flags(w->mon, fl, 0);
	}
}

/* Operator actions from the monitor, taken on the loop thread. */
static int poll_actions(struct tc_loop *l, void *ctx, double now)
{
	struct tc_watch *w = ctx;
	struct tc_monitor_action a;

	(void)l;
	if (w->mon) {
		while (tc_monitor_take_action(w->mon, &a)) {
			int rc = tc_run_control(w->run, a.action, a.text);
			char msg[64];

			snprintf(msg, sizeof(msg), "%s at %.1f s", tc_control_name(a.action), now);
			tc_monitor_ack_action(w->mon, a.id, rc == 0, rc == 0 ? msg : tc_err_msg());
		}
	}
	if (w->wq_len) {
		drain(w, 0);
		watch_lag(w, now);
	}
	return 0;
}

/* ---- attaching -------------------------------------------------------------------------------- */

int tc_watch_attach(struct tc_watch **out, struct tc_run *r, const struct tc_watch_opts *o)
{
	const struct tc_config *cfg = tc_run_config(r);
	struct tc_loop *loop = tc_run_loop(r);
	struct tc_watch *w = calloc(1, sizeof(*w));
	struct tc_run_observer obs;
	int rc;

	if (!w)
		return tc_err(-ENOMEM, "out of memory");
	w->run = r;
	w->cfg = cfg;
	w->setpoint = NAN;
	w->air = cfg->program.initial_C;
	w->pushed_t = -INFINITY;
	w->last_scan_t = 0;
	w->period = cfg->scan_rate_hz > 0 ? 1.0 / cfg->scan_rate_hz : 1.0;
	/* the loop waits for the twin where it may wait for any work: at --speed max, and at a
	 * pace where nothing outside keeps the wall's time (a simulated or recorded test, whose
	 * clock waits for the work: core.h, may_slip); a live test never waits for it */
	w->block = loop->clock->mode == TC_CLOCK_MAX || o->block ||
		   (loop->clock->mode == TC_CLOCK_SCALED && loop->may_slip);
	w->air_min_stale_s = w->block ? 0
					: AIR_STALE_MIN_WALL_S *
						  (loop->clock->mode == TC_CLOCK_SCALED ? loop->clock->speed : 1.0);
	if ((rc = tc_twin_cfg_load(&w->tcfg, cfg)) < 0 ||
	    (rc = tc_flags_cfg_load(&w->fcfg, cfg)) < 0 ||
	    (rc = tc_monitor_cfg_load(&w->mcfg, cfg)) < 0)
		goto fail;
	tc_monitor_layout_from_config(&w->lay, cfg);
	w->cols = tc_monitor_cols(&w->lay);
	w->rowbuf = calloc((size_t)w->cols, sizeof(double));
	if (!w->rowbuf) {
		rc = tc_err(-ENOMEM, "out of memory");
		goto fail;
	}
	w->air_mode = strcmp(w->tcfg.air, "auto") == 0	   ? AIR_AUTO
		      : strcmp(w->tcfg.air, "chamber") == 0 ? AIR_CHAMBER
							    : AIR_CHANNEL;
	w->need_zero = cfg->balance_scans;
	w->zeroed = w->need_zero <= 0;
	if (!o->no_twin && strcmp(w->tcfg.model, "none") != 0) {
		rc = tc_twin_start(&w->twin, &w->tcfg, cfg, w->period, w->block);
		if (rc < 0)
			goto fail;
		if ((rc = tc_metrics_init(&w->tm, cfg)) < 0)
			goto fail;
		w->have_tm = 1;
	}
	tc_flags_init(&w->flags, &w->fcfg, cfg, flag_emit, w);
	if (o->monitor) {
		if (o->monitor[0])
			tc_strlcpy(w->mcfg.listen, o->monitor, sizeof(w->mcfg.listen));
		rc = tc_monitor_start(&w->mon, &w->mcfg, &w->lay, o->source ? o->source : "run",
				      !o->read_only);
		if (rc < 0)
			goto fail;
		tc_monitor_announce(w->mon);
	}
	obs = (struct tc_run_observer){.ctx = w, .scan = on_scan, .chamber = on_chamber,
				       .event = on_event, .finish = on_finish};
	if ((rc = tc_run_add_observer(r, &obs)) < 0)
		goto fail;
	rc = tc_loop_add_timer(loop, 0.0, w->period < 0.5 ? w->period : 0.5, poll_actions, w);
	if (rc < 0)
		goto fail;
	*out = w;
	return 0;
fail:
	tc_watch_destroy(w);
	return rc;
}

void tc_watch_after(struct tc_watch *w)
{
	struct tc_twin_stats ts;

	if (!w)
		return;
	if (w->twin) {
		tc_twin_get_stats(w->twin, &ts);
		fprintf(stderr,
			"tcrig: twin \"%s\": %llu predictions in %.2f s of compute; lead over the scans "
			"min %.1f s, mean %.1f s; %llu scans waited (longest %.1f s)\n",
			w->tcfg.model, (unsigned long long)ts.rows, ts.compute_s,
			ts.lead_n ? ts.lead_min_s : NAN, ts.lead_n ? ts.lead_sum_s / ts.lead_n : NAN,
			(unsigned long long)ts.late, ts.max_lag_s);
		if (w->input.spells)
			fprintf(stderr,
				"tcrig: twin \"%s\": its air input was degraded %.0f s in %d "
				"spells (predictions marked in /twin/input; no deviation flag "
				"from them)\n",
				w->tcfg.model, tc_air_degraded_s(&w->input, w->last_scan_t),
				w->input.spells);
		if (ts.dropped_air)
			fprintf(stderr, "tcrig: twin \"%s\": %llu air readings not used (its input "
					"queue was full: rig.twin.queue)\n",
				w->tcfg.model, (unsigned long long)ts.dropped_air);
		if (ts.solve.have)
			fprintf(stderr,
				"tcrig: twin \"%s\": %ld mechanics steps, %ld above the "
				"unbalanced-force ratio %.2g; worst %.2g at %.0f s (step %ld), %.1f "
				"iterations a step (at most %d) (/twin's solve_* attributes)\n",
				w->tcfg.model, ts.solve.steps, ts.solve.unconverged,
				ts.solve.tolerance, ts.solve.worst_ratio, ts.solve.worst_t_s,
				ts.solve.worst_step, ts.solve.mean_iterations,
				ts.solve.max_iterations);
	}
	if (w->flags.deviations || w->flags.faults)
		fprintf(stderr, "tcrig: %llu deviation flags, %llu sensor faults (see /events)\n",
			(unsigned long long)w->flags.deviations, (unsigned long long)w->flags.faults);
	if (w->mon && w->mcfg.linger_s > 0) {
		struct sigaction sa;
		double until = tc_wall_now() + w->mcfg.linger_s;

		memset(&sa, 0, sizeof(sa));
		sa.sa_handler = on_linger_signal;
		sigaction(SIGINT, &sa, NULL);
		sigaction(SIGTERM, &sa, NULL);
		fprintf(stderr, "tcrig: the test has ended; the monitor stays up %.0f s (Ctrl-C ends "
				"it)\n",
			w->mcfg.linger_s);
		while (tc_wall_now() < until && !linger_stop)
			usleep(100 * 1000);
	}
}

void tc_watch_twin_stats(struct tc_watch *w, struct tc_twin_stats *st)
{
	memset(st, 0, sizeof(*st));
	if (w && w->twin)
		tc_twin_get_stats(w->twin, st);
}

struct tc_monitor *tc_watch_monitor(struct tc_watch *w)
{
	return w ? w->mon : NULL;
}

void tc_watch_destroy(struct tc_watch *w)
{
	if (!w)
		return;
	tc_monitor_stop(w->mon);
	tc_twin_stop(w->twin);
	if (w->have_tm)
		tc_metrics_free(&w->tm);
	free(w->wq);
	free(w->rowbuf);
	free(w);
}
