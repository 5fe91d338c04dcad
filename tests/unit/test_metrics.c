/*
 * test_metrics.c - α and R from scans with known strains and temperatures, and the balance.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"
#include <string.h>

#include "../../app/app.h"

/* Two free gauges, two composite gauges, their two temperature partners. */
static void make_cfg(struct tc_config *cfg)
{
	static const char *const names[] = {"free-1/5", "free-3/5", "composite-1/5",
					    "composite-3/5", "T-free", "T-composite"};
	memset(cfg, 0, sizeof(*cfg));
	cfg->nch = 6;
	cfg->scan_rate_hz = 1;
	cfg->alpha_baseline_s = 60;
	cfg->alpha_min_cooling_C = 1.0;
	cfg->balance_scans = 5;
	for (int i = 0; i < 6; i++) {
		struct tc_channel_cfg *c = &cfg->ch[i];
		strcpy(c->name, names[i]);
		c->kind = i < 4 ? TC_CH_STRAIN : TC_CH_TEMPERATURE;
		strcpy(c->specimen, i < 2 || i == 4 ? "free" : "composite");
		c->partner_idx = i < 2 ? 4 : i < 4 ? 5 : -1;
	}
}

/* Scan at t: temperature falls from 10 °C at t0 at 10 °C/h; strain = -a·ΔT with a per gauge. */
static void scan_at(struct tc_scan *s, double t, double t0, const double *a, double eps_offset)
{
	double T = t <= t0 ? 10.0 : 10.0 - (t - t0) * 10.0 / 3600.0;

	tc_scan_init(s, 6, t, (uint32_t)t);
	for (int i = 0; i < 4; i++) {
		s->v[i] = eps_offset + a[i] * (T - 10.0);
		s->status[i] = 0;
	}
	s->v[4] = s->v[5] = T;
	s->status[4] = s->status[5] = 0;
}

static void alpha_and_R_from_known_strains(void **state)
{
	struct tc_config cfg;
	struct tc_metrics m;
	struct tc_scan s;
	const double a[4] = {40, 36, 35, 31}; /* free mean 38, composite mean 33 */
	const double t0 = 600;

	(void)state;
	make_cfg(&cfg);
	assert_int_equal(tc_metrics_init(&m, &cfg), 0);
	for (double t = 0; t <= t0 + 3600; t += 1) {
		scan_at(&s, t, t0, a, 123.0);
		tc_metrics_update(&m, &s, t >= t0 ? t0 : NAN);
		/* NaN until the partner has cooled 1 °C (6 min at 10 °C/h) */
		if (t < t0 + 359)
			assert_true(isnan(m.alpha[0]));
	}
	for (int k = 0; k < 4; k++)
		assert_near(m.alpha[k], a[k], 1e-9);
	assert_near(m.alpha_free, 38, 1e-9);
	assert_near(m.alpha_comp, 33, 1e-9);
	assert_near(m.R, (38.0 - 33.0) / 38.0, 1e-12);
	tc_metrics_free(&m);
}

static void baseline_is_the_mean_of_the_last_minute_before_cooling(void **state)
{
	struct tc_config cfg;
	struct tc_metrics m;
	struct tc_scan s;
	const double a[4] = {40, 40, 40, 40};

	(void)state;
	make_cfg(&cfg);
	assert_int_equal(tc_metrics_init(&m, &cfg), 0);
	for (double t = 0; t <= 2000; t += 1) {
		scan_at(&s, t, 1000, a, 0);
		/* strain noise only in the baseline window: +1, -1 alternately averages out, and a
		 * step of +50 µε long before the window must not count */
		if (t < 900)
			s.v[0] += 50;
		else if (t <= 1000)
			s.v[0] += ((int)t % 2) ? 1.0 : -1.0;
		tc_metrics_update(&m, &s, t >= 1000 ? 1000 : NAN);
	}
	/* ΔT = -1000 s × 10/3600 °C/s */
	assert_near(m.eps0[0], 0.0, 1.0 / 60 + 1e-9);
	assert_near(m.T0[0], 10.0, 1e-12);
	assert_near(m.alpha[0], 40, 0.01);
	tc_metrics_free(&m);
}

static void a_missing_gauge_leaves_its_mean_undefined(void **state)
{
	struct tc_config cfg;
	struct tc_metrics m;
	struct tc_scan s;
	const double a[4] = {40, 36, 35, 31};

	(void)state;
	make_cfg(&cfg);
	assert_int_equal(tc_metrics_init(&m, &cfg), 0);
	for (double t = 0; t <= 2000; t += 1) {
		scan_at(&s, t, 100, a, 0);
		tc_metrics_update(&m, &s, t >= 100 ? 100 : NAN);
	}
	scan_at(&s, 2001, 100, a, 0);
	s.v[2] = NAN;
	s.status[2] = TC_ST_MISSING;
	tc_metrics_update(&m, &s, 100);
	assert_true(isnan(m.alpha[2]));
	assert_true(isnan(m.alpha_comp));
	assert_true(isnan(m.R));
	assert_near(m.alpha_free, 38, 1e-9);
	/* the summary keeps the last defined values */
	struct tc_summary sum;
	tc_metrics_summary(&m, &sum);
	assert_near(sum.row[2].alpha, 35, 1e-6);
	tc_metrics_free(&m);
}

static void balance_zeroes_strains_from_the_first_scans(void **state)
{
	struct tc_config cfg;
	struct tc_zero z;
	struct tc_scan in, out[TC_ZERO_MAX_HELD + 1];
	int changed, n;

	(void)state;
	make_cfg(&cfg);
	assert_int_equal(tc_zero_init(&z, &cfg), 0);
	for (int k = 0; k < 4; k++) {
		tc_scan_init(&in, 6, k, (uint32_t)k);
		for (int i = 0; i < 6; i++)
			in.v[i] = 100.0 * (i + 1) + k, in.status[i] = 0;
		in.v[3] = NAN; /* a gauge with no value during the balance */
		in.status[3] = TC_ST_MISSING;
		assert_int_equal(tc_zero_push(&z, &in, out, &changed), 0);
	}
	tc_scan_init(&in, 6, 4, 4);
	for (int i = 0; i < 6; i++)
		in.v[i] = 100.0 * (i + 1) + 4, in.status[i] = 0;
	in.v[3] = NAN;
	n = tc_zero_push(&z, &in, out, &changed);
	assert_int_equal(n, 5);
	assert_true(changed);
	/* mean of 100..104 is 102: the scans read -2 .. +2 */
	assert_near(out[0].v[0], -2, 1e-12);
	assert_near(out[4].v[0], 2, 1e-12);
	assert_near(z.offset[1], 202, 1e-12);
	/* temperatures are not zeroed */
	assert_near(out[0].v[4], 500, 1e-12);
	/* the late gauge is balanced on its first value */
	tc_scan_init(&in, 6, 5, 5);
	for (int i = 0; i < 6; i++)
		in.v[i] = 100.0 * (i + 1) + 5, in.status[i] = 0;
	n = tc_zero_push(&z, &in, out, &changed);
	assert_int_equal(n, 1);
	assert_true(changed);
	assert_int_equal(z.late[3], 1);
	assert_near(out[0].v[3], 0, 1e-12);
	assert_near(out[0].v[0], 3, 1e-12);
	tc_zero_free(&z);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(alpha_and_R_from_known_strains),
		cmocka_unit_test(baseline_is_the_mean_of_the_last_minute_before_cooling),
		cmocka_unit_test(a_missing_gauge_leaves_its_mean_undefined),
		cmocka_unit_test(balance_zeroes_strains_from_the_first_scans),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
