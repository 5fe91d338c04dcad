/*
 * relaxation.c - viscoelastic stress relaxation of the asphalt (EFFECTS.md 1.1): a standard
 * linear solid, the zone's modulus E split into a relaxing part g·E (a Maxwell arm with time
 * constant τ) and a lasting part (1 − g)·E, with an Arrhenius time–temperature shift below the
 * reference temperature (E_a ≈ 261 kJ/mol for asphalt binders below their defining temperature,
 * EFFECTS.md [9]).
 *
 * Written as an inelastic eigenstrain ε_v of the zone, so the continuum stays linear elastic
 * with modulus E: σ = E(ε − ε_th − ε_v) and dε_v/dt = (g σ/E − (1 − g) ε_v) / τ(T), which is the
 * solid's response exactly. Integrated over a step with σ held at the last solve's value
 * (exponential, unconditionally stable):
 *
 *   ε_v∞ = g/(1 − g) · σ/E,   ε_v ← ε_v∞ + (ε_v − ε_v∞) · exp(−(1 − g) Δt / τ(T))
 *   τ(T) = τ_ref · a_T,       log10 a_T = E_a / (2.303 R) · (1/T − 1/T_ref)   (T in K)
 *
 * Where it shows: only where the beam carries stress, i.e. the composite (the free beam is
 * nearly stress-free); the restraint relaxes in the holds, roughly in log-time, faster near 0 °C
 * than at −20 °C. Off: g = 0.
 */
#include "../twin_effects.h"

#include <math.h>

enum { P_G, P_LOG_TAU, P_EA, P_TREF };

static const struct tc_effect_param params[] = {
	{"g", 0.3, 0.0, 0.95, "", "fraction of the modulus that relaxes"},
	{"log10_tau_s", 3.0, 0.0, 7.0, "log10 s", "relaxation time at the reference temperature"},
	{"Ea_kJ_mol", 261.0, 50.0, 400.0, "kJ/mol", "activation energy of the shift (Arrhenius)"},
	{"Tref_C", -10.0, -40.0, 40.0, "°C", "reference temperature of the relaxation time"},
};

static double relaxation_time(const double *p, double T_C)
{
	const double R = 8.314462618e-3; /* kJ/(mol·K) */
	double inv = 1.0 / (T_C + 273.15) - 1.0 / (p[P_TREF] + 273.15);

	return pow(10.0, p[P_LOG_TAU] + p[P_EA] / (2.302585093 * R) * inv);
}

static void relaxation_update(const double *p, struct tc_zone_ctx *z, double deps[6])
{
	double g = p[P_G], tau, decay;

	if (g <= 0 || z->dt_s <= 0 || !(z->E_Pa > 0)) {
		for (int i = 0; i < 6; i++)
			deps[i] = 0;
		return;
	}
	tau = relaxation_time(p, z->T_C);
	decay = exp(-(1.0 - g) * z->dt_s / tau);
	for (int i = 0; i < 6; i++) {
		double inf = g / (1.0 - g) * z->sig[i] / z->E_Pa;
		double next = inf + (z->state[i] - inf) * decay;

		deps[i] = next - z->state[i];
		z->state[i] = next;
	}
}

const struct tc_effect_ops tc_effect_relaxation = {
	.name = "relaxation",
	.summary = "viscoelastic stress relaxation (standard linear solid, Arrhenius shift)",
	.nparam = (int)TC_ARRAY_SIZE(params),
	.param = params,
	.hooks = TC_HOOK_STRESS_UPDATE,
	.nstate = 6,
	.nfit = 2, /* g and τ; E_a and T_ref are the binder's, not the session's */
	.stress_update = relaxation_update,
};
