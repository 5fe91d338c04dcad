/*
 * bond_softening.c - the tack-coat interlayer loses shear stiffness once it has slipped
 * (EFFECTS.md 1.7): bilinear, τ = K_s·s up to the onset slip δ₀, then the stiffness falls
 * linearly to (1 − loss)·K_s by 2δ₀ and stays there (irreversible: it follows the largest slip
 * the bond has seen), as the bilinear cohesive zone used for asphalt (Song–Paulino–Buttlar).
 * Tack-coat strength falls roughly exponentially with temperature (Du 2015); the onset here is
 * a single slip, the simplest form that the data can identify.
 *
 * Acts on every interlayer bond: shear stiffness and strength scaled, normal stiffness kept.
 *
 * Where it shows: the composite only; a kink of the composite's strain toward the free beam's
 * slope once the interface has slipped δ₀, the gauges diverging with depth. Off: loss = 0.
 */
#include "../twin_effects.h"

#include <math.h>

enum { P_LOSS, P_ONSET };

static const struct tc_effect_param params[] = {
	{"loss", 0.5, 0.0, 1.0, "", "fraction of the bond's shear stiffness lost when softened"},
	{"onset_um", 5.0, 0.05, 1000.0, "µm", "slip at which softening begins"},
};

static void bond_softening_interlayer(const double *p, struct tc_bond_ctx *b)
{
	double d0 = p[P_ONSET] * 1e-6;
	double x = (fabs(b->max_shear_m) - d0) / d0;
	double f = x <= 0 ? 0.0 : x >= 1 ? 1.0 : x;
	double scale = 1.0 - p[P_LOSS] * f;

	b->ks_scale *= scale;
	b->strength_scale *= scale;
}

const struct tc_effect_ops tc_effect_bond_softening = {
	.name = "bond_softening",
	.summary = "interlayer bond loses shear stiffness after slipping (irreversible)",
	.nparam = (int)TC_ARRAY_SIZE(params),
	.param = params,
	.hooks = TC_HOOK_INTERLAYER,
	.interlayer = bond_softening_interlayer,
};
