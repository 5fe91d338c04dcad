/*
 * fw_host_sim.c - the host build's DM-YB1820 link: the simulated instrument of drivers/sim in
 * the simulated chamber of drivers/chamber_sim, following the test program, exactly as
 * `tcrig run --sim` runs them (the same timers in the same order on a loop of its own), so that
 * the bridge's frames carry the values an in-process simulated run records. Its time starts
 * when the firmware starts the link; each scan is due at start + n × period of the HAL's clock.
 */
#include "fw_host.h"
#include "../core/core_program.h"
#include "../drivers/drivers.h"

#include <stdlib.h>
#include <string.h>

struct fw_host_sim {
	struct tc_config *cfg;
	struct tc_clock clock; /* the plant's own clock: it jumps from scan to scan */
	struct tc_loop loop;
	struct tc_program prog;
	struct tc_chamber chamber;
	struct tc_source src;
	struct tc_scan scan;
	int have, started, ended;
	double period, end_t;
	uint32_t seq;
	uint64_t start_us;
	uint64_t (*now_us)(void *);
	void *now_ctx;
};

static void advance_program(struct fw_host_sim *s, double t)
{
	struct tc_phase_change ch[4];
	int n = tc_program_advance(&s->prog, t, 0, ch);

	for (int i = 0; i < n; i++)
		if (ch[i].to == TC_PHASE_DONE)
			s->end_t = ch[i].t;
}

static int chamber_tick(struct tc_loop *l, void *ctx, double now)
{
	struct fw_host_sim *s = ctx;
	struct tc_chamber_reading rd;
	int rc;

	(void)l;
	advance_program(s, now);
	rc = s->chamber.ops->write_setpoint(&s->chamber, now, tc_program_setpoint(&s->prog));
	if (rc < 0)
		return rc;
	return s->chamber.ops->read(&s->chamber, now, &rd);
}

static double plant_air(void *ctx, double t)
{
	struct fw_host_sim *s = ctx;

	return s->chamber.ops->true_air_C(&s->chamber, t);
}

static void on_scan(void *user, const struct tc_scan *scan)
{
	struct fw_host_sim *s = user;

	s->scan = *scan;
	s->have = 1;
	tc_loop_stop(&s->loop, 0);
}

void fw_host_sim_close(struct fw_host_sim *s)
{
	if (!s)
		return;
	if (s->src.ops)
		tc_source_close(&s->src);
	if (s->chamber.ops)
		tc_chamber_close(&s->chamber);
	free(s);
}

int fw_host_sim_open(struct fw_host_sim **out, struct tc_config *cfg, uint64_t (*now_us)(void *),
		     void *now_ctx)
{
	struct fw_host_sim *s = calloc(1, sizeof(*s));
	int rc;

	if (!s)
		return tc_err(-ENOMEM, "bridge: out of memory");
	s->cfg = cfg;
	s->now_us = now_us;
	s->now_ctx = now_ctx;
	s->period = 1.0 / cfg->scan_rate_hz;
	s->end_t = INFINITY;
	tc_clock_init(&s->clock, TC_CLOCK_MAX, INFINITY);
	tc_loop_init(&s->loop, &s->clock);
	tc_program_init(&s->prog, &cfg->program);
	if ((rc = tc_chamber_open(&s->chamber, "sim", cfg)) < 0)
		goto fail;
	s->src.sink = (struct tc_sink){.user = s, .scan = on_scan};
	s->src.plant = (struct tc_plant){.air_C = plant_air, .ctx = s};
	s->src.clock = &s->clock;
	if ((rc = tc_source_open(&s->src, "sim", cfg)) < 0)
		goto fail;
	/* the chamber first: at equal times the setpoint is written before the scan, as in a run */
	if ((rc = tc_loop_add_timer(&s->loop, 0.0, cfg->chamber.period_s, chamber_tick, s)) < 0 ||
	    (rc = s->src.ops->start(&s->src, &s->loop)) < 0)
		goto fail;
	*out = s;
	return 0;
fail:
	fw_host_sim_close(s);
	return tc_err_prefix(rc, "bridge: the simulated DM-YB1820");
}

uint64_t fw_host_sim_next_us(const struct fw_host_sim *s)
{
	if (!s->started || s->ended)
		return UINT64_MAX;
	return s->start_us + (uint64_t)llround(s->seq * s->period * 1e6);
}

int fw_host_sim_ended(const struct fw_host_sim *s)
{
	return s->ended;
}

static int sim_start(void *ctx)
{
	struct fw_host_sim *s = ctx;

	s->started = 1;
	s->start_us = s->now_us(s->now_ctx);
	return FW_OK;
}

/* Bus counts of one value; a value the bus cannot carry is over range. */
static void to_reading(double v, uint8_t status, int32_t scale, struct fw_reading *r)
{
	double c = round(v * scale);

	r->value = FWBUS_NO_VALUE;
	r->status = status & FWBUS_ST_MASK;
	if (r->status)
		return;
	if (!isfinite(v)) {
		r->status = FWBUS_ST_NOVALUE;
		return;
	}
	if (c <= (double)INT32_MIN || c > (double)INT32_MAX) {
		r->status = FWBUS_ST_OVERRANGE;
		return;
	}
	r->value = (int32_t)c;
}

static int sim_poll(void *ctx, struct fw_scan *out)
{
	struct fw_host_sim *s = ctx;
	int rc;

	if (!s->started || s->ended || s->now_us(s->now_ctx) < fw_host_sim_next_us(s))
		return 0;
	s->have = 0;
	s->loop.stop = 0;
	s->loop.result = 0;
	rc = tc_loop_run(&s->loop);
	if (rc < 0 || !s->have) {
		tc_warn("bridge: the simulated DM-YB1820 failed: %s", tc_err_msg());
		s->ended = 1;
		return FW_EIO;
	}
	s->seq++;
	advance_program(s, s->scan.t);
	if (s->prog.phase == TC_PHASE_DONE && s->scan.t >= s->end_t)
		s->ended = 1;
	out->n = (uint8_t)s->cfg->nch;
	for (int i = 0; i < s->cfg->nch; i++)
		to_reading(s->scan.v[i], s->scan.status[i],
			   s->cfg->ch[i].kind == TC_CH_STRAIN ? FWBUS_STRAIN_PER_UE
							      : FWBUS_TEMP_PER_C,
			   &out->r[i]);
	return 1;
}

const struct fw_link_ops fw_host_sim_ops = {
	.start = sim_start,
	.poll = sim_poll,
};
