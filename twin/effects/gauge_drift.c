/*
 * gauge_drift.c - zero drift of the strain gauges over time (EFFECTS.md 1.6): ε = ε_true + d₁·t
 * from the balance at the start of the test, one rate per gauge. A reversible zero shift is
 * distinct from a permanent drift (Vishay); long-term variability runs from 0.2 % to over 1 %;
 * d₁ of 1–5 µε/h is EFFECTS.md's inference for bonded foil gauges in a 9-hour test.
 *
 * One parameter per channel of the rig (rate_0 is the first channel in rig.channels, and so on);
 * only strain channels use theirs. The diagnosis fits the rates whose channels are strain gauges
 * (the others have no effect and no sensitivity).
 *
 * Where it shows: proportional to time, visible in the holds where nothing else moves,
 * different for each gauge. Off: every rate 0.
 */
#include "../twin_effects.h"

#define NRATES TC_EFFECT_MAX_PARAMS

static const struct tc_effect_param params[NRATES] = {
#define RATE(i) {"rate_" #i, 0.0, -50.0, 50.0, "µε/h", "drift of channel " #i}
	RATE(0), RATE(1), RATE(2), RATE(3), RATE(4),  RATE(5),
	RATE(6), RATE(7), RATE(8), RATE(9), RATE(10), RATE(11),
#undef RATE
};

static void gauge_drift_measured(const double *p, struct tc_reading_ctx *r)
{
	if (r->is_strain && r->channel >= 0 && r->channel < NRATES)
		r->value += p[r->channel] * r->t_s / 3600.0;
}

const struct tc_effect_ops tc_effect_gauge_drift = {
	.name = "gauge_drift",
	.summary = "zero drift of each strain gauge, linear in time",
	.nparam = NRATES,
	.param = params,
	.hooks = TC_HOOK_MEASURED,
	.measured = gauge_drift_measured,
};
