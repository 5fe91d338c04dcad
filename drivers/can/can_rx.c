/*
 * can/can_rx.c - frames to scans (can_rx.h): decoding with the shared codec, reassembling scans
 * by counter, dating them from the counter, and accounting for everything that is not a clean
 * frame of a clean scan: losses, gaps, resets, late and duplicate frames, bad frames, other
 * nodes, unknown ids, CAN error frames. Each becomes a counter and an event; none stops a run.
 */
#include "can_rx.h"

#include <stdarg.h>
#include <string.h>

#define LIMIT_S 60.0 /* the buckets refill over a minute */
/* A counter that goes back to below this is a restart of the bridge (it counts from 0, and
 * its first scans may be lost with the boot-up); one that goes back elsewhere is a stray. */
#define RESET_COUNTER_MAX 16u
/* Scan periods a host believes (1 ms .. 1 h); a SCAN frame with another is a bad frame. */
#define PERIOD_MIN_US 1000u
#define PERIOD_MAX_US 3600000000u
/* At most this many rows of missing values for one gap, whatever fill_max_s says. */
#define FILL_MAX_ROWS 100000u

static const char *const class_names[CAN_EV_NCLASS] = {
	[CAN_EV_GAP] = "gaps in the scan counter",
	[CAN_EV_MISSING] = "scans with missing channel frames",
	[CAN_EV_BAD] = "bad frames",
	[CAN_EV_BADLINE] = "bad lines",
	[CAN_EV_UNKNOWN] = "frames of unknown ids or other nodes",
	[CAN_EV_ERRFRAME] = "CAN error frames",
	[CAN_EV_BRIDGE] = "reports of the bridge",
};

static double class_burst(enum can_rx_evclass c)
{
	return c == CAN_EV_BRIDGE ? 20.0 : 1.0;
}

/* ---- events ------------------------------------------------------------------------------- */

static void emit(struct can_rx *rx, enum tc_event_kind kind, const char *channel, double value,
		 const char *text)
{
	struct tc_event ev;

	if (!rx->event)
		return;
	tc_event_make(&ev, rx->now, kind, channel, value, "%s", text);
	rx->event(rx->user, &ev);
}

static void emitf(struct can_rx *rx, enum tc_event_kind kind, const char *channel, double value,
		  const char *fmt, ...) __attribute__((format(printf, 5, 6)));

static void emitf(struct can_rx *rx, enum tc_event_kind kind, const char *channel, double value,
		  const char *fmt, ...)
{
	char text[TC_EV_TEXT_LEN];
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(text, sizeof(text), fmt, ap);
	va_end(ap);
	emit(rx, kind, channel, value, text);
}

/* A rate-limited event: the first of its class at once, then one a minute with the count of
 * those not shown. */
static void report(struct can_rx *rx, enum can_rx_evclass cls, enum tc_event_kind kind,
		   const char *channel, double value, const char *fmt, ...)
	__attribute__((format(printf, 6, 7)));

static void report(struct can_rx *rx, enum can_rx_evclass cls, enum tc_event_kind kind,
		   const char *channel, double value, const char *fmt, ...)
{
	struct can_rx_limiter *lim = &rx->lim[cls];
	double burst = class_burst(cls);
	char text[TC_EV_TEXT_LEN];
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(text, sizeof(text), fmt, ap);
	va_end(ap);
	if (rx->now > lim->refilled) {
		lim->tokens += (rx->now - lim->refilled) * burst / LIMIT_S;
		if (lim->tokens > burst)
			lim->tokens = burst;
		lim->refilled = rx->now;
	}
	if (lim->tokens < 1.0) {
		lim->suppressed++;
		tc_strlcpy(lim->last_text, text, sizeof(lim->last_text));
		return;
	}
	lim->tokens -= 1.0;
	if (lim->suppressed) {
		size_t len = strlen(text);
		snprintf(text + len, sizeof(text) - len, " (and %llu more since %.0f s)",
			 (unsigned long long)lim->suppressed, lim->last_t);
	}
	emit(rx, kind, channel, value, text);
	lim->last_t = rx->now;
	lim->suppressed = 0;
}

void can_rx_report(struct can_rx *rx, enum can_rx_evclass cls, enum tc_event_kind kind,
		   const char *fmt, ...)
{
	char text[TC_EV_TEXT_LEN];
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(text, sizeof(text), fmt, ap);
	va_end(ap);
	report(rx, cls, kind, NULL, NAN, "%s", text);
}

/* The counts of events not shown: a class's after a minute without one shown (so that a
 * session ends with at most a minute of them only in the totals), or all of them (force). */
static void report_suppressed(struct can_rx *rx, int force)
{
	for (int c = 0; c < CAN_EV_NCLASS; c++) {
		struct can_rx_limiter *lim = &rx->lim[c];

		if (!lim->suppressed || (!force && rx->now - lim->last_t < LIMIT_S))
			continue;
		emitf(rx, TC_EV_DROPOUT, NULL, (double)lim->suppressed,
		      "%llu more %s since %.0f s; the last: %.100s",
		      (unsigned long long)lim->suppressed, class_names[c], lim->last_t,
		      lim->last_text);
		lim->suppressed = 0;
		lim->last_t = rx->now;
	}
}

/* "181#0102..." as candump writes a frame, for messages. */
static const char *frame_text(const struct tc_frame *f, char *buf, size_t n)
{
	size_t k;
	int w;

	if (f->id & (TC_FRAME_EFF | TC_FRAME_ERR))
		w = snprintf(buf, n, "%08X#",
			     (unsigned)(f->id & (TC_FRAME_ID_MASK | (f->id & TC_FRAME_ERR))));
	else
		w = snprintf(buf, n, "%03X#", (unsigned)(f->id & TC_FRAME_ID_MASK));
	k = w > 0 ? (size_t)w : 0;
	if (f->id & TC_FRAME_RTR) {
		snprintf(buf + k, n - k, "R");
		return buf;
	}
	for (int i = 0; i < f->len && i < 8 && k + 3 < n; i++, k += 2)
		snprintf(buf + k, n - k, "%02X", f->data[i]);
	return buf;
}

/* ---- set-up ------------------------------------------------------------------------------- */

void can_rx_init(struct can_rx *rx, const struct can_rx_map *map, struct tc_source_stats *stats,
		 void (*event)(void *user, const struct tc_event *ev), void *user)
{
	memset(rx, 0, sizeof(*rx));
	rx->map = *map;
	for (int i = 0; i < 256; i++)
		rx->index_of[i] = -1;
	for (int i = 0; i < map->nch; i++)
		if (map->wire[i] >= 0 && map->wire[i] < 256)
			rx->index_of[map->wire[i]] = (int16_t)i;
	rx->stats = stats;
	rx->event = event;
	rx->user = user;
	rx->period_s = map->period_s;
	rx->last_t = NAN;
	rx->last_bridge_t = NAN;
	for (int c = 0; c < CAN_EV_NCLASS; c++) {
		rx->lim[c].last_t = NAN;
		rx->lim[c].tokens = class_burst(c);
		rx->lim[c].refilled = -INFINITY;
	}
}

/* ---- time --------------------------------------------------------------------------------- */

static double scan_time(const struct can_rx *rx, uint32_t c)
{
	return rx->anchor_t + (double)(uint32_t)(c - rx->anchor_c) * rx->period_s;
}

/* The first scan (or the first after a reset): dated at its arrival, on the period's grid, and
 * never before the last scan handed on. */
static void anchor(struct can_rx *rx, uint32_t c, double period)
{
	double t = floor(rx->now / period) * period; /* a scan is taken before it arrives */

	if (!isnan(rx->last_t) && t < rx->last_t + period)
		t = rx->last_t + period;
	if (!(t >= 0))
		t = 0;
	rx->anchor_c = c;
	rx->anchor_t = t;
	rx->period_s = period;
	rx->synced = 1;
	rx->last_c = c;
	if (!rx->period_warned && fabs(period - rx->map.period_s) > 1e-6 * rx->map.period_s) {
		rx->period_warned = 1;
		emitf(rx, TC_EV_ALARM, NULL, period,
		      "the bridge scans every %g s but rig.scan_rate_hz gives %g s; the bridge's "
		      "period dates the scans",
		      period, rx->map.period_s);
	}
}

/* ---- the queue of ready scans -------------------------------------------------------------- */

static struct can_rx_item *enqueue(struct can_rx *rx)
{
	struct can_rx_item *it;

	if (rx->qlen == CAN_RX_QLEN)
		return NULL; /* cannot happen when callers pop before they push */
	it = &rx->q[(rx->qhead + rx->qlen) % CAN_RX_QLEN];
	rx->qlen++;
	return it;
}

static void close_scan(struct can_rx *rx)
{
	char names[TC_EV_TEXT_LEN];
	size_t len = 0;
	int lost = 0;
	struct can_rx_item *it;

	if (!rx->open)
		return;
	rx->open = 0;
	names[0] = '\0';
	for (int i = 0; i < rx->map.nch; i++) {
		if (rx->got[i])
			continue;
		lost++;
		if (len < 120)
			len += (size_t)snprintf(names + len, sizeof(names) - len, "%s%s",
						lost > 1 ? ", " : "", rx->map.name[i]);
	}
	if (lost) {
		rx->st.lost_frames += (uint64_t)lost;
		if (rx->stats)
			rx->stats->lost_frames += (uint64_t)lost;
		report(rx, CAN_EV_MISSING, TC_EV_DROPOUT, lost == 1 ? names : NULL, (double)lost,
		       "scan %u at %.0f s: no frame for %s (%d of %d channels missing)",
		       (unsigned)rx->cur_c, rx->cur.t, names, lost, rx->map.nch);
	}
	it = enqueue(rx);
	if (it) {
		it->fill = 0;
		it->scan = rx->cur;
	}
	rx->last_t = rx->cur.t;
}

static void open_scan(struct can_rx *rx, uint32_t c)
{
	/* keep the counter within 2^31 of the anchor, so that the 32-bit difference never wraps
	 * (forward steps are below 2^31 each) */
	if ((uint32_t)(c - rx->anchor_c) >= 0x80000000u) {
		rx->anchor_t = scan_time(rx, c);
		rx->anchor_c = c;
	}
	rx->open = 1;
	rx->cur_c = c;
	tc_scan_init(&rx->cur, rx->map.nch, scan_time(rx, c), c);
	memset(rx->got, 0, sizeof(rx->got));
	if ((uint32_t)(c - rx->last_c) < 0x80000000u)
		rx->last_c = c;
	rx->seen_scan = 1;
}

/* The counter jumped from rx->last_c to c: the scans between were lost. */
static void gap_to(struct can_rx *rx, uint32_t c)
{
	uint32_t from = rx->last_c + 1, n = c - from;
	double dur = n * rx->period_s;
	int fill = dur <= rx->map.fill_max_s && n <= FILL_MAX_ROWS;
	struct can_rx_item *it;

	if (n == 0)
		return;
	rx->st.lost_scans += n;
	rx->st.lost_frames += (uint64_t)n * (uint64_t)(rx->map.nch + 1);
	if (rx->stats)
		rx->stats->lost_frames += (uint64_t)n * (uint64_t)(rx->map.nch + 1);
	report(rx, CAN_EV_GAP, TC_EV_DROPOUT, NULL, (double)n,
	       "%u scans lost (%.0f s): the scan counter jumped from %u to %u%s", (unsigned)n, dur,
	       (unsigned)rx->last_c, (unsigned)c,
	       fill ? "; recorded as missing" : "; too long to record as rows");
	if (!fill)
		return;
	it = enqueue(rx);
	if (it) {
		it->fill = 1;
		it->from = it->base = from;
		it->to = c;
		it->t_base = scan_time(rx, from);
		it->period = rx->period_s;
	}
}

static void bridge_reset(struct can_rx *rx, const char *why)
{
	close_scan(rx);
	rx->st.resets++;
	if (rx->stats)
		rx->stats->resets++;
	report(rx, CAN_EV_BRIDGE, TC_EV_DROPOUT, NULL, NAN,
	       "bridge reset: %s; the time goes on after %.0f s", why,
	      isnan(rx->last_t) ? 0.0 : rx->last_t);
	rx->synced = 0;
	rx->hb_seen = 0;
}

/* ---- the frame types ---------------------------------------------------------------------- */

static int on_scan(struct can_rx *rx, const struct fwbus_scan *s)
{
	double period = s->period_us * 1e-6;
	char why[96];

	if (s->period_us < PERIOD_MIN_US || s->period_us > PERIOD_MAX_US) {
		rx->st.bad_field++;
		if (rx->stats)
			rx->stats->bad_frames++;
		report(rx, CAN_EV_BAD, TC_EV_DROPOUT, NULL, NAN,
		       "SCAN %u with a period of %u µs (expected 1 ms .. 1 h); dropped",
		       (unsigned)s->counter, (unsigned)s->period_us);
		return FWBUS_E_FIELD;
	}
	if (!rx->synced) {
		anchor(rx, s->counter, period);
		open_scan(rx, s->counter);
		return 0;
	}
	if (s->counter == rx->last_c) {
		rx->st.duplicates++;
		if (rx->stats)
			rx->stats->bad_frames++;
		report(rx, CAN_EV_BAD, TC_EV_DROPOUT, NULL, NAN, "SCAN %u twice; the second ignored",
		       (unsigned)s->counter);
		return CAN_RX_E_DUPLICATE;
	}
	if ((uint32_t)(s->counter - rx->last_c) - 1u < 0x7fffffffu) { /* forward */
		if (period != rx->period_s) {
			report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, NULL, period,
			       "the bridge's scan period changed from %g s to %g s", rx->period_s,
			       period);
			rx->anchor_t = scan_time(rx, rx->last_c);
			rx->anchor_c = rx->last_c;
			rx->period_s = period;
		}
		close_scan(rx);
		gap_to(rx, s->counter);
		open_scan(rx, s->counter);
		return 0;
	}
	if (s->counter >= RESET_COUNTER_MAX) {
		/* not a restart (those count from 0): a stray frame */
		rx->st.late++;
		if (rx->stats)
			rx->stats->bad_frames++;
		report(rx, CAN_EV_BAD, TC_EV_DROPOUT, NULL, NAN,
		       "SCAN %u arrived after scan %u; dropped", (unsigned)s->counter,
		       (unsigned)rx->last_c);
		return CAN_RX_E_LATE;
	}
	snprintf(why, sizeof(why), "the scan counter went back from %u to %u",
		 (unsigned)rx->last_c, (unsigned)s->counter);
	bridge_reset(rx, why);
	anchor(rx, s->counter, period);
	open_scan(rx, s->counter);
	return 0;
}

static int place(struct can_rx *rx, const struct fwbus_chan *c, int field_bad)
{
	int idx = rx->index_of[c->channel];
	double scale;

	if (idx < 0) {
		rx->st.unknown_channel++;
		if (rx->stats)
			rx->stats->unknown_ids++;
		if (!(rx->unknown_ch_seen[c->channel / 8] & (1u << (c->channel % 8)))) {
			rx->unknown_ch_seen[c->channel / 8] |= (uint8_t)(1u << (c->channel % 8));
			emitf(rx, TC_EV_DROPOUT, NULL, c->channel,
			      "the bridge sends channel %u, which rig.conf does not configure; "
			      "ignored",
			      c->channel);
		}
		return CAN_RX_E_CHANNEL;
	}
	if (rx->got[idx]) {
		rx->st.duplicates++;
		if (rx->stats)
			rx->stats->bad_frames++;
		report(rx, CAN_EV_BAD, TC_EV_DROPOUT, rx->map.name[idx], NAN,
		       "channel %s twice in scan %u; the first kept", rx->map.name[idx],
		       (unsigned)rx->cur_c);
		return CAN_RX_E_DUPLICATE;
	}
	rx->got[idx] = 1;
	rx->st.ok++;
	if (field_bad || c->unit != (rx->map.kind[idx] == TC_CH_STRAIN ? FWBUS_UNIT_STRAIN
								     : FWBUS_UNIT_TEMP)) {
		rx->cur.status[idx] = TC_ST_DECODE;
		rx->st.decode_errors++;
		if (rx->stats)
			rx->stats->bad_frames++;
		report(rx, CAN_EV_BAD, TC_EV_DROPOUT, rx->map.name[idx], NAN,
		       "channel %s arrives in unit %u, configured as a %s channel; recorded as a "
		       "decode error",
		       rx->map.name[idx], c->unit,
		       rx->map.kind[idx] == TC_CH_STRAIN ? "strain" : "temperature");
		return 0;
	}
	if (c->status) {
		rx->cur.status[idx] = c->status;
		return 0;
	}
	if (c->value == FWBUS_NO_VALUE) {
		rx->cur.status[idx] = TC_ST_DECODE;
		rx->st.decode_errors++;
		if (rx->stats)
			rx->stats->bad_frames++;
		report(rx, CAN_EV_BAD, TC_EV_DROPOUT, rx->map.name[idx], NAN,
		       "channel %s: no value and no status in scan %u; recorded as a decode error",
		       rx->map.name[idx], (unsigned)rx->cur_c);
		return 0;
	}
	scale = fwbus_unit_scale(c->unit);
	rx->cur.v[idx] = c->value / scale;
	rx->cur.status[idx] = 0;
	return 0;
}

static int on_chan(struct can_rx *rx, const struct fwbus_chan *c, int field_bad)
{
	uint32_t cc;
	int16_t d;

	int rc;

	if (!rx->synced) {
		rx->st.before_sync++;
		return CAN_RX_E_UNSYNCED;
	}
	/* the nearest counter to the last one with these low 16 bits */
	d = (int16_t)(uint16_t)(c->counter - (uint16_t)rx->last_c);
	cc = rx->last_c + (uint32_t)(int32_t)d;
	if (!(rx->open && cc == rx->cur_c)) {
		if ((uint32_t)(cc - rx->last_c) - 1u < 0x7fffffffu) {
			/* a later scan whose SCAN frame was lost */
			close_scan(rx);
			rx->st.lost_frames++;
			if (rx->stats)
				rx->stats->lost_frames++;
			gap_to(rx, cc);
			open_scan(rx, cc);
		} else {
			rx->st.late++;
			if (rx->stats)
				rx->stats->bad_frames++;
			report(rx, CAN_EV_BAD, TC_EV_DROPOUT, NULL, NAN,
			       "a frame of scan %u arrived after that scan was closed (at %u); "
			       "dropped",
			       (unsigned)cc, (unsigned)rx->last_c);
			return CAN_RX_E_LATE;
		}
	}
	rc = place(rx, c, field_bad);
	if (c->last)
		close_scan(rx);
	return rc;
}

static const char *state_name(uint8_t s)
{
	switch (s) {
	case FWBUS_STATE_OPERATIONAL:
		return "operational";
	case FWBUS_STATE_STOPPED:
		return "stopped";
	case FWBUS_STATE_PREOP:
		return "pre-operational";
	default:
		return "booting";
	}
}

static void on_heartbeat(struct can_rx *rx, const struct fwbus_heartbeat *h)
{
	const struct fwbus_heartbeat *o = rx->hb_seen ? &rx->hb : NULL;
	uint8_t rise = (uint8_t)(h->flags & ~(o ? o->flags : 0));
	uint8_t fall = (uint8_t)(o ? o->flags & ~h->flags : 0);

	if (h->version != FWBUS_VERSION && !rx->version_warned) {
		rx->version_warned = 1;
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, NULL, h->version,
		      "the bridge speaks protocol version %u; this host speaks version %d",
		      h->version, FWBUS_VERSION);
	}
	if (h->nch != rx->map.nch && !rx->nch_warned) {
		rx->nch_warned = 1;
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, NULL, h->nch,
		      "the bridge sends %u channels, rig.conf configures %d", h->nch, rx->map.nch);
	}
	if ((!o && h->state != FWBUS_STATE_OPERATIONAL) || (o && o->state != h->state))
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, NULL, h->state, "the bridge is %s", state_name(h->state));
	if (rise & FWBUS_HB_LINK_DOWN)
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, NULL, NAN, "the bridge lost its link to the DM-YB1820");
	if (fall & FWBUS_HB_LINK_DOWN)
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, NULL, NAN, "the bridge's link to the DM-YB1820 is back");
	if (rise & FWBUS_HB_ERROR_PASSIVE)
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, NULL, h->tec, "the bridge's CAN controller is error passive");
	if (h->flags & FWBUS_HB_BUS_OFF_RECOVERED)
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, NULL, NAN, "the bridge recovered from bus-off");
	if (o) {
		uint16_t d = (uint16_t)(h->dropped - o->dropped);
		if (d) {
			rx->st.bridge_dropped += d;
			report(rx, CAN_EV_BRIDGE, TC_EV_DROPOUT, NULL, d,
			      "the bridge dropped %u frames (transmit queue full or send failure)",
			      (unsigned)d);
		}
	} else if (h->dropped) {
		rx->st.bridge_dropped += h->dropped;
	}
	rx->hb = *h;
	rx->hb_seen = 1;
}

static void on_emcy(struct can_rx *rx, const struct fwbus_emcy *e)
{
	const char *ch = NULL;
	int idx = e->channel != FWBUS_EMCY_NO_CHANNEL ? rx->index_of[e->channel] : -1;

	if (idx >= 0)
		ch = rx->map.name[idx];
	switch (e->code) {
	case FWBUS_EMCY_RESET:
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, ch, e->code, "bridge emergency cleared (error reset)");
		break;
	case FWBUS_EMCY_CAN_OVERRUN:
		report(rx, CAN_EV_BRIDGE, TC_EV_DROPOUT, ch, e->code,
		       "bridge emergency 0x8110: CAN overrun, its transmit queue was full and "
		       "frames were lost");
		break;
	case FWBUS_EMCY_ERROR_PASSIVE:
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, ch, e->code, "bridge emergency 0x8120: CAN error passive");
		break;
	case FWBUS_EMCY_BUS_OFF_RECOVERED:
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, ch, e->code, "bridge emergency 0x8140: recovered from bus-off");
		break;
	case FWBUS_EMCY_LINK_LOST:
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, ch, e->code,
		      "bridge emergency 0xFF10: link to the DM-YB1820 lost at scan %u",
		      (unsigned)e->counter);
		break;
	default:
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, ch, e->code,
		      "bridge emergency 0x%04X (error register 0x%02X) at scan %u", e->code, e->reg,
		      (unsigned)e->counter);
	}
}

/* SocketCAN error frames (linux/can/error.h's classes and controller bits). */
static void on_error_frame(struct can_rx *rx, const struct tc_frame *f)
{
	static const struct {
		uint32_t bit;
		const char *text;
	} classes[] = {
		{0x001, "transmit timeout"}, {0x002, "lost arbitration"},
		{0x008, "protocol violation"}, {0x010, "transceiver error"},
		{0x020, "no acknowledgement"}, {0x040, "bus-off"},
		{0x080, "bus error"},	       {0x100, "controller restarted"},
	};
	static const struct {
		uint8_t bit;
		const char *text;
	} ctrl[] = {
		{0x01, "receive overflow"}, {0x02, "transmit overflow"}, {0x04, "receive warning"},
		{0x08, "transmit warning"}, {0x10, "receive passive"},	 {0x20, "transmit passive"},
		{0x40, "back to error active"},
	};
	uint32_t cls = f->id & TC_FRAME_ID_MASK;
	char text[160];
	size_t len = 0;
	int serious = (cls & 0x140) != 0;

	rx->st.error_frames++;
	if (rx->stats)
		rx->stats->bad_frames++;
	text[0] = '\0';
	for (size_t i = 0; i < TC_ARRAY_SIZE(classes); i++)
		if ((cls & classes[i].bit) && len < sizeof(text))
			len += (size_t)snprintf(text + len, sizeof(text) - len, "%s%s",
						len ? ", " : "", classes[i].text);
	if ((cls & 0x004) && f->len > 1) {
		for (size_t i = 0; i < TC_ARRAY_SIZE(ctrl); i++)
			if ((f->data[1] & ctrl[i].bit) && len < sizeof(text))
				len += (size_t)snprintf(text + len, sizeof(text) - len, "%s%s",
							len ? ", " : "", ctrl[i].text);
		if (f->data[1] & 0x31)
			serious = 1;
	}
	if (!len)
		snprintf(text, sizeof(text), "class 0x%X", (unsigned)cls);
	if (serious)
		report(rx, CAN_EV_BRIDGE, TC_EV_ALARM, NULL, NAN, "CAN error frame: %s", text);
	else
		report(rx, CAN_EV_ERRFRAME, TC_EV_DROPOUT, NULL, NAN, "CAN error frame: %s", text);
}

static void on_unknown(struct can_rx *rx, const struct tc_frame *f, int other, unsigned node)
{
	uint32_t key = f->id & ~TC_FRAME_RTR;
	char ft[40];
	int seen = 0;

	if (other)
		rx->st.other_node++;
	else
		rx->st.foreign++;
	if (rx->stats)
		rx->stats->unknown_ids++;
	for (int i = 0; i < rx->nseen_ids; i++)
		if (rx->seen_ids[i] == key)
			seen = 1;
	if (seen)
		return;
	frame_text(f, ft, sizeof(ft));
	if (rx->nseen_ids < CAN_RX_SEEN_IDS) {
		rx->seen_ids[rx->nseen_ids++] = key;
		if (other)
			emitf(rx, TC_EV_DROPOUT, NULL, node,
			      "frames of node %u on the bus (first: %s); counted and ignored", node,
			      ft);
		else
			emitf(rx, TC_EV_DROPOUT, NULL, NAN,
			      "frames with an id the bridge does not use (first: %s); counted and "
			      "ignored",
			      ft);
		return;
	}
	report(rx, CAN_EV_UNKNOWN, TC_EV_DROPOUT, NULL, NAN,
	       "frames with yet another unknown id (%s); counted and ignored", ft);
}

static int on_bad(struct can_rx *rx, const struct tc_frame *f, int rc, const struct fwbus_msg *m)
{
	static const char *const names[] = {[FWBUS_NMT] = "NMT",     [FWBUS_EMCY] = "EMCY",
					    [FWBUS_SCAN] = "SCAN",   [FWBUS_CHAN] = "CHAN",
					    [FWBUS_BOOTUP] = "boot-up", [FWBUS_HEARTBEAT] = "heartbeat",
					    [FWBUS_GUARD] = "GUARD"};
	char ft[40];

	if (rc == FWBUS_E_LEN)
		rx->st.bad_len++;
	else
		rx->st.bad_field++;
	if (rx->stats)
		rx->stats->bad_frames++;
	report(rx, CAN_EV_BAD, TC_EV_DROPOUT, NULL, NAN, "bad %s frame %s: %s",
	       names[m->type], frame_text(f, ft, sizeof(ft)),
	       rc == FWBUS_E_LEN ? "wrong length" : "a field outside the protocol");
	return rc;
}

int can_rx_push(struct can_rx *rx, const struct tc_frame *f)
{
	struct fwbus_frame bf;
	struct fwbus_msg m;
	int rc;

	rx->now = f->t;
	rx->st.frames++;
	report_suppressed(rx, 0);
	if (rx->stats)
		rx->stats->frames++;
	if (f->id & TC_FRAME_ERR) {
		on_error_frame(rx, f);
		return CAN_RX_E_ERRFRAME;
	}
	bf.id = f->id;
	bf.len = f->len;
	memcpy(bf.data, f->data, sizeof(bf.data));
	rc = fwbus_decode(&bf, rx->map.node, &m);
	if (rc == FWBUS_E_FOREIGN) {
		on_unknown(rx, f, 0, 0);
		return rc;
	}
	if (rc == FWBUS_E_NODE) {
		if (m.type == FWBUS_NMT || m.type == FWBUS_GUARD) {
			rx->st.host++; /* a master's traffic to another node */
			return 0;
		}
		on_unknown(rx, f, 1, m.node);
		return rc;
	}
	if (rc == FWBUS_E_FIELD && m.type == FWBUS_CHAN)
		return on_chan(rx, &m.u.chan, 1);
	if (rc != FWBUS_OK)
		return on_bad(rx, f, rc, &m);
	if (m.type != FWBUS_NMT && m.type != FWBUS_GUARD) {
		if (rx->silent)
			report(rx, CAN_EV_BRIDGE, TC_EV_DROPOUT, NULL, rx->now - rx->last_bridge_t,
			       "frames from the bridge again, after %.0f s of silence",
			       isnan(rx->last_bridge_t) ? rx->now : rx->now - rx->last_bridge_t);
		rx->silent = 0;
		rx->last_bridge_t = rx->now;
	}
	if (m.type == FWBUS_CHAN)
		return on_chan(rx, &m.u.chan, 0); /* counts ok itself, once placed */
	if (m.type == FWBUS_NMT || m.type == FWBUS_GUARD) {
		rx->st.host++;
		return 0;
	}
	if (m.type == FWBUS_SCAN) {
		rc = on_scan(rx, &m.u.scan);
		if (rc == 0)
			rx->st.ok++;
		return rc;
	}
	rx->st.ok++;
	switch (m.type) {
	case FWBUS_BOOTUP:
		if (rx->seen_scan)
			bridge_reset(rx, "the bridge restarted (boot-up message)");
		return 0;
	case FWBUS_HEARTBEAT:
		on_heartbeat(rx, &m.u.hb);
		return 0;
	case FWBUS_EMCY:
		on_emcy(rx, &m.u.emcy);
		return 0;
	default:
		return 0;
	}
}

void can_rx_watch(struct can_rx *rx, double now, double since, double silence_s)
{
	double from = isnan(rx->last_bridge_t) ? since : rx->last_bridge_t;

	if (rx->silent || now - from < silence_s)
		return;
	rx->silent = 1;
	if (now > rx->now)
		rx->now = now;
	if (isnan(rx->last_bridge_t))
		report(rx, CAN_EV_BRIDGE, TC_EV_DROPOUT, NULL, now - from,
		       "no frame from the bridge (node %u) in the %.0f s since the start: is it "
		       "connected and powered, is the node id right?",
		       rx->map.node, now - from);
	else
		report(rx, CAN_EV_BRIDGE, TC_EV_DROPOUT, NULL, now - from,
		       "no frame from the bridge for %.0f s", now - from);
}

uint64_t can_rx_rejected(const struct can_rx *rx)
{
	const struct can_rx_stats *s = &rx->st;

	return s->bad_len + s->bad_field + s->duplicates + s->late + s->foreign + s->other_node +
	       s->error_frames + s->unknown_channel + s->before_sync;
}

int can_rx_ready(const struct can_rx *rx)
{
	return rx->qlen;
}

int can_rx_pop(struct can_rx *rx, struct tc_scan *out)
{
	struct can_rx_item *it;

	if (!rx->qlen)
		return 0;
	it = &rx->q[rx->qhead];
	if (it->fill) {
		tc_scan_init(out, rx->map.nch,
			     it->t_base + (double)(uint32_t)(it->from - it->base) * it->period,
			     it->from);
		rx->st.filled_scans++;
		if (++it->from == it->to) {
			rx->qhead = (rx->qhead + 1) % CAN_RX_QLEN;
			rx->qlen--;
		}
	} else {
		*out = it->scan;
		rx->qhead = (rx->qhead + 1) % CAN_RX_QLEN;
		rx->qlen--;
	}
	rx->st.scans++;
	if (rx->stats)
		rx->stats->scans++;
	for (int i = 0; i < out->n; i++) {
		if (out->status[i]) {
			rx->st.missing_values++;
			if (rx->stats)
				rx->stats->missing++;
		}
	}
	return 1;
}

void can_rx_describe(const struct can_rx *rx, char *buf, size_t n)
{
	const struct can_rx_stats *s = &rx->st;

	snprintf(buf, n,
		 "%llu frames, %llu scans (%llu filled), %llu lost (%llu scans), %llu dropped by "
		 "the bridge, %llu bad, %llu late/dup, %llu unknown, %llu other nodes, %llu error "
		 "frames, %llu resets",
		 (unsigned long long)s->frames, (unsigned long long)s->scans,
		 (unsigned long long)s->filled_scans, (unsigned long long)s->lost_frames,
		 (unsigned long long)s->lost_scans, (unsigned long long)s->bridge_dropped,
		 (unsigned long long)(s->bad_len + s->bad_field + s->decode_errors),
		 (unsigned long long)(s->late + s->duplicates),
		 (unsigned long long)(s->foreign + s->unknown_channel),
		 (unsigned long long)s->other_node, (unsigned long long)s->error_frames,
		 (unsigned long long)s->resets);
}

void can_rx_flush(struct can_rx *rx, double t)
{
	const struct can_rx_stats *s = &rx->st;
	char text[TC_EV_TEXT_LEN];

	if (t > rx->now)
		rx->now = t;
	close_scan(rx);
	report_suppressed(rx, 1);
	if (s->lost_frames || s->bad_len || s->bad_field || s->decode_errors ||
	    s->late || s->duplicates || s->foreign || s->other_node || s->error_frames ||
	    s->resets || s->unknown_channel || s->bridge_dropped || s->device_drops) {
		can_rx_describe(rx, text, sizeof(text));
		emitf(rx, TC_EV_DROPOUT, NULL, NAN, "bus: %s", text);
	}
}
