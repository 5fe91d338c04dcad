/*
 * test_flags.c - the deviation-flag state machine and the sensor-fault detectors, on residuals
 * and readings with known shapes: noise alone raises nothing; a deviation longer than the minimum
 * time raises one flag with its start, end and peak; a short one none; hysteresis keeps a flag
 * open between the closing band and the band; the band follows the channel's noise; flat lines,
 * open gauges and dropout bursts are sensor faults, never deviations.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>
#include <stdlib.h>
#include <string.h>

#include "../../app/app_watch.h"

#define MAX_EV 64

struct sink {
	struct tc_event ev[MAX_EV];
	int n;
};

static void collect(void *ctx, const struct tc_event *ev)
{
	struct sink *s = ctx;

	if (s->n < MAX_EV)
		s->ev[s->n++] = *ev;
}

/* One strain gauge with its temperature partner. */
static void make_cfg(struct tc_config *cfg)
{
	memset(cfg, 0, sizeof(*cfg));
	cfg->nch = 2;
	cfg->scan_rate_hz = 1;
	strcpy(cfg->path, "test.conf");
	strcpy(cfg->ch[0].name, "composite-1/5");
	cfg->ch[0].kind = TC_CH_STRAIN;
	strcpy(cfg->ch[0].specimen, "composite");
	strcpy(cfg->ch[0].partner, "T-composite");
	cfg->ch[0].partner_idx = 1;
	strcpy(cfg->ch[1].name, "T-composite");
	cfg->ch[1].kind = TC_CH_TEMPERATURE;
	cfg->ch[1].partner_idx = -1;
}

/* A reproducible N(0, sigma) from a small LCG and Box-Muller. */
static double noise(unsigned *state, double sigma)
{
	double u1, u2;

	*state = *state * 1103515245u + 12345u;
	u1 = ((*state >> 8) + 1.0) / 16777217.0;
	*state = *state * 1103515245u + 12345u;
	u2 = ((*state >> 8) + 1.0) / 16777217.0;
	return sigma * sqrt(-2 * log(u1)) * cos(2 * M_PI * u2);
}

/* Feeds scans 0..n-1 s with measured = pred + resid(t) + noise; returns the events. */
typedef double (*shape_fn)(double t);

static void run_range(struct tc_flags *f, int k0, int k1, shape_fn shape, double sigma,
		      unsigned seed)
{
	for (int k = k0; k < k1; k++) {
		struct tc_scan s;
		double t = k, pred[1] = {-0.1 * t};

		tc_scan_init(&s, 2, t, (uint32_t)k);
		s.v[0] = pred[0] + shape(t) + noise(&seed, sigma);
		s.v[1] = 10.0 - t / 360.0;
		s.status[0] = s.status[1] = 0;
		tc_flags_scan(f, &s, pred, t < 3000 ? TC_PHASE_RAMP : TC_PHASE_FINAL_HOLD);
	}
}

static void run(struct tc_flags *f, int n, shape_fn shape, double sigma, unsigned seed)
{
	run_range(f, 0, n, shape, sigma, seed);
}

static double flat0(double t)
{
	(void)t;
	return 0;
}

static double step_300s(double t)
{
	return t >= 1000 && t < 1300 ? 10.0 : 0.0;
}

static double step_30s(double t)
{
	return t >= 1000 && t < 1030 ? 10.0 : 0.0;
}

static double hysteresis(double t)
{
	if (t >= 1000 && t < 1200)
		return 10.0;
	if (t >= 1200 && t < 1800)
		return 4.0; /* inside the band (5), outside the closing band (2.5) */
	return 0.0;
}

static double drift_after_2000(double t)
{
	return t > 2000 ? (t - 2000) * 60.0 / 3600.0 : 0.0;
}

static double dev_start(const struct tc_event *ev)
{
	const char *p = strstr(ev->text, "start ");
	return p ? strtod(p + 6, NULL) : NAN;
}

static double dev_end(const struct tc_event *ev)
{
	const char *p = strstr(ev->text, "end ");
	return p ? strtod(p + 4, NULL) : NAN;
}

static void setup_flags(struct tc_flags *f, struct tc_config *cfg, struct sink *sk,
			struct tc_flags_cfg *fc)
{
	make_cfg(cfg);
	memset(sk, 0, sizeof(*sk));
	if (fc->band_sigma == 0)
		tc_flags_cfg_default(fc);
	assert_int_equal(tc_flags_init(f, fc, cfg, collect, sk), 0);
}

static void noise_alone_raises_nothing(void **state)
{
	struct tc_config cfg;
	struct tc_flags f;
	struct tc_flags_cfg fc = {0};
	struct sink sk;

	(void)state;
	setup_flags(&f, &cfg, &sk, &fc);
	run(&f, 20000, flat0, 0.5, 1);
	tc_flags_finish(&f);
	assert_int_equal(sk.n, 0);
	/* σ estimated from the residual's scan-to-scan differences */
	assert_true(fabs(f.fl[0].sigma - 0.5) < 0.05);
	assert_true(fabs(f.fl[0].band - 5.0) < 1e-9); /* max(4 x 0.5, 5) */
}

static void a_long_deviation_is_one_flag_with_its_start_end_and_peak(void **state)
{
	struct tc_config cfg;
	struct tc_flags f;
	struct tc_flags_cfg fc = {0};
	struct sink sk;

	(void)state;
	setup_flags(&f, &cfg, &sk, &fc);
	run(&f, 3000, step_300s, 0.5, 2);
	tc_flags_finish(&f);
	assert_int_equal(sk.n, 1);
	assert_int_equal(sk.ev[0].kind, TC_EV_DEVIATION);
	assert_string_equal(sk.ev[0].channel, "composite-1/5");
	/* the 10-s mean crosses 5 µε about 5 s after the step */
	assert_true(dev_start(&sk.ev[0]) >= 1000 && dev_start(&sk.ev[0]) <= 1010);
	assert_true(dev_end(&sk.ev[0]) >= 1300 && dev_end(&sk.ev[0]) <= 1310);
	assert_true(sk.ev[0].t == dev_start(&sk.ev[0]));
	assert_true(fabs(sk.ev[0].value - 10.0) < 1.0);
	assert_non_null(strstr(sk.ev[0].text, "phase ramp"));
	assert_non_null(strstr(sk.ev[0].text, "T-composite 7.2"));
}

static void a_short_excursion_is_no_flag(void **state)
{
	struct tc_config cfg;
	struct tc_flags f;
	struct tc_flags_cfg fc = {0};
	struct sink sk;

	(void)state;
	setup_flags(&f, &cfg, &sk, &fc);
	run(&f, 3000, step_30s, 0.5, 3);
	tc_flags_finish(&f);
	assert_int_equal(sk.n, 0);
}

static void hysteresis_keeps_the_flag_open_until_the_residual_is_well_inside(void **state)
{
	struct tc_config cfg;
	struct tc_flags f;
	struct tc_flags_cfg fc = {0};
	struct sink sk;

	(void)state;
	setup_flags(&f, &cfg, &sk, &fc);
	struct tc_flag_info fl[4];

	run_range(&f, 0, 1500, hysteresis, 0.3, 4);
	/* at 4 µε (inside the band, outside the closing band) the flag is still open */
	assert_int_equal(tc_flags_open(&f, fl, 4), 1);
	assert_true(fl[0].start_s >= 1000 && fl[0].start_s <= 1010);
	assert_int_equal(sk.n, 0);
	run_range(&f, 1500, 2500, hysteresis, 0.3, 5); /* back to 0 at 1800: it closes */
	tc_flags_finish(&f);
	assert_int_equal(sk.n, 1);
	assert_true(dev_end(&sk.ev[0]) >= 1800 && dev_end(&sk.ev[0]) <= 1812);
}

static void the_band_follows_the_noise(void **state)
{
	struct tc_config cfg;
	struct tc_flags f;
	struct tc_flags_cfg fc = {0};
	struct sink sk;

	(void)state;
	/* σ 2 µε: the band is 8 µε, so a 6 µε offset for 300 s is no deviation */
	setup_flags(&f, &cfg, &sk, &fc);
	run(&f, 1000, flat0, 2.0, 5);
	assert_true(fabs(f.fl[0].band - 8.0) < 0.8);
	for (int k = 1000; k < 1400; k++) {
		struct tc_scan s;
		double pred[1] = {0};
		unsigned seed = (unsigned)k;
		tc_scan_init(&s, 2, k, (uint32_t)k);
		s.v[0] = 6.0 + noise(&seed, 2.0);
		s.v[1] = 0;
		s.status[0] = s.status[1] = 0;
		tc_flags_scan(&f, &s, pred, TC_PHASE_RAMP);
	}
	tc_flags_finish(&f);
	assert_int_equal(sk.n, 0);
}

static void a_drift_is_flagged_and_still_open_at_the_end(void **state)
{
	struct tc_config cfg;
	struct tc_flags f;
	struct tc_flags_cfg fc = {0};
	struct sink sk;

	(void)state;
	setup_flags(&f, &cfg, &sk, &fc);
	run(&f, 4000, drift_after_2000, 0.5, 6);
	tc_flags_finish(&f);
	assert_int_equal(sk.n, 1);
	/* 60 µε/h reaches 5 µε after 300 s */
	assert_true(dev_start(&sk.ev[0]) > 2280 && dev_start(&sk.ev[0]) < 2330);
	assert_non_null(strstr(sk.ev[0].text, "still open at the end"));
	assert_non_null(strstr(sk.ev[0].text, "phase ramp to final_hold"));
}

/* Readings: a flat line while the prediction moves, an open gauge, a dropout burst. */
static void sensor_faults_are_not_deviations(void **state)
{
	struct tc_config cfg;
	struct tc_flags f;
	struct tc_flags_cfg fc = {0};
	struct sink sk;
	unsigned seed = 7;
	int alarms = 0, cleared = 0, dropouts = 0, devs = 0;

	(void)state;
	setup_flags(&f, &cfg, &sk, &fc);
	for (int k = 0; k < 3000; k++) {
		struct tc_scan s;
		double t = k, pred[1] = {-0.1 * t};

		tc_scan_init(&s, 2, t, (uint32_t)k);
		s.v[0] = pred[0] + noise(&seed, 0.5);
		s.status[0] = 0;
		if (k >= 500 && k < 800) /* flat: frozen at -50 µε while the strain falls */
			s.v[0] = -50.0;
		if (k >= 1200 && k < 1260) { /* gauge open */
			s.v[0] = NAN;
			s.status[0] = TC_ST_OPEN;
		}
		if ((k >= 2000 && k < 2025) || k == 2500) { /* a burst and a lone dropout */
			s.v[0] = NAN;
			s.status[0] = TC_ST_MISSING;
		}
		s.v[1] = 10.0;
		s.status[1] = 0;
		tc_flags_scan(&f, &s, pred, TC_PHASE_RAMP);
	}
	tc_flags_finish(&f);
	for (int i = 0; i < sk.n; i++) {
		const struct tc_event *e = &sk.ev[i];
		if (e->kind == TC_EV_DEVIATION)
			devs++;
		else if (e->kind == TC_EV_ALARM && strncmp(e->text, "sensor fault:", 13) == 0)
			alarms++;
		else if (e->kind == TC_EV_ALARM && strncmp(e->text, "sensor fault cleared", 20) == 0)
			cleared++;
		else if (e->kind == TC_EV_DROPOUT)
			dropouts++;
	}
	assert_int_equal(devs, 0);
	assert_int_equal(alarms, 2);  /* flat line, gauge open */
	assert_int_equal(cleared, 2);
	assert_int_equal(dropouts, 1); /* the burst, not the lone one */
	for (int i = 0; i < sk.n; i++) {
		const struct tc_event *e = &sk.ev[i];
		if (e->kind == TC_EV_DROPOUT) {
			assert_true(e->t == 2000);
			assert_true(e->value == 25);
		}
		if (strstr(e->text, "flat line"))
			assert_non_null(strstr(e->text, "since 500.0 s"));
		if (strstr(e->text, "gauge open since"))
			assert_non_null(strstr(e->text, "1200.0 s"));
	}
}

static void bad_settings_are_refused_with_their_line(void **state)
{
	struct tc_config cfg;
	struct tc_flags_cfg fc;
	config_t t;

	(void)state;
	make_cfg(&cfg);
	config_init(&t);
	assert_int_equal(config_read_string(&t, "rig = {\n  flags = {\n    band_sigma = -1.0;\n  };\n};\n"),
			 CONFIG_TRUE);
	cfg.tree = &t;
	assert_int_equal(tc_flags_cfg_load(&fc, &cfg), -EINVAL);
	assert_non_null(strstr(tc_err_msg(), ":3: rig.flags.band_sigma"));
	config_destroy(&t);

	config_init(&t);
	assert_int_equal(config_read_string(&t, "rig = { flags = { min_duraton_s = 30; }; };"),
			 CONFIG_TRUE);
	cfg.tree = &t;
	assert_int_equal(tc_flags_cfg_load(&fc, &cfg), -EINVAL);
	assert_non_null(strstr(tc_err_msg(), "min_duraton_s"));
	config_destroy(&t);

	config_init(&t);
	assert_int_equal(config_read_string(&t, "rig = { flags = { min_duration_s = 30; sigma_ue = 1.5; }; };"),
			 CONFIG_TRUE);
	cfg.tree = &t;
	assert_int_equal(tc_flags_cfg_load(&fc, &cfg), 0);
	assert_true(fc.min_duration_s == 30 && fc.sigma_ue == 1.5 && fc.band_sigma == 4);
	config_destroy(&t);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(noise_alone_raises_nothing),
		cmocka_unit_test(a_long_deviation_is_one_flag_with_its_start_end_and_peak),
		cmocka_unit_test(a_short_excursion_is_no_flag),
		cmocka_unit_test(hysteresis_keeps_the_flag_open_until_the_residual_is_well_inside),
		cmocka_unit_test(the_band_follows_the_noise),
		cmocka_unit_test(a_drift_is_flagged_and_still_open_at_the_end),
		cmocka_unit_test(sensor_faults_are_not_deviations),
		cmocka_unit_test(bad_settings_are_refused_with_their_line),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
