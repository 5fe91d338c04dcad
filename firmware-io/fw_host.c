/*
 * fw_host.c - `tcrig bridge`'s engine (fw_host.h): the host HAL's clock and idling, the CAN
 * controller wrapped so that every frame on the bus can go to a candump log (and, to test a
 * host's loss handling, be lost on the wire), and the firmware's main loop.
 */
#include "fw_host.h"
#include "../config/config.h"
#include "../drivers/can/can_rx.h"
#include "../replay/candump.h"

#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/time.h>

struct host {
	const struct fw_host_opts *o;
	struct tc_config cfg;
	struct tc_clock clock;
	struct fw_host_can can;
	struct fw_host_sim *sim;
	struct fw_bridge bridge;
	FILE *log;
	struct timeval epoch; /* wall time at bridge time 0, for the log */
	uint64_t rng;
	uint64_t wire_lost, logged;
};

static volatile sig_atomic_t stop_signal;

static void on_signal(int sig)
{
	(void)sig;
	stop_signal = 1;
}

void fw_host_opts_init(struct fw_host_opts *o)
{
	memset(o, 0, sizeof(*o));
	o->final_C = NAN;
	o->baud = 115200;
	o->linger_s = 10;
}

/* ---- the clock ---------------------------------------------------------------------------- */

static uint64_t now_us(void *ctx)
{
	struct host *h = ctx;
	double t = tc_clock_now(&h->clock);

	return t > 0 ? (uint64_t)llround(t * 1e6) : 0;
}

/* Waits for the CAN side or the next deadline; in TC_CLOCK_MAX mode time jumps to the deadline
 * as soon as the bus has taken what was queued. */
static void host_wait(void *ctx, uint64_t deadline, int tx_waiting)
{
	struct host *h = ctx;
	uint64_t next = deadline, due = fw_host_sim_next_us(h->sim);
	struct pollfd p = {.fd = h->can.fd, .events = h->can.events(&h->can)};
	int ms;

	if (due < next)
		next = due;
	if (tx_waiting)
		p.events |= POLLOUT;
	if (h->clock.mode == TC_CLOCK_MAX) {
		/* no jumping ahead while the bus is busy or closed, or the instrument idle */
		int block = tx_waiting || !h->can.ready(&h->can) || due == UINT64_MAX;

		ms = block ? 200 : 0;
	} else {
		double wall = next == UINT64_MAX ? 0.2 : tc_clock_wall_until(&h->clock, next * 1e-6);
		ms = wall > 0.2 ? 200 : (int)(wall * 1000.0 + 0.999);
	}
	p.revents = 0;
	if (poll(&p, 1, ms) > 0)
		h->can.io(&h->can, p.revents);
	if (h->clock.mode == TC_CLOCK_MAX && ms == 0 && next != UINT64_MAX)
		tc_clock_advance_to(&h->clock, next * 1e-6);
}

static const struct fw_sys_ops sys_ops = {.now_us = now_us, .wait = host_wait};

/* ---- the CAN controller, with the log and the lossy wire ---------------------------------- */

static void log_frame(struct host *h, const struct fwbus_frame *bf)
{
	char line[CANDUMP_LINE_MAX];
	struct tc_frame f = {.id = bf->id, .len = bf->len};
	uint64_t us = now_us(h) + (uint64_t)h->epoch.tv_usec;

	if (!h->log)
		return;
	memcpy(f.data, bf->data, sizeof(f.data));
	if (candump_format_line(line, sizeof(line), (int64_t)h->epoch.tv_sec + (int64_t)(us / 1000000u),
				(int32_t)(us % 1000000u), h->can.name, &f) > 0) {
		fputs(line, h->log);
		h->logged++;
	}
}

/* xorshift64*: a reproducible stream for --drop */
static double uniform(struct host *h)
{
	h->rng ^= h->rng >> 12;
	h->rng ^= h->rng << 25;
	h->rng ^= h->rng >> 27;
	return (double)((h->rng * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
}

static int can_ready(void *ctx)
{
	struct host *h = ctx;

	return h->can.ready(&h->can);
}

static int can_send(void *ctx, const struct fwbus_frame *f)
{
	struct host *h = ctx;
	int rc;

	if (h->o->drop > 0 && uniform(h) < h->o->drop) {
		h->wire_lost++;
		return FW_OK; /* gone on the wire: the controller thinks it sent it */
	}
	rc = h->can.send(&h->can, f);
	if (rc == FW_OK)
		log_frame(h, f);
	return rc;
}

static int can_recv(void *ctx, struct fwbus_frame *f)
{
	struct host *h = ctx;
	int rc = h->can.recv(&h->can, f);

	if (rc == 1)
		log_frame(h, f);
	return rc;
}

static void can_status(void *ctx, struct fw_can_status *st)
{
	struct host *h = ctx;

	h->can.status(&h->can, st);
}

static const struct fw_can_ops can_ops = {
	.ready = can_ready, .send = can_send, .recv = can_recv, .status = can_status};

/* ---- set-up ------------------------------------------------------------------------------- */

static int bridge_config(struct host *h, struct fw_bridge_cfg *bc)
{
	struct can_bridge_cfg b;
	struct can_rx_map map;
	int rc;

	if ((rc = can_bridge_cfg_load(&h->cfg, &b)) < 0 ||
	    (rc = can_rx_map_from_config(&map, &h->cfg, &b)) < 0)
		return rc;
	memset(bc, 0, sizeof(*bc));
	bc->node = (uint8_t)b.node_id;
	bc->heartbeat_ms = (uint16_t)b.heartbeat_ms;
	bc->autostart = (uint8_t)b.autostart;
	bc->period_us = (uint32_t)llround(1e6 / h->cfg.scan_rate_hz);
	bc->nch = (uint8_t)h->cfg.nch;
	for (int i = 0; i < h->cfg.nch; i++) {
		bc->channel[i] = (uint8_t)map.wire[i];
		bc->unit[i] = h->cfg.ch[i].kind == TC_CH_STRAIN ? FWBUS_UNIT_STRAIN : FWBUS_UNIT_TEMP;
	}
	return 0;
}

static int setup(struct host *h)
{
	const struct fw_host_opts *o = h->o;
	enum tc_clock_mode mode = TC_CLOCK_REAL;
	struct fw_bridge_cfg bc;
	double speed = 1.0;
	struct fw_hal hal;
	int rc;

	if (!o->sim)
		return tc_err(-EINVAL,
			      "bridge: the host build has no link to a real DM-YB1820 (its serial "
			      "protocol lives on the board); run it with --sim");
	if (!!o->slcan == !!o->can)
		return tc_err(-EINVAL, "bridge: give one of --slcan TTY or --can IFACE");
	if (o->speed && (rc = tc_clock_parse_speed(o->speed, &mode, &speed)) < 0)
		return rc;
	if ((rc = tc_config_load(&h->cfg, o->config ? o->config : "config/rig.conf")) < 0)
		return rc;
	if (isfinite(o->final_C) && (rc = tc_config_set_final(&h->cfg, o->final_C)) < 0)
		return rc;
	if ((rc = bridge_config(h, &bc)) < 0)
		return rc;
	tc_clock_init(&h->clock, mode, speed);
	gettimeofday(&h->epoch, NULL);
	h->rng = h->cfg.sim.seed * 0x9e3779b97f4a7c15ull + 1;
	rc = o->slcan ? fw_host_slcan_open(&h->can, o->slcan, o->pty, o->baud)
		      : fw_host_socketcan_open(&h->can, o->can);
	if (rc < 0)
		return rc;
	h->can.now_us = now_us;
	h->can.now_ctx = h;
	if ((rc = fw_host_sim_open(&h->sim, &h->cfg, now_us, h)) < 0)
		return rc;
	if (o->log) {
		h->log = fopen(o->log, "w");
		if (!h->log)
			return tc_err(-errno, "bridge: %s: %s", o->log, strerror(errno));
	}
	hal = (struct fw_hal){.sys = &sys_ops, .sys_ctx = h, .can = &can_ops, .can_ctx = h,
			      .link = &fw_host_sim_ops, .link_ctx = h->sim};
	if (fw_bridge_init(&h->bridge, &bc, &hal) != FW_OK)
		return tc_err(-EINVAL, "bridge: the channel table does not fit the firmware "
				       "(1..%d channels)",
			      FW_MAX_CH);
	return 0;
}

static void teardown(struct host *h)
{
	if (h->can.close)
		h->can.close(&h->can);
	fw_host_sim_close(h->sim);
	if (h->log && fclose(h->log) != 0)
		tc_warn("bridge: %s: %s", h->o->log, strerror(errno));
	tc_config_free(&h->cfg);
}

int fw_host_run(const struct fw_host_opts *o)
{
	struct host *h = calloc(1, sizeof(*h));
	struct sigaction sa;
	double ended_wall = NAN;
	int rc;

	if (!h)
		return tc_err(-ENOMEM, "bridge: out of memory");
	h->o = o;
	rc = setup(h);
	if (rc < 0) {
		teardown(h);
		free(h);
		return rc;
	}
	memset(&sa, 0, sizeof(sa));
	sa.sa_handler = on_signal;
	sigaction(SIGINT, &sa, NULL);
	sigaction(SIGTERM, &sa, NULL);
	signal(SIGPIPE, SIG_IGN);
	if (!o->quiet)
		fprintf(stderr, "tcrig bridge: node %u, %d channels at %g Hz on %s%s; waiting for the "
				"host to open the bus\n",
			h->bridge.cfg.node, h->cfg.nch, h->cfg.scan_rate_hz,
			o->slcan ? o->slcan : o->can, o->pty ? " (pseudo-terminal)" : "");
	while (!stop_signal) {
		uint64_t deadline = fw_bridge_step(&h->bridge);
		int pending = fw_bridge_tx_pending(&h->bridge) > 0;

		if (fw_host_sim_ended(h->sim) && !pending) {
			if (isnan(ended_wall))
				ended_wall = tc_wall_now();
			if (h->can.closed_by_host(&h->can) ||
			    tc_wall_now() - ended_wall > o->linger_s)
				break;
		}
		host_wait(h, deadline, pending);
	}
	if (!o->quiet) {
		const struct fw_bridge_stats *s = &h->bridge.stats;
		fprintf(stderr,
			"tcrig bridge: %u scans, %u sent whole; %u frames sent, %u dropped by the "
			"bridge, %llu lost on the wire; %u frames received (%u NMT, %u guarding); "
			"%llu frames logged\n",
			s->scans, s->scans_sent, s->frames_sent, s->frames_dropped,
			(unsigned long long)h->wire_lost, s->frames_received, s->nmt, s->guards,
			(unsigned long long)h->logged);
	}
	teardown(h);
	free(h);
	return 0;
}
