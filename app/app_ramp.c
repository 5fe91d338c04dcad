/*
 * app_ramp.c - the ramp controller and the chamber's safety rules (app_ramp.h says what they
 * are). Every set point any part of tcrig sends to a chamber goes through tc_safety_clamp here,
 * and every reading is checked here before anything acts on it.
 */
#include "app_ramp.h"

#include <string.h>

/* ---- safety ------------------------------------------------------------------------------- */

void tc_safety_init(struct tc_safety *s, double min_C, double max_C, double max_rate_C_per_h)
{
	s->min_C = min_C;
	s->max_C = max_C;
	s->max_rate_C_per_s = fabs(max_rate_C_per_h) / 3600.0;
	s->last_C = s->last_t = NAN;
}

static double clamp_limits(const struct tc_safety *s, double v, unsigned *why)
{
	if (v < s->min_C) {
		*why |= TC_SAFE_LIMIT;
		return s->min_C;
	}
	if (v > s->max_C) {
		*why |= TC_SAFE_LIMIT;
		return s->max_C;
	}
	return v;
}

double tc_safety_clamp(const struct tc_safety *s, double t, double want_C, unsigned *why)
{
	double v = want_C;

	*why = 0;
	if (!isfinite(v)) {
		*why |= TC_SAFE_NAN;
		if (!isfinite(s->last_C))
			return NAN; /* nothing safe to write */
		v = s->last_C;
	}
	v = clamp_limits(s, v, why);
	if (isfinite(s->last_C) && isfinite(s->last_t)) {
		double dt = t > s->last_t ? t - s->last_t : 0.0, step = s->max_rate_C_per_s * dt;

		if (v > s->last_C + step) {
			v = s->last_C + step;
			*why |= TC_SAFE_RATE;
		} else if (v < s->last_C - step) {
			v = s->last_C - step;
			*why |= TC_SAFE_RATE;
		}
		/* a start outside the limits: the limits win over the rate */
		v = clamp_limits(s, v, why);
	}
	return v;
}

void tc_safety_confirm(struct tc_safety *s, double t, double sp_C)
{
	s->last_C = sp_C;
	s->last_t = t;
}

int tc_safety_air_plausible(const struct tc_safety *s, double air_C)
{
	return isfinite(air_C) && air_C >= s->min_C - TC_SAFE_AIR_MARGIN_C &&
	       air_C <= s->max_C + TC_SAFE_AIR_MARGIN_C;
}

int tc_safety_check_program(const struct tc_safety *s, const struct tc_program_cfg *p,
			    const char *where)
{
	double lo = fmin(p->initial_C, p->final_C), hi = fmax(p->initial_C, p->final_C);
	double rate = fabs(p->ramp_C_per_s);

	if (lo < s->min_C || hi > s->max_C)
		return tc_err(-EINVAL,
			      "%s: the program (%g to %g °C) would take the chamber outside its safe "
			      "range [%g, %g] °C (rig.chamber.min_C, max_C); refusing to start",
			      where, p->initial_C, p->final_C, s->min_C, s->max_C);
	if (rate > s->max_rate_C_per_s * (1 + 1e-9))
		return tc_err(-EINVAL,
			      "%s: the program's ramp (%g °C/h) is faster than the chamber's safe "
			      "rate %g °C/h (rig.chamber.max_rate_C_per_h); refusing to start",
			      where, p->ramp_C_per_s * 3600.0, s->max_rate_C_per_s * 3600.0);
	return 0;
}

/* ---- configuration ------------------------------------------------------------------------ */

int tc_ramp_cfg_load(struct tc_ramp_cfg *c, const struct tc_config *cfg)
{
	const config_setting_t *g = config_lookup(cfg->tree, "rig.chamber");
	struct tc_cfg_ctx cx = {.label = cfg->path};
	int rc;

	c->period_s = cfg->chamber.period_s;
	c->hold_band_C = 2.0;
	c->retry_max_s = 60.0;
	c->air_check_C = 2.0;
	if (!g)
		return 0;
	if ((rc = tc_cfg_number(&cx, g, "ramp_hold_band_C", 0, 2.0, 0.05, 50,
				"°C (the air may lag the ramp by this much before it is held)",
				&c->hold_band_C)) < 0 ||
	    (rc = tc_cfg_number(&cx, g, "retry_max_s", 0, 60.0, 0.1, 3600,
				"s (longest wait between attempts to reach a lost controller)",
				&c->retry_max_s)) < 0 ||
	    (rc = tc_cfg_number(&cx, g, "air_check_C", 0, 2.0, 0, 50,
				"°C (largest disagreement of the controller's air and T-air; 0: off)",
				&c->air_check_C)) < 0)
		return rc;
	return 0;
}

/* ---- the ramp controller ------------------------------------------------------------------ */

static void ramp_event(struct tc_ramp *rp, double t, double value, const char *fmt, ...)
	__attribute__((format(printf, 4, 5)));

static void ramp_event(struct tc_ramp *rp, double t, double value, const char *fmt, ...)
{
	struct tc_event ev;
	va_list ap;

	tc_event_make(&ev, t, TC_EV_ALARM, "chamber", value, "%s", "");
	va_start(ap, fmt);
	vsnprintf(ev.text, sizeof(ev.text), fmt, ap);
	va_end(ap);
	if (rp->h.event)
		rp->h.event(rp->h.ctx, &ev);
}

int tc_ramp_init(struct tc_ramp *rp, const struct tc_config *cfg, const struct tc_ramp_cfg *c,
		 struct tc_chamber *ch, const struct tc_ramp_hooks *h, double start_C)
{
	unsigned why;
	int rc;

	memset(rp, 0, sizeof(*rp));
	rp->c = *c;
	rp->h = *h;
	rp->ch = ch;
	rp->link_ok = 1;
	rp->tair = rp->last_air = NAN;
	rp->ramp_sign = cfg->program.ramp_C_per_s < 0 ? 1.0 : -1.0;
	tc_safety_init(&rp->safety, cfg->chamber.min_C, cfg->chamber.max_C,
		       cfg->chamber.max_rate_C_per_h);
	rc = tc_safety_check_program(&rp->safety, &cfg->program, cfg->path);
	if (rc < 0)
		return rc;
	/* The chamber's current set point is where the rate limit starts from. */
	if (isfinite(start_C))
		tc_safety_confirm(&rp->safety, 0.0, clamp_limits(&rp->safety, start_C, &why));
	return 0;
}

void tc_ramp_note_tair(struct tc_ramp *rp, double tair_C)
{
	rp->tair = tair_C;
}

static void apply_hold(struct tc_ramp *rp, double t)
{
	int h = rp->held_track || rp->held_link;

	if (h == rp->hold_out)
		return;
	if (h)
		rp->held_since = t;
	else
		rp->st.held_s += t - rp->held_since;
	rp->hold_out = h;
	if (rp->h.hold)
		rp->h.hold(rp->h.ctx, h);
}

static void link_lost(struct tc_ramp *rp, double t, const char *why)
{
	if (rp->link_ok) {
		rp->link_ok = 0;
		rp->lost_since = t;
		rp->st.outages++;
		rp->backoff_s = rp->c.period_s;
		rp->held_link = 1;
		rp->lost_reminders = 0;
		ramp_event(rp, t, rp->safety.last_C,
			   "controller lost; chamber left at its last set point %.2f °C, ramp "
			   "held, retrying: %s",
			   rp->safety.last_C, why);
	} else {
		rp->backoff_s = fmin(rp->backoff_s * 2, rp->c.retry_max_s);
		if (t - rp->lost_since >= 3600.0 * (rp->lost_reminders + 1)) {
			rp->lost_reminders++;
			ramp_event(rp, t, t - rp->lost_since,
				   "controller still lost after %.0f s: %s; the test goes on without "
				   "it until it answers or the operator aborts",
				   t - rp->lost_since, why);
		}
		tc_debug("chamber: still no controller at %.0f s (%s); next try in %.0f s", t, why,
			 rp->backoff_s);
	}
	/* the wait counts from when the attempt gave up (its timeouts take time too) */
	rp->next_try_t = (rp->h.now ? fmax(t, rp->h.now(rp->h.ctx)) : t) + rp->backoff_s;
}

static void link_back(struct tc_ramp *rp, double t, double air_C)
{
	double lost = t - rp->lost_since;

	rp->link_ok = 1;
	rp->held_link = 0;
	rp->st.lost_s += lost;
	ramp_event(rp, t, lost,
		   "controller answering again after %.0f s; set point %.2f °C confirmed, air "
		   "%.2f °C; the ramp goes on from there",
		   lost, rp->safety.last_C, air_C);
}

static void reject(struct tc_ramp *rp, double t, double value, const char *what)
{
	rp->st.rejected++;
	ramp_event(rp, t, value, "reply rejected: %s", what);
}

static void track(struct tc_ramp *rp, double t, double program_sp, enum tc_phase phase,
		  double air)
{
	double lag = (air - program_sp) * rp->ramp_sign, band = rp->c.hold_band_C;

	if (!isfinite(air))
		return;
	if (!rp->held_track && phase == TC_PHASE_RAMP && lag > band) {
		rp->held_track = 1;
		rp->st.holds++;
		ramp_event(rp, t, lag,
			   "ramp held: air %.2f °C is %.2f °C behind the program's %.2f °C (band "
			   "%.2f °C)",
			   air, lag, program_sp, band);
	} else if (rp->held_track && (lag < band / 2 || phase != TC_PHASE_RAMP)) {
		rp->held_track = 0;
		ramp_event(rp, t, lag,
			   "ramp resumed: air %.2f °C is within %.2f °C of the program's %.2f °C "
			   "after %.0f s held",
			   air, band / 2, program_sp, t - rp->held_since);
	}
}

static void cross_check(struct tc_ramp *rp, double t, double air)
{
	double d;

	if (rp->c.air_check_C <= 0 || !isfinite(air) || !isfinite(rp->tair))
		return;
	d = air - rp->tair;
	if (!rp->air_disagree && fabs(d) > rp->c.air_check_C) {
		rp->air_disagree = 1;
		ramp_event(rp, t, d,
			   "the controller reads %.2f °C but T-air %.2f °C: %.2f °C apart (its "
			   "sensor drifting?)",
			   air, rp->tair, d);
	} else if (rp->air_disagree && fabs(d) < rp->c.air_check_C / 2) {
		rp->air_disagree = 0;
		ramp_event(rp, t, d, "the controller's air and T-air agree again (%.2f °C apart)",
			   d);
	}
}

int tc_ramp_step(struct tc_ramp *rp, double t, double program_sp_C, enum tc_phase phase,
		 struct tc_ramp_tick *out)
{
	struct tc_chamber_reading rd;
	unsigned why;
	double sp;
	int rc;

	*out = (struct tc_ramp_tick){.t = t, .setpoint_C = rp->safety.last_C, .readback_C = NAN,
				     .air_C = NAN, .output = NAN};
	if (!rp->link_ok && t < rp->next_try_t)
		return 0; /* waiting to retry: the chamber keeps what it has */

	sp = tc_safety_clamp(&rp->safety, t, program_sp_C, &why);
	if (why && !rp->limit_reported) {
		rp->st.limited++;
		ramp_event(rp, t, sp,
			   "set point %.3f °C wanted, %.3f °C sent: %s", program_sp_C, sp,
			   why & TC_SAFE_NAN	 ? "the program gave no set point"
			   : why & TC_SAFE_LIMIT ? "outside the safe limits"
						 : "faster than the safe rate");
	}
	rp->limit_reported = why != 0;
	if (!isfinite(sp))
		return 0;

	rc = rp->ch->ops->write_setpoint(rp->ch, t, sp);
	if (rc < 0) {
		if (rc == -EBADMSG)
			rp->st.mismatches++;
		link_lost(rp, t, tc_err_msg());
		apply_hold(rp, t);
		return 0;
	}
	rp->st.writes++;
	out->setpoint_C = sp;
	out->wrote = 1;

	rc = rp->ch->ops->read(rp->ch, t, &rd);
	if (rc < 0 && rc != -ERANGE) {
		link_lost(rp, t, tc_err_msg());
		apply_hold(rp, t);
		return 0;
	}
	if (rc == -ERANGE) {
		reject(rp, t, NAN, tc_err_msg());
		rd.air_C = rd.setpoint_C = rd.output = NAN;
	} else if (isfinite(rd.setpoint_C) &&
		   fabs(rd.setpoint_C - sp) > 0.05 + 1e-6 * fabs(sp)) {
		/* a controller that holds another set point than the one written is not ours */
		rp->st.mismatches++;
		char why_text[160];
		snprintf(why_text, sizeof(why_text),
			 "its set point reads back %.3f °C after %.3f °C was written",
			 rd.setpoint_C, sp);
		out->readback_C = rd.setpoint_C;
		link_lost(rp, t, why_text);
		apply_hold(rp, t);
		return 0;
	}
	out->readback_C = rd.setpoint_C;
	tc_safety_confirm(&rp->safety, t, sp);
	if (rc == 0 && !tc_safety_air_plausible(&rp->safety, rd.air_C)) {
		char what[160];
		snprintf(what, sizeof(what), "air reading %g °C outside the plausible [%g, %g] °C",
			 rd.air_C, rp->safety.min_C - TC_SAFE_AIR_MARGIN_C,
			 rp->safety.max_C + TC_SAFE_AIR_MARGIN_C);
		reject(rp, t, rd.air_C, what);
		rd.air_C = NAN;
	}
	out->air_C = rd.air_C;
	out->output = isfinite(rd.output) && fabs(rd.output) <= 100.5 ? rd.output : NAN;
	if (isfinite(rd.air_C))
		rp->last_air = rd.air_C;
	if (!rp->link_ok)
		link_back(rp, rp->h.now ? fmax(t, rp->h.now(rp->h.ctx)) : t, rd.air_C);
	track(rp, t, program_sp_C, phase, rd.air_C);
	cross_check(rp, t, rd.air_C);
	apply_hold(rp, t);
	return 0;
}

void tc_ramp_finish(struct tc_ramp *rp, double t)
{
	if (!rp->link_ok) {
		rp->st.lost_s += t - rp->lost_since;
		rp->lost_since = t;
	}
	if (rp->hold_out) {
		rp->st.held_s += t - rp->held_since;
		rp->held_since = t;
	}
	if (rp->st.outages || rp->st.rejected)
		ramp_event(rp, t, rp->st.lost_s,
			   "test marked: %.0f s without its controller in %llu outage%s, %llu "
			   "repl%s rejected",
			   rp->st.lost_s, (unsigned long long)rp->st.outages,
			   rp->st.outages == 1 ? "" : "s", (unsigned long long)rp->st.rejected,
			   rp->st.rejected == 1 ? "y" : "ies");
	tc_info("chamber: left holding %.2f °C; %llu set points written; the ramp held %llu "
		"time%s for a lagging air, %.0f s in all with the controller's outages",
		rp->safety.last_C, (unsigned long long)rp->st.writes,
		(unsigned long long)rp->st.holds, rp->st.holds == 1 ? "" : "s", rp->st.held_s);
}
