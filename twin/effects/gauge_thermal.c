/*
 * gauge_thermal.c - the strain gauge's apparent strain with temperature (thermal output,
 * EFFECTS.md 1.5): a foil gauge matched to one material (self-temperature-compensated, STC)
 * reads ε_app = [β_G/F_G + (1+K_t)/(1−ν₀K_t)(α_S − α_G)]·ΔT on another; Vishay's TN-504 gives the
 * form, and a gauge measures α_S − α_ref rather than α_S. On asphalt (α ≈ 30–45 ×10⁻⁶/°C) with a
 * gauge matched near 12 ×10⁻⁶/°C, uncompensated, the reading is the specimen's strain plus
 * β·(T − T0) with β ≈ −12 µε/°C: +360 µε (less apparent contraction) at ΔT = −30 °C.
 *
 * Acts on the measured value of every strain gauge, with the gauge's own temperature.
 *
 * Where it shows: in proportion to the temperature change, the same in every test and at both
 * depths, on every beam including the reference: it is confounded with the mixture's α in
 * free-beam data (only a gauge on a material of known α, such as the reference beam of a
 * calibrated material, tells them apart). Off: β = 0.
 */
#include "../twin_effects.h"

enum { P_BETA };

static const struct tc_effect_param params[] = {
	{"beta_ue_C", -12.0, -50.0, 50.0, "µε/°C", "apparent strain per °C from the start"},
};

static void gauge_thermal_measured(const double *p, struct tc_reading_ctx *r)
{
	if (r->is_strain)
		r->value += p[P_BETA] * (r->T_C - r->T0_C);
}

const struct tc_effect_ops tc_effect_gauge_thermal = {
	.name = "gauge_thermal",
	.summary = "strain gauge thermal output (apparent strain proportional to ΔT)",
	.nparam = (int)TC_ARRAY_SIZE(params),
	.param = params,
	.hooks = TC_HOOK_MEASURED,
	.measured = gauge_thermal_measured,
};
