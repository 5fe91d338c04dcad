/*
 * test_program.c - the test program state machine: setpoints, phase times, holds.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"

#include "../../core/core_program.h"

static struct tc_program_cfg rig_program(double final_C)
{
	struct tc_program_cfg c = {.initial_C = 10, .initial_hold_s = 3 * 3600.0,
				   .ramp_C_per_s = -10 / 3600.0, .final_C = final_C,
				   .final_hold_s = 3 * 3600.0};
	return c;
}

static void setpoint_follows_the_program(void **state)
{
	struct tc_program_cfg c = rig_program(-20);

	(void)state;
	assert_near(tc_program_setpoint_at(&c, 0), 10, 1e-12);
	assert_near(tc_program_setpoint_at(&c, 10800), 10, 1e-12);
	assert_near(tc_program_setpoint_at(&c, 10800 + 1800), 5, 1e-9);
	assert_near(tc_program_setpoint_at(&c, 10800 + 3 * 3600), -20, 1e-9);
	assert_near(tc_program_setpoint_at(&c, 40000), -20, 1e-12);
	assert_near(tc_program_phase_end(&c, TC_PHASE_FINAL_HOLD), 9 * 3600.0, 1e-9);
	assert_int_equal(tc_program_phase_at(&c, 10799.9), TC_PHASE_INITIAL_HOLD);
	assert_int_equal(tc_program_phase_at(&c, 10800), TC_PHASE_RAMP);
	assert_int_equal(tc_program_phase_at(&c, 32400), TC_PHASE_DONE);
}

static void phase_changes_carry_the_time_they_happened(void **state)
{
	struct tc_program_cfg c = rig_program(0);
	struct tc_program p;
	struct tc_phase_change ch[4];
	int n;

	(void)state;
	tc_program_init(&p, &c);
	n = tc_program_advance(&p, 10000, 0, ch);
	assert_int_equal(n, 0);
	/* one large step crosses two boundaries; each is reported at its own time */
	n = tc_program_advance(&p, 15000, 0, ch);
	assert_int_equal(n, 2);
	assert_int_equal(ch[0].to, TC_PHASE_RAMP);
	assert_near(ch[0].t, 10800, 1e-9);
	assert_int_equal(ch[1].to, TC_PHASE_FINAL_HOLD);
	assert_near(ch[1].t, 14400, 1e-9);
	assert_near(p.phase_start[TC_PHASE_FINAL_HOLD], 14400, 1e-9);
	n = tc_program_advance(&p, 30000, 0, ch);
	assert_int_equal(n, 1);
	assert_int_equal(ch[0].to, TC_PHASE_DONE);
	assert_near(ch[0].t, 25200, 1e-9);
}

static void a_hold_stops_the_ramp_and_moves_the_end(void **state)
{
	struct tc_program_cfg c = rig_program(-10);
	struct tc_program p;
	struct tc_phase_change ch[4];

	(void)state;
	tc_program_init(&p, &c);
	tc_program_advance(&p, 12600, 0, ch); /* half an hour into the ramp: 5 °C */
	assert_near(tc_program_setpoint(&p), 5, 1e-9);
	tc_program_advance(&p, 14400, 1, ch); /* held for 30 min */
	assert_near(tc_program_setpoint(&p), 5, 1e-9);
	assert_near(p.held_s, 1800, 1e-9);
	tc_program_advance(&p, 14400 + 1800, 0, ch);
	assert_near(tc_program_setpoint(&p), 0, 1e-9);
	/* 2 h ramp + 30 min held: the final hold begins at 3 h + 2.5 h */
	assert_int_equal(tc_program_advance(&p, 30000, 0, ch), 1);
	assert_near(ch[0].t, 10800 + 9000, 1e-9);
	/* a hold outside the ramp does not stop the program */
	tc_program_advance(&p, 31000, 1, ch);
	assert_near(p.held_s, 1800, 1e-9);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(setpoint_follows_the_program),
		cmocka_unit_test(phase_changes_carry_the_time_they_happened),
		cmocka_unit_test(a_hold_stops_the_ramp_and_moves_the_end),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
