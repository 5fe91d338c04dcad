/*
 * film.c - a finite convective film coefficient on the faces open to the chamber air
 * (EFFECTS.md 1.4): −k ∂T/∂n = h (T − T_air) instead of the face sitting at the air temperature.
 * Still air in a chamber gives h ≈ 10–30 W/(m²·K) (EFFECTS.md marks this as inference: no source
 * was found), a time constant ρcV/(hA) of 20–60 min for the beams and a lag of several °C on a
 * −10 °C/h ramp.
 *
 * The parameter is the film's resistance R = 1/h in m²·K/kW, so that R = 0 is the face at the
 * air (the effect off) and the model's response is smooth from there (the diagnosis takes
 * sensitivities at the effect's "off" point).
 *
 * Where it shows: the surface sensors lag the air in the ramp and the residual decays
 * exponentially in the holds when the twin runs on the chamber air; strains lag the same way.
 */
#include "../twin_effects.h"

#include <math.h>

enum { P_R };

static const struct tc_effect_param params[] = {
	{"resistance_m2K_kW", 50.0, 0.0, 1000.0, "m²·K/kW", "film resistance 1/h (50: h = 20 W/(m²·K))"},
};

static void film_boundary(const double *p, struct tc_thermal_bc *bc)
{
	double R = p[P_R] * 1e-3; /* m²·K/W */
	double h = R > 0 ? 1.0 / R : INFINITY;

	/* in series with what the face had (at the air: the film alone) */
	double old = bc->h_W_m2K[TC_FACE_EXPOSED];
	bc->h_W_m2K[TC_FACE_EXPOSED] = isinf(old) ? h : (old > 0 ? 1.0 / (1.0 / old + R) : 0.0);
}

const struct tc_effect_ops tc_effect_film = {
	.name = "film",
	.summary = "finite convective film coefficient on the faces open to the air (thermal lag)",
	.nparam = (int)TC_ARRAY_SIZE(params),
	.param = params,
	.hooks = TC_HOOK_BOUNDARY,
	.boundary = film_boundary,
};
