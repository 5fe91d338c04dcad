/*
 * test_ramp.c - the chamber's safety rules and the ramp controller, against a fake chamber whose
 * plant, failures and replies the tests set: limits and rate whatever is asked, rejected
 * replies, a lost controller (alarm, hold, back-off, no set point jump on its return), and the
 * ramp held while a weak chamber lags.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include <string.h>

#include "../../app/app_ramp.h"

/* ---- safety ------------------------------------------------------------------------------- */

static void clamp_keeps_set_points_within_the_limits(void **state)
{
	struct tc_safety s;
	unsigned why;

	(void)state;
	tc_safety_init(&s, -30, 40, 30);
	assert_float_equal(tc_safety_clamp(&s, 0, -45, &why), -30, 0);
	assert_int_equal(why, TC_SAFE_LIMIT);
	assert_float_equal(tc_safety_clamp(&s, 0, 1e9, &why), 40, 0);
	assert_int_equal(why, TC_SAFE_LIMIT);
	assert_float_equal(tc_safety_clamp(&s, 0, 12.5, &why), 12.5, 0);
	assert_int_equal(why, 0);
	/* nothing confirmed yet and no set point wanted: nothing safe to write */
	assert_true(isnan(tc_safety_clamp(&s, 0, NAN, &why)));
	assert_int_equal(why, TC_SAFE_NAN);
}

static void clamp_limits_the_rate_from_the_last_confirmed_set_point(void **state)
{
	struct tc_safety s;
	unsigned why;

	(void)state;
	tc_safety_init(&s, -30, 40, 30); /* 30 °C/h: 1/60 °C per 2 s */
	tc_safety_confirm(&s, 100, 10);
	assert_float_equal(tc_safety_clamp(&s, 102, -20, &why), 10 - 2 * 30 / 3600.0, 1e-12);
	assert_int_equal(why, TC_SAFE_RATE);
	assert_float_equal(tc_safety_clamp(&s, 102, 35, &why), 10 + 2 * 30 / 3600.0, 1e-12);
	/* a reply or a clock that goes backwards gives no step at all */
	assert_float_equal(tc_safety_clamp(&s, 90, 0, &why), 10, 0);
	/* within the rate: as asked */
	assert_float_equal(tc_safety_clamp(&s, 102, 10 - 0.01, &why), 9.99, 1e-12);
	assert_int_equal(why, 0);
	/* the program gives nothing: stay */
	assert_float_equal(tc_safety_clamp(&s, 200, NAN, &why), 10, 0);
	assert_int_equal(why, TC_SAFE_NAN);
	/* an hour later the whole 30 °C is allowed, but never past the limits */
	assert_float_equal(tc_safety_clamp(&s, 100 + 3600, -25, &why), -20, 1e-9);
	assert_float_equal(tc_safety_clamp(&s, 100 + 7200, -80, &why), -30, 0);
	assert_true(why & TC_SAFE_LIMIT);
}

static void a_start_outside_the_limits_goes_inside_at_once(void **state)
{
	struct tc_safety s;
	unsigned why;

	(void)state;
	tc_safety_init(&s, -30, 40, 30);
	tc_safety_confirm(&s, 0, 60); /* the controller held 60 °C */
	assert_float_equal(tc_safety_clamp(&s, 2, 10, &why), 40, 0);
	assert_true(why & TC_SAFE_LIMIT);
}

static void implausible_air_readings_are_told_apart(void **state)
{
	struct tc_safety s;

	(void)state;
	tc_safety_init(&s, -30, 40, 30);
	assert_true(tc_safety_air_plausible(&s, 22.0));
	assert_true(tc_safety_air_plausible(&s, 55.0)); /* hot, but real: must be seen */
	assert_false(tc_safety_air_plausible(&s, 3000.0));
	assert_false(tc_safety_air_plausible(&s, -999.9));
	assert_false(tc_safety_air_plausible(&s, NAN));
	assert_false(tc_safety_air_plausible(&s, INFINITY));
}

static struct tc_program_cfg program(double final_C, double rate_C_per_h)
{
	struct tc_program_cfg p = {.initial_C = 10, .initial_hold_s = 600,
				   .ramp_C_per_s = rate_C_per_h / 3600.0, .final_C = final_C,
				   .final_hold_s = 600};
	return p;
}

static void programs_the_limits_would_not_let_run_are_refused(void **state)
{
	struct tc_safety s;
	struct tc_program_cfg p;

	(void)state;
	tc_safety_init(&s, -30, 40, 30);
	p = program(-20, -10);
	assert_int_equal(tc_safety_check_program(&s, &p, "rig.conf"), 0);
	p = program(-35, -10);
	assert_int_equal(tc_safety_check_program(&s, &p, "rig.conf"), -EINVAL);
	assert_non_null(strstr(tc_err_msg(), "rig.conf: the program (10 to -35 °C) would take the "
					     "chamber outside its safe range [-30, 40] °C"));
	p = program(-20, -45);
	assert_int_equal(tc_safety_check_program(&s, &p, "rig.conf"), -EINVAL);
	assert_non_null(strstr(tc_err_msg(), "faster than the chamber's safe rate 30 °C/h"));
}

/* ---- a fake chamber ----------------------------------------------------------------------- */

struct fake {
	double air, sp, t;
	double cool_C_per_h;	   /* the most the plant can cool */
	double tau_s;
	double silent_from, silent_to; /* answers nothing in [from, to) */
	double bad_air_at;	   /* one reply with air 3000 °C at this time */
	double clamp_to;	   /* the controller clamps its set point here (NaN: does not) */
	int writes;
	double write_t[4096], write_sp[4096];
};

static struct fake F;

static void fake_advance(double t)
{
	while (F.t < t) {
		double dt = fmin(1.0, t - F.t), r = (F.sp - F.air) / F.tau_s;
		double cool = F.cool_C_per_h / 3600.0;

		if (r < -cool)
			r = -cool;
		F.air += r * dt;
		F.t += dt;
	}
}

static int fake_write(struct tc_chamber *ch, double t, double sp)
{
	(void)ch;
	fake_advance(t);
	if (t >= F.silent_from && t < F.silent_to)
		return tc_err(-EIO, "fake: no answer");
	if (F.writes < 4096) {
		F.write_t[F.writes] = t;
		F.write_sp[F.writes] = sp;
	}
	F.writes++;
	F.sp = isfinite(F.clamp_to) && sp < F.clamp_to ? F.clamp_to : sp;
	return 0;
}

static int fake_read(struct tc_chamber *ch, double t, struct tc_chamber_reading *r)
{
	(void)ch;
	fake_advance(t);
	if (t >= F.silent_from && t < F.silent_to)
		return tc_err(-EIO, "fake: no answer");
	r->t = t;
	r->setpoint_C = F.sp;
	r->air_C = t == F.bad_air_at ? 3000.0 : F.air;
	r->output = -50;
	return 0;
}

static const struct tc_chamber_ops fake_ops = {
	.name = "fake", .write_setpoint = fake_write, .read = fake_read};

/* ---- a run in miniature: the program, the ramp, the events ---------------------------------- */

#define MAX_EV 256

struct run {
	struct tc_config cfg;
	struct tc_program prog;
	struct tc_ramp rp;
	struct tc_chamber ch;
	int hold;
	int nev;
	struct tc_event ev[MAX_EV];
	int hold_changes;
};

static void on_event(void *ctx, const struct tc_event *ev)
{
	struct run *r = ctx;

	if (r->nev < MAX_EV)
		r->ev[r->nev++] = *ev;
}

static void on_hold(void *ctx, int hold)
{
	struct run *r = ctx;

	r->hold = hold;
	r->hold_changes++;
}

static void run_init(struct run *r, double cool_C_per_h, double band)
{
	struct tc_ramp_cfg c = {.period_s = 2, .hold_band_C = band, .retry_max_s = 60};
	struct tc_ramp_hooks h = {.ctx = r, .event = on_event, .hold = on_hold};

	memset(r, 0, sizeof(*r));
	memset(&F, 0, sizeof(F));
	F.air = F.sp = 10;
	F.tau_s = 300;
	F.cool_C_per_h = cool_C_per_h;
	F.silent_from = F.silent_to = F.bad_air_at = -1;
	F.clamp_to = NAN;
	strcpy(r->cfg.path, "rig.conf");
	r->cfg.program = program(0, -10);
	r->cfg.chamber.min_C = -30;
	r->cfg.chamber.max_C = 40;
	r->cfg.chamber.max_rate_C_per_h = 30;
	r->cfg.chamber.period_s = 2;
	tc_program_init(&r->prog, &r->cfg.program);
	r->ch.ops = &fake_ops;
	assert_int_equal(tc_ramp_init(&r->rp, &r->cfg, &c, &r->ch, &h, 10.0), 0);
}

/* Runs ticks every 2 s up to t_end; returns the last tick. */
static void run_until(struct run *r, double t0, double t_end, struct tc_ramp_tick *last)
{
	struct tc_phase_change pc[4];

	for (double t = t0; t <= t_end; t += 2) {
		tc_program_advance(&r->prog, t, r->hold, pc);
		tc_ramp_step(&r->rp, t, tc_program_setpoint(&r->prog), r->prog.phase, last);
	}
}

static int count_events(const struct run *r, const char *prefix)
{
	int n = 0;

	for (int i = 0; i < r->nev; i++)
		if (strncmp(r->ev[i].text, prefix, strlen(prefix)) == 0)
			n++;
	return n;
}

static void a_strong_chamber_gets_the_program_line_and_no_hold(void **state)
{
	struct run r;
	struct tc_ramp_tick tk;

	(void)state;
	run_init(&r, 30, 2.0);
	run_until(&r, 0, 600 + 3600 + 600, &tk);
	assert_int_equal(r.nev, 0);
	assert_int_equal(r.rp.st.holds, 0);
	assert_int_equal(r.prog.phase, TC_PHASE_DONE);
	/* every set point written is the program's at that time: a line */
	for (int i = 0; i < F.writes; i++)
		assert_float_equal(F.write_sp[i], tc_program_setpoint_at(&r.cfg.program,
									  F.write_t[i]),
				   1e-9);
	assert_float_equal(tk.setpoint_C, 0.0, 1e-12); /* the final temperature is held */
}

static void a_weak_chamber_holds_the_ramp_and_the_air_never_runs_behind(void **state)
{
	struct run r;
	struct tc_ramp_tick tk;
	double worst = 0;
	struct tc_phase_change pc[4];

	(void)state;
	run_init(&r, 5.0, 1.0); /* cools at most 5 °C/h against a 10 °C/h program */
	for (double t = 0; r.prog.phase != TC_PHASE_DONE && t < 6 * 3600; t += 2) {
		tc_program_advance(&r.prog, t, r.hold, pc);
		tc_ramp_step(&r.rp, t, tc_program_setpoint(&r.prog), r.prog.phase, &tk);
		if (r.prog.phase == TC_PHASE_RAMP && isfinite(tk.air_C))
			worst = fmax(worst, tk.air_C - tc_program_setpoint(&r.prog));
	}
	assert_int_equal(r.prog.phase, TC_PHASE_DONE);
	assert_true(r.rp.st.holds >= 3);
	assert_int_equal(count_events(&r, "ramp held"), (int)r.rp.st.holds);
	/* each hold released (the last one may end with the ramp) */
	assert_true(count_events(&r, "ramp resumed") >= (int)r.rp.st.holds - 1);
	/* the lag never grows past the band by more than a tick's worth */
	assert_true(worst < 1.0 + 0.05);
	/* the ramp took about as long as the chamber needs: 10 °C at 5 °C/h */
	double ramp_s = r.prog.phase_start[TC_PHASE_FINAL_HOLD] - r.prog.phase_start[TC_PHASE_RAMP];
	assert_true(ramp_s > 1.7 * 3600 && ramp_s < 2.3 * 3600);
	assert_true(r.prog.held_s > 0.7 * 3600);
}

static void a_lost_controller_holds_backs_off_and_resumes_without_a_jump(void **state)
{
	struct run r;
	struct tc_ramp_tick tk;
	double sp_before;
	int w_before;

	(void)state;
	run_init(&r, 30, 2.0);
	run_until(&r, 0, 600 + 1800, &tk); /* half-way down the ramp */
	sp_before = tk.setpoint_C;
	assert_float_equal(sp_before, 5.0, 0.01);
	F.silent_from = 2402;
	F.silent_to = 2402 + 900;
	w_before = F.writes;
	run_until(&r, 2402, 2402 + 900 - 2, &tk);
	/* one alarm, the ramp held, the set point left where it was */
	assert_int_equal(count_events(&r, "controller lost"), 1);
	assert_int_equal(r.hold, 1);
	assert_float_equal(tk.setpoint_C, sp_before, 1e-12);
	assert_true(isnan(tk.air_C));
	assert_int_equal(F.writes, w_before);
	/* backed off: far fewer attempts than ticks */
	assert_true(r.prog.held_s > 850);
	run_until(&r, 2402 + 900, 2402 + 900 + 200, &tk);
	assert_int_equal(count_events(&r, "controller answering again"), 1);
	assert_int_equal(r.hold, 0);
	/* no jump: the first set points after the return continue from the one before */
	assert_true(F.writes > w_before);
	assert_float_equal(F.write_sp[w_before], sp_before, 0.01);
	for (int i = w_before + 1; i < F.writes; i++)
		assert_true(fabs(F.write_sp[i] - F.write_sp[i - 1]) <= 30 / 3600.0 *
									       (F.write_t[i] - F.write_t[i - 1]) +
									   1e-9);
	assert_true(r.rp.st.lost_s >= 850 && r.rp.st.lost_s <= 900 + 60);
	tc_ramp_finish(&r.rp, 4000);
	assert_int_equal(count_events(&r, "test marked"), 1);
}

static void backoff_doubles_up_to_its_limit(void **state)
{
	struct run r;
	struct tc_ramp_tick tk;
	double tries[64];
	int n = 0;

	(void)state;
	run_init(&r, 30, 2.0);
	F.silent_from = 0;
	F.silent_to = 1e9;
	for (double t = 0; t <= 1000; t += 2) {
		double before = r.rp.next_try_t;
		tc_ramp_step(&r.rp, t, 10, TC_PHASE_INITIAL_HOLD, &tk);
		if (r.rp.next_try_t != before && n < 64)
			tries[n++] = t;
	}
	/* 0, 2, 6, 14, 30, 62, then every 60 s */
	assert_true(n >= 8);
	assert_float_equal(tries[1] - tries[0], 2, 0);
	assert_float_equal(tries[2] - tries[1], 4, 0);
	assert_float_equal(tries[3] - tries[2], 8, 0);
	assert_float_equal(tries[n - 1] - tries[n - 2], 60, 0);
	assert_int_equal(count_events(&r, "controller lost"), 1);
}

static void an_implausible_reply_is_rejected_and_logged(void **state)
{
	struct run r;
	struct tc_ramp_tick tk;

	(void)state;
	run_init(&r, 30, 2.0);
	F.bad_air_at = 1000;
	run_until(&r, 0, 998, &tk);
	run_until(&r, 1000, 1000, &tk);
	assert_true(isnan(tk.air_C));
	assert_int_equal(count_events(&r, "reply rejected: air reading 3000"), 1);
	assert_int_equal(r.hold, 0); /* a bad reply is not a lost controller */
	run_until(&r, 1002, 1002, &tk);
	assert_true(isfinite(tk.air_C));
	assert_int_equal(r.rp.st.rejected, 1);
}

static void a_controller_holding_another_set_point_is_not_trusted(void **state)
{
	struct run r;
	struct tc_ramp_tick tk;

	(void)state;
	run_init(&r, 30, 2.0);
	F.clamp_to = 5.0; /* its own SP low limit, say */
	run_until(&r, 0, 600 + 3600, &tk);
	assert_int_equal(count_events(&r, "controller lost; chamber left at its last set point 4.95 °C, "
					 "ramp held, retrying: its set point reads back 5.000 °C "
					 "after 4.944 °C was written"),
			 1);
	assert_int_equal(r.hold, 1);
	assert_true(r.prog.prog_t < 600 + 1900); /* the program stopped near 5 °C */
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(clamp_keeps_set_points_within_the_limits),
		cmocka_unit_test(clamp_limits_the_rate_from_the_last_confirmed_set_point),
		cmocka_unit_test(a_start_outside_the_limits_goes_inside_at_once),
		cmocka_unit_test(implausible_air_readings_are_told_apart),
		cmocka_unit_test(programs_the_limits_would_not_let_run_are_refused),
		cmocka_unit_test(a_strong_chamber_gets_the_program_line_and_no_hold),
		cmocka_unit_test(a_weak_chamber_holds_the_ramp_and_the_air_never_runs_behind),
		cmocka_unit_test(a_lost_controller_holds_backs_off_and_resumes_without_a_jump),
		cmocka_unit_test(backoff_doubles_up_to_its_limit),
		cmocka_unit_test(an_implausible_reply_is_rejected_and_logged),
		cmocka_unit_test(a_controller_holding_another_set_point_is_not_trusted),
	};
	tc_log_set_level(TC_LOG_WARN);
	return cmocka_run_group_tests(tests, NULL, NULL);
}
