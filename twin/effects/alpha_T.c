/*
 * alpha_T.c - the asphalt's contraction coefficient as a function of temperature, with a glass
 * transition (Bahia–Anderson form, EFFECTS.md 1.2):
 *
 *   F(T, d) = α_g(d)·(T − T_g) + w·(α_l(d) − α_g(d))·ln(1 + e^((T − T_g)/w))
 *   ε_th(T, d) = F(T, d) − F(T_ref, d)            (µε; contraction negative)
 *   α(T, d) = dF/dT = α_g + (α_l − α_g) / (1 + e^(−(T − T_g)/w))
 *
 * α_l is the coefficient well above T_g, α_g well below; nothing orders them, so the effect
 * describes a coefficient that falls on cooling (the textbook glass transition) or one that
 * rises (RIG.md's free rows: SMA13 at 1/5 is 36 ×10⁻⁶/°C from +10 to 0 °C and 46 below).
 *
 * Depth: α_l and α_g are given at the top surface (d = 0) and at the bottom (d = 1) and vary
 * linearly in between; T_g and w are the binder's and common to the depth. The free beams'
 * gauges at 1/5 and 3/5 disagree by 4–8 ×10⁻⁶/°C in RIG.md's Table 3 at a uniform temperature:
 * the mixture's coefficient itself differs through the depth (compaction leaves the top richer
 * in binder and the bottom denser in aggregate), while the glass transition is the binder's.
 * Six parameters, six free-beam values per mixture; the shipped materials carry the fit.
 */
#include "../twin_effects.h"

#include <math.h>

enum { P_TG, P_W, P_AL_TOP, P_AL_BOT, P_AG_TOP, P_AG_BOT };

static const struct tc_effect_param params[] = {
	{"Tg_C", -5.0, -60.0, 40.0, "°C", "glass transition temperature"},
	{"width_C", 3.0, 0.2, 40.0, "°C", "width of the transition"},
	{"alpha_l_top", 30.0, 0.0, 300.0, "10⁻⁶/°C", "α above T_g at the top surface"},
	{"alpha_l_bottom", 30.0, 0.0, 300.0, "10⁻⁶/°C", "α above T_g at the bottom"},
	{"alpha_g_top", 30.0, 0.0, 300.0, "10⁻⁶/°C", "α below T_g at the top surface"},
	{"alpha_g_bottom", 30.0, 0.0, 300.0, "10⁻⁶/°C", "α below T_g at the bottom"},
};

static double softplus(double x)
{
	return x > 30.0 ? x : log1p(exp(x));
}

static double F(const double *p, double T, double d)
{
	double al = p[P_AL_TOP] + d * (p[P_AL_BOT] - p[P_AL_TOP]);
	double ag = p[P_AG_TOP] + d * (p[P_AG_BOT] - p[P_AG_TOP]);
	double w = p[P_W];

	return ag * (T - p[P_TG]) + w * (al - ag) * softplus((T - p[P_TG]) / w);
}

static double alpha_T_strain(const double *p, double T, double T_ref, double d, double base)
{
	(void)base; /* replaces the constant-α strain */
	return F(p, T, d) - F(p, T_ref, d);
}

const struct tc_effect_ops tc_effect_alpha_T = {
	.name = "alpha_T",
	.summary = "temperature-dependent contraction coefficient with a glass transition",
	.nparam = (int)TC_ARRAY_SIZE(params),
	.param = params,
	.hooks = TC_HOOK_THERMAL_STRAIN,
	.thermal_strain = alpha_T_strain,
};
