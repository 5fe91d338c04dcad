/*
 * bond_softening.c - the tack-coat interlayer loses shear stiffness once it has slipped
 * (EFFECTS.md 1.7): bilinear, τ = K_s·s up to the onset slip δ₀, then the stiffness falls
 * linearly to a residual fraction of K_s by 2δ₀ and stays there (irreversible: it follows the
 * largest slip the bond has seen), as the bilinear cohesive zone used for asphalt
 * (Song–Paulino–Buttlar). Tack-coat strength falls roughly exponentially with temperature
 * (Du 2015); the onset here is a single slip, the simplest form the data can identify.
 *
 * The residual is given as log10 of the fraction kept: the coarse-grained coat of this twin is
 * stiff (contact and bond moduli over a millimetre, ~5 × 10¹¹ Pa/m, against the ~2 × 10⁹ Pa/m
 * of the gravel's shear under it), so the restraint only feels the bond once it has lost most
 * of its stiffness, and the interesting range spans decades. Slips at the interface are then
 * of the order of 0.1 µm, which sets the onset's range.
 *
 * Acts on every interlayer bond: shear stiffness and strength scaled, normal stiffness kept.
 *
 * Where it shows: the composite only; a kink of the composite's strain toward the free beam's
 * slope once the interface has slipped δ₀, the gauges diverging with depth. Off: log10_kept 0.
 */
#include "../twin_effects.h"

#include <math.h>

enum { P_KEPT, P_ONSET };

static const struct tc_effect_param params[] = {
	{"log10_kept", -1.0, -4.0, 0.0, "log10", "log10 of the shear stiffness kept once softened"},
	{"onset_um", 0.1, 0.005, 10.0, "µm", "slip at which softening begins"},
};

static void bond_softening_interlayer(const double *p, struct tc_bond_ctx *b)
{
	double d0 = p[P_ONSET] * 1e-6;
	double x = (fabs(b->max_shear_m) - d0) / d0;
	double f = x <= 0 ? 0.0 : x >= 1 ? 1.0 : x;
	double scale = 1.0 - (1.0 - pow(10.0, p[P_KEPT])) * f;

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
