/*
 * fw_bridge.c - the bridge's firmware loop (fw_bridge.h): from the DM-YB1820's scans to CAN
 * frames, with NMT, node guarding, heartbeats and emergencies. No heap, no stdio, no floating
 * point: it is the code that runs on the board, and the host runs it unchanged.
 */
#include "fw_bridge.h"

#include <string.h>

/* ---- the transmit queue (a ring of frames) ------------------------------------------------ */

static unsigned txq_free(const struct fw_bridge *b)
{
	return FW_TXQ_LEN - b->tx_len;
}

static void txq_put(struct fw_bridge *b, const struct fwbus_frame *f)
{
	b->txq[(b->tx_head + b->tx_len) % FW_TXQ_LEN] = *f;
	b->tx_len++;
}

static void count_dropped(struct fw_bridge *b, unsigned n)
{
	b->stats.frames_dropped += n;
	b->dropped = (uint16_t)(b->dropped + n);
	b->hb_latched |= FWBUS_HB_TX_OVERFLOW;
}

/* Control frames (boot-up, heartbeat, EMCY) may use the reserved slots. */
static void queue_control(struct fw_bridge *b, const struct fwbus_frame *f)
{
	if (txq_free(b) == 0) {
		count_dropped(b, 1);
		return;
	}
	txq_put(b, f);
}

static void queue_emcy(struct fw_bridge *b, uint16_t code, uint8_t reg, uint8_t channel)
{
	struct fwbus_emcy e = {
		.code = code, .reg = reg, .channel = channel, .counter = b->counter};
	struct fwbus_frame f;

	if (fwbus_encode_emcy(&f, b->cfg.node, &e) == FWBUS_OK) {
		queue_control(b, &f);
		b->stats.emcy++;
	}
}

static void queue_heartbeat(struct fw_bridge *b)
{
	struct fwbus_heartbeat h = {
		.state = b->state,
		.version = FWBUS_VERSION,
		.nch = b->cfg.nch,
		.flags = (uint8_t)(b->hb_latched | (b->link_down ? FWBUS_HB_LINK_DOWN : 0) |
				   (b->error_passive ? FWBUS_HB_ERROR_PASSIVE : 0)),
		.tec = b->can_st.tec,
		.rec = b->can_st.rec,
		.dropped = b->dropped,
	};
	struct fwbus_frame f;

	if (fwbus_encode_heartbeat(&f, b->cfg.node, &h) == FWBUS_OK)
		queue_control(b, &f);
	b->hb_latched = 0;
}

/* ---- start-up and NMT --------------------------------------------------------------------- */

int fw_bridge_init(struct fw_bridge *b, const struct fw_bridge_cfg *cfg, const struct fw_hal *hal)
{
	if (cfg->node < FWBUS_NODE_MIN || cfg->node > FWBUS_NODE_MAX || cfg->nch == 0 ||
	    cfg->nch > FW_MAX_CH || cfg->period_us == 0)
		return FW_EIO;
	for (unsigned i = 0; i < cfg->nch; i++)
		if (cfg->unit[i] > FWBUS_UNIT_TEMP)
			return FW_EIO;
	memset(b, 0, sizeof(*b));
	b->cfg = *cfg;
	b->hal = *hal;
	b->state = FWBUS_STATE_BOOT;
	return FW_OK;
}

/* Reset node / reset communication: back to boot; the instrument keeps scanning. */
static void do_reset(struct fw_bridge *b)
{
	b->state = FWBUS_STATE_BOOT;
	b->counter = 0;
	b->tx_len = 0;
	b->hb_latched = 0;
	b->overflowing = 0;
	b->reset_pending = 0;
	b->stats.resets++;
}

static void enter_operational(struct fw_bridge *b, uint64_t now)
{
	b->state = FWBUS_STATE_OPERATIONAL;
	if (!b->link_started) {
		if (b->hal.link->start(b->hal.link_ctx) == FW_OK) {
			b->link_started = 1;
			b->last_scan_us = now;
		} else {
			b->stats.link_errors++;
			if (!b->link_down)
				queue_emcy(b, FWBUS_EMCY_LINK_LOST,
					   FWBUS_ERREG_GENERIC | FWBUS_ERREG_MANUFACTURER,
					   FWBUS_EMCY_NO_CHANNEL);
			b->link_down = 1;
		}
	}
}

static void boot(struct fw_bridge *b, uint64_t now)
{
	struct fwbus_frame f;

	if (!b->hal.can->ready(b->hal.can_ctx))
		return;
	if (fwbus_encode_bootup(&f, b->cfg.node) == FWBUS_OK)
		queue_control(b, &f);
	b->state = FWBUS_STATE_PREOP;
	b->next_hb_us = now + (uint64_t)b->cfg.heartbeat_ms * 1000u;
	if (b->cfg.autostart)
		enter_operational(b, now);
}

static void handle_nmt(struct fw_bridge *b, const struct fwbus_nmt *n, uint64_t now)
{
	b->stats.nmt++;
	if (b->state == FWBUS_STATE_BOOT)
		return;
	switch (n->cmd) {
	case FWBUS_NMT_START:
		enter_operational(b, now);
		break;
	case FWBUS_NMT_STOP:
		b->state = FWBUS_STATE_STOPPED;
		break;
	case FWBUS_NMT_PREOP:
		b->state = FWBUS_STATE_PREOP;
		break;
	case FWBUS_NMT_RESET_NODE:
	case FWBUS_NMT_RESET_COMM:
		b->reset_pending = 1;
		break;
	}
}

static void handle_rx(struct fw_bridge *b, uint64_t now)
{
	struct fwbus_frame f;
	struct fwbus_msg m;

	for (int i = 0; i < FW_RX_PER_STEP && b->hal.can->recv(b->hal.can_ctx, &f) == 1; i++) {
		b->stats.frames_received++;
		if (fwbus_decode(&f, b->cfg.node, &m) != FWBUS_OK) {
			b->stats.ignored++;
			continue;
		}
		if (m.type == FWBUS_NMT) {
			handle_nmt(b, &m.u.nmt, now);
		} else if (m.type == FWBUS_GUARD) {
			b->stats.guards++;
			b->guard_pending = 1;
		} else {
			b->stats.ignored++; /* our own kind of frame from a node with our id */
		}
	}
}

/* ---- scans -------------------------------------------------------------------------------- */

/* Queues one scan whole (SCAN and every CHAN) or, when it does not fit, drops it whole. */
static void queue_scan(struct fw_bridge *b, const struct fw_scan *s)
{
	unsigned need = b->cfg.nch + 1u;
	struct fwbus_scan sc = {.counter = b->counter, .period_us = b->cfg.period_us};
	struct fwbus_frame f;

	if (txq_free(b) < need + FW_TXQ_RESERVE) {
		count_dropped(b, need);
		if (!b->overflowing)
			queue_emcy(b, FWBUS_EMCY_CAN_OVERRUN, FWBUS_ERREG_GENERIC | FWBUS_ERREG_COMM,
				   FWBUS_EMCY_NO_CHANNEL);
		b->overflowing = 1;
		return;
	}
	if (b->overflowing) {
		queue_emcy(b, FWBUS_EMCY_RESET, 0, FWBUS_EMCY_NO_CHANNEL);
		b->overflowing = 0;
	}
	fwbus_encode_scan(&f, b->cfg.node, &sc);
	txq_put(b, &f);
	for (unsigned i = 0; i < b->cfg.nch; i++) {
		struct fwbus_chan c = {
			.counter = (uint16_t)b->counter,
			.channel = b->cfg.channel[i],
			.unit = b->cfg.unit[i],
			.last = i + 1 == b->cfg.nch,
		};

		if (i < s->n) {
			c.status = s->r[i].status & FWBUS_ST_MASK;
			c.value = s->r[i].value;
			if (!c.status && c.value == FWBUS_NO_VALUE)
				c.status = FWBUS_ST_FAULT; /* a reading the bus cannot carry */
		} else {
			c.status = FWBUS_ST_NOVALUE;
		}
		fwbus_encode_chan(&f, b->cfg.node, &c);
		txq_put(b, &f);
	}
	b->stats.scans_sent++;
}

static void poll_link(struct fw_bridge *b, uint64_t now)
{
	uint64_t timeout = (uint64_t)b->cfg.period_us * FW_LINK_TIMEOUT_PERIODS;
	int rc;

	if (!b->link_started)
		return;
	/* At most two scans a step: a link that bursts cannot starve the bus side. */
	for (int i = 0; i < 2; i++) {
		rc = b->hal.link->poll(b->hal.link_ctx, &b->scan);
		if (rc != 1)
			break;
		b->last_scan_us = now;
		if (b->link_down) {
			queue_emcy(b, FWBUS_EMCY_RESET, 0, FWBUS_EMCY_NO_CHANNEL);
			b->link_down = 0;
		}
		b->stats.scans++;
		if (b->state == FWBUS_STATE_OPERATIONAL)
			queue_scan(b, &b->scan);
		b->counter++; /* the counter counts the instrument's scans, sent or not */
	}
	if (rc == FW_EIO || (rc == 0 && now - b->last_scan_us > timeout)) {
		if (!b->link_down) {
			b->stats.link_errors++;
			queue_emcy(b, FWBUS_EMCY_LINK_LOST,
				   FWBUS_ERREG_GENERIC | FWBUS_ERREG_MANUFACTURER,
				   FWBUS_EMCY_NO_CHANNEL);
		}
		b->link_down = 1;
	}
}

/* ---- the controller's state and the transmit side ---------------------------------------- */

static void watch_can(struct fw_bridge *b)
{
	struct fw_can_status st;

	b->hal.can->status(b->hal.can_ctx, &st);
	if (st.error_passive != b->error_passive) {
		queue_emcy(b, st.error_passive ? FWBUS_EMCY_ERROR_PASSIVE : FWBUS_EMCY_RESET,
			   st.error_passive ? FWBUS_ERREG_GENERIC | FWBUS_ERREG_COMM : 0,
			   FWBUS_EMCY_NO_CHANNEL);
		b->error_passive = st.error_passive;
	}
	if (st.bus_off_recoveries != b->bus_off_seen) {
		b->bus_off_seen = st.bus_off_recoveries;
		b->hb_latched |= FWBUS_HB_BUS_OFF_RECOVERED;
		queue_emcy(b, FWBUS_EMCY_BUS_OFF_RECOVERED, FWBUS_ERREG_GENERIC | FWBUS_ERREG_COMM,
			   FWBUS_EMCY_NO_CHANNEL);
	}
	b->can_st = st;
}

static void drain_tx(struct fw_bridge *b)
{
	while (b->tx_len) {
		int rc = b->hal.can->send(b->hal.can_ctx, &b->txq[b->tx_head]);

		if (rc == FW_BUSY)
			return;
		if (rc == FW_OK)
			b->stats.frames_sent++;
		else
			count_dropped(b, 1);
		b->tx_head = (uint16_t)((b->tx_head + 1) % FW_TXQ_LEN);
		b->tx_len--;
	}
}

uint64_t fw_bridge_step(struct fw_bridge *b)
{
	uint64_t now = b->hal.sys->now_us(b->hal.sys_ctx), next;

	handle_rx(b, now);
	if (b->reset_pending)
		do_reset(b);
	drain_tx(b); /* make room before the next scan is queued */
	if (b->state == FWBUS_STATE_BOOT)
		boot(b, now);
	if (b->state != FWBUS_STATE_BOOT) {
		poll_link(b, now);
		watch_can(b);
		if (b->guard_pending ||
		    (b->cfg.heartbeat_ms && now >= b->next_hb_us)) {
			queue_heartbeat(b);
			b->guard_pending = 0;
			if (b->cfg.heartbeat_ms && now >= b->next_hb_us) {
				b->next_hb_us += (uint64_t)b->cfg.heartbeat_ms * 1000u;
				if (b->next_hb_us <= now) /* a long stall: do not send a burst */
					b->next_hb_us = now + (uint64_t)b->cfg.heartbeat_ms * 1000u;
			}
		}
	}
	drain_tx(b);
	if (b->state == FWBUS_STATE_BOOT)
		return UINT64_MAX; /* until the bus comes up (the HAL wakes on it) */
	next = b->cfg.heartbeat_ms ? b->next_hb_us : UINT64_MAX;
	if (b->link_started && !b->link_down) {
		uint64_t dead = b->last_scan_us +
				(uint64_t)b->cfg.period_us * FW_LINK_TIMEOUT_PERIODS + 1;
		if (dead < next)
			next = dead;
	}
	return next;
}

unsigned fw_bridge_tx_pending(const struct fw_bridge *b)
{
	return b->tx_len;
}
