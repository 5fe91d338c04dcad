/*
 * test_twin_effects.c - the effects registry (generated from twin/effects/) and alpha_T: the
 * registry knows alpha_T and names what it knows when asked for what it does not; alpha_T's
 * strain is zero at the reference, its slope is α_l well above T_g and α_g well below, at the
 * top and the bottom and linearly between, in either direction.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>
#include <string.h>

#include "tc_assert.h"

#include "../../twin/twin_effects.h"

static void registry_lists_alpha_T(void **state)
{
	const struct tc_effect_ops *e;
	char hooks[128];

	(void)state;
	assert_true(tc_effect_count() >= 1);
	e = tc_effect_find("alpha_T");
	assert_non_null(e);
	assert_string_equal(e->name, "alpha_T");
	assert_int_equal(e->nparam, 6);
	assert_true(e->hooks & TC_HOOK_THERMAL_STRAIN);
	tc_effect_hook_names(e->hooks, hooks, sizeof(hooks));
	assert_string_equal(hooks, "thermal strain");
	assert_ptr_equal(tc_effect_at(tc_effect_index("alpha_T")), e);
	assert_null(tc_effect_find("warp_drive"));
	assert_non_null(strstr(tc_err_msg(), "no effect \"warp_drive\""));
	assert_non_null(strstr(tc_err_msg(), "alpha_T"));
	/* every parameter's default lies within its bounds */
	for (int i = 0; i < tc_effect_count(); i++) {
		const struct tc_effect_ops *o = tc_effect_at(i);
		for (int k = 0; k < o->nparam; k++) {
			assert_true(o->param[k].def >= o->param[k].lo);
			assert_true(o->param[k].def <= o->param[k].hi);
		}
	}
}

static double slope(const struct tc_effect_ops *e, const double *p, double T, double d)
{
	return (e->thermal_strain(p, T + 0.01, 10, d, 0) - e->thermal_strain(p, T - 0.01, 10, d, 0)) /
	       0.02;
}

static void alpha_T_has_its_glass_transition(void **state)
{
	const struct tc_effect_ops *e = tc_effect_find("alpha_T");
	/* Tg, width, α_l top, bottom, α_g top, bottom: rising on cooling, as RIG.md's rows */
	const double p[6] = {-5, 2, 30, 20, 45, 35};
	const double q[6] = {-5, 2, 45, 35, 30, 20}; /* falling: the textbook direction */

	(void)state;
	assert_near(e->thermal_strain(p, 10, 10, 0.3, 0), 0, 1e-12);
	assert_near(slope(e, p, 40, 0), 30, 1e-3);
	assert_near(slope(e, p, 40, 1), 20, 1e-3);
	assert_near(slope(e, p, -40, 0), 45, 1e-3);
	assert_near(slope(e, p, -40, 1), 35, 1e-3);
	assert_near(slope(e, p, -40, 0.5), 40, 1e-3);
	assert_near(slope(e, p, -5, 0), 37.5, 1e-6); /* half-way at T_g */
	assert_near(slope(e, q, 40, 0), 45, 1e-3);
	assert_near(slope(e, q, -40, 0), 30, 1e-3);
	/* contraction is negative */
	assert_true(e->thermal_strain(p, -20, 10, 0.2, 0) < -1000);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(registry_lists_alpha_T),
		cmocka_unit_test(alpha_T_has_its_glass_transition),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
