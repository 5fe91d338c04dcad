/*
 * sensor_lag.c - the temperature sensors lag the surface they sit on (EFFECTS.md 1.10): a
 * first-order sensor, τ_s dT_m/dt = T − T_m, reads behind a ramp by r·τ_s (thermocouple
 * response, novasolver.jp); in still air a sensor is about ten times slower than in liquid, and
 * a sensor taped to a surface has τ_s of 1–5 min (EFFECTS.md's inference).
 *
 * Acts on the measured value of every temperature sensor (not on the strain gauges), exactly
 * integrated between readings: T_m ← T + (T_m − T)·exp(−Δt/τ_s).
 *
 * Where it shows: a time shift of the temperature channels that flips sign at the ramp's ends
 * and is gone within about 5 τ_s into each hold; α computed against a lagging partner reads low
 * in the ramp. Off: τ_s = 0.
 */
#include "../twin_effects.h"

#include <math.h>

enum { P_TAU };
enum { S_TM, S_SEEN };

static const struct tc_effect_param params[] = {
	{"tau_s", 120.0, 0.0, 3600.0, "s", "time constant of the temperature sensors"},
};

static void sensor_lag_measured(const double *p, struct tc_reading_ctx *r)
{
	double *st = r->state;

	if (r->is_strain)
		return;
	if (!st[S_SEEN] || p[P_TAU] <= 0) {
		st[S_TM] = r->value;
		st[S_SEEN] = 1;
		return;
	}
	st[S_TM] = r->value + (st[S_TM] - r->value) * exp(-r->dt_s / p[P_TAU]);
	r->value = st[S_TM];
}

const struct tc_effect_ops tc_effect_sensor_lag = {
	.name = "sensor_lag",
	.summary = "temperature sensors lag the surface (first order)",
	.nparam = (int)TC_ARRAY_SIZE(params),
	.param = params,
	.hooks = TC_HOOK_MEASURED,
	.nstate = 2,
	.measured = sensor_lag_measured,
};
