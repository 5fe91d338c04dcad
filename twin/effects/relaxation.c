/*
 * relaxation.c - viscoelastic stress relaxation of the asphalt (EFFECTS.md 1.1): the zone's
 * modulus E split into a relaxing part g·E and a lasting part (1 − g)·E, with an Arrhenius
 * time–temperature shift below the reference temperature (E_a ≈ 261 kJ/mol for asphalt
 * binders below their defining temperature, EFFECTS.md [9]).
 *
 * The relaxing part is a spectrum of Maxwell arms (a generalized Maxwell solid, the Prony
 * series of an asphalt's relaxation modulus): with `decades` = 0 one arm of time τ (the
 * standard linear solid); with `decades` = w > 0, n = 1 + ⌈w⌉ arms (at most 12, about one per
 * decade, as Prony fits of asphalt space them: Park and Schapery, Int. J. Solids Struct. 36,
 * 1999), of g/n each, each at the middle (in log τ) of its 1/n of a box of w decades centred
 * on τ: the box spectrum (Tobolsky's), whose relaxation modulus under a held strain is
 *
 *   E(t)/E = (1 − g) + g/(w ln 10) · [E₁(t/τ_max) − E₁(t/τ_min)],   τ_max/τ_min = 10^w
 *
 * (E₁ the exponential integral); the n arms give it within 1 % of g at any time (0.9 % at
 * w = 1, 0.6 % at 6). A single arm relaxes within a decade or so of its time and
 * the Arrhenius shift moves that decade by two for 10 °C; a spectrum keeps part of the binder
 * relaxing at each temperature of a test, which is what a binder's master curve shows.
 *
 * Written as an inelastic eigenstrain ε_v = Σ ε_v,i of the zone, so the continuum stays
 * linear elastic with modulus E: σ = E(ε_m − ε_v), ε_m the zone's mechanical strain. Arm i
 * (stiffness g_i E, dashpot strain ε_d,i) is ε_v,i = g_i ε_d,i, and dε_d,i/dt = (ε_m − ε_d,i)/τ_i:
 *
 *   dε_v,i/dt = (g_i ε_m − ε_v,i) / τ_i(T),   integrated over a step with ε_m = σ/E + ε_v of the
 *   last solve held:  ε_v,i ← g_i ε_m + (ε_v,i − g_i ε_m) · exp(−Δt / τ_i(T))
 *   τ_i(T) = τ_i · a_T,       log10 a_T = E_a / (2.303 R) · (1/T − 1/T_ref)   (T in K)
 *
 * Exact for a zone held at its strain (the restrained beam: the stress relaxes to (1 − g) of
 * itself, whatever the step), and under a held stress the steps converge to the creep limit
 * ε_v = g/(1 − g) σ/E; unconditionally stable. (The form that holds σ over the step instead
 * overshoots, and diverges for g above about ½, when steps are long against τ.)
 *
 * Where it shows: only where the beam carries stress, i.e. the composite (the free beam is
 * nearly stress-free); the restraint relaxes in the holds, roughly in log-time, faster near 0 °C
 * than at −20 °C. Off: g = 0.
 */
#include "../twin_effects.h"

#include <math.h>

enum { P_G, P_LOG_TAU, P_EA, P_TREF, P_DECADES };
enum { MAX_ARMS = 12 };

static const struct tc_effect_param params[] = {
	{"g", 0.3, 0.0, 0.95, "", "fraction of the modulus that relaxes"},
	{"log10_tau_s", 3.0, 0.0, 7.0, "log10 s", "relaxation time at the reference temperature"},
	{"Ea_kJ_mol", 261.0, 50.0, 400.0, "kJ/mol", "activation energy of the shift (Arrhenius)"},
	{"Tref_C", -10.0, -40.0, 40.0, "°C", "reference temperature of the relaxation time"},
	{"decades", 0.0, 0.0, MAX_ARMS - 1, "decades",
	 "width of the box spectrum of relaxation times, centred on tau (0: one arm)"},
};

static int arm_count(const double *p)
{
	int n = 1 + (int)ceil(p[P_DECADES] - 1e-9);

	return n < 1 ? 1 : n > MAX_ARMS ? MAX_ARMS : n;
}

/* log10 of arm i's time at the reference temperature: the middle of its 1/n of the box */
static double arm_log_tau(const double *p, int i, int n)
{
	if (n == 1)
		return p[P_LOG_TAU];
	return p[P_LOG_TAU] + p[P_DECADES] * ((i + 0.5) / n - 0.5);
}

static double log10_shift(const double *p, double T_C)
{
	const double R = 8.314462618e-3; /* kJ/(mol·K) */
	double inv = 1.0 / (T_C + 273.15) - 1.0 / (p[P_TREF] + 273.15);

	return p[P_EA] / (2.302585093 * R) * inv;
}

static void relaxation_update(const double *p, struct tc_zone_ctx *z, double deps[6])
{
	int n = arm_count(p);
	double g = p[P_G], shift, gi;

	for (int c = 0; c < 6; c++)
		deps[c] = 0;
	if (g <= 0 || z->dt_s <= 0 || !(z->E_Pa > 0))
		return;
	shift = log10_shift(p, z->T_C);
	gi = g / n;
	for (int c = 0; c < 6; c++) {
		double ev = 0, em;

		for (int i = 0; i < n; i++)
			ev += z->state[6 * i + c];
		em = z->sig[c] / z->E_Pa + ev; /* the mechanical strain of the last solve */
		for (int i = 0; i < n; i++) {
			double *s = &z->state[6 * i + c];
			double decay = exp(-z->dt_s / pow(10.0, arm_log_tau(p, i, n) + shift));
			double next = gi * em + (*s - gi * em) * decay;

			deps[c] += next - *s;
			*s = next;
		}
	}
}

const struct tc_effect_ops tc_effect_relaxation = {
	.name = "relaxation",
	.summary = "viscoelastic stress relaxation (Maxwell arms, a box spectrum, Arrhenius shift)",
	.nparam = (int)TC_ARRAY_SIZE(params),
	.param = params,
	.hooks = TC_HOOK_STRESS_UPDATE,
	.nstate = 6 * MAX_ARMS,
	/* g and τ; E_a, T_ref and the spectrum's width are the binder's, not the session's */
	.nfit = 2,
	.stress_update = relaxation_update,
};
