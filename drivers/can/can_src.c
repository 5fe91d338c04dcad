/*
 * can/can_src.c - what the bus sources (slcan, SocketCAN, candump logs) share: the rig.bridge
 * group, the channel map, and the one frame path into the decoder with scans handed on one per
 * turn of the event loop (can_rx.h).
 */
#include "can_rx.h"

#include <stdarg.h>
#include <string.h>

int can_bridge_cfg_load(const struct tc_config *cfg, struct can_bridge_cfg *out)
{
	static const char *const known[] = {"node_id", "heartbeat_ms", "autostart", "fill_max_s",
					    NULL};
	struct tc_cfg_ctx cx = {.label = cfg->path};
	const config_setting_t *g = cfg->tree ? config_lookup(cfg->tree, "rig.bridge") : NULL;
	double node = 1, hb = 1000, fill = 600;
	char where[512];
	int rc;

	out->node_id = 1;
	out->heartbeat_ms = 1000;
	out->autostart = 1;
	out->fill_max_s = 600;
	if (!g)
		return 0;
	if (!config_setting_is_group(g))
		return tc_err(-EINVAL, "%s: expected a group { node_id = ...; }",
			      tc_cfg_where(&cx, g, where, sizeof(where)));
	if ((rc = tc_cfg_only(&cx, g, known)) < 0 ||
	    (rc = tc_cfg_number(&cx, g, "node_id", 0, 1, 1, 127, "(CANopen node id)", &node)) < 0 ||
	    (rc = tc_cfg_number(&cx, g, "heartbeat_ms", 0, 1000, 0, 60000, "ms", &hb)) < 0 ||
	    (rc = tc_cfg_number(&cx, g, "fill_max_s", 0, 600, 0, 86400, "s", &fill)) < 0 ||
	    (rc = can_cfg_bool(&cx, g, "autostart", 1, &out->autostart)) < 0)
		return rc;
	if (node != (int)node || hb != (int)hb)
		return tc_err(-EINVAL, "%s: node_id and heartbeat_ms must be whole numbers",
			      tc_cfg_where(&cx, g, where, sizeof(where)));
	out->node_id = (int)node;
	out->heartbeat_ms = (int)hb;
	out->fill_max_s = fill;
	return 0;
}

int can_cfg_bool(const struct tc_cfg_ctx *cx, const config_setting_t *grp, const char *key,
		 int def, int *out)
{
	const config_setting_t *s = config_setting_get_member(grp, key);
	char where[512];

	if (!s) {
		*out = def;
		return 0;
	}
	if (config_setting_type(s) != CONFIG_TYPE_BOOL)
		return tc_err(-EINVAL, "%s: expected true or false",
			      tc_cfg_where(cx, s, where, sizeof(where)));
	*out = config_setting_get_bool(s);
	return 0;
}

int can_rx_map_from_config(struct can_rx_map *map, const struct tc_config *cfg,
			   const struct can_bridge_cfg *bridge)
{
	memset(map, 0, sizeof(*map));
	map->node = (uint8_t)bridge->node_id;
	map->nch = cfg->nch;
	map->period_s = 1.0 / cfg->scan_rate_hz;
	map->fill_max_s = bridge->fill_max_s;
	for (int i = 0; i < cfg->nch; i++) {
		if (cfg->ch[i].id > 255)
			return tc_err(-EINVAL,
				      "%s: channel \"%s\" has id %u, but the bridge protocol numbers "
				      "channels 0..255",
				      cfg->path, cfg->ch[i].name, cfg->ch[i].id);
		map->wire[i] = cfg->ch[i].id;
		map->kind[i] = cfg->ch[i].kind;
		tc_strlcpy(map->name[i], cfg->ch[i].name, sizeof(map->name[i]));
	}
	return 0;
}

/* ---- the shared plumbing ------------------------------------------------------------------ */

static void rx_event(void *user, const struct tc_event *ev)
{
	struct can_src *cs = user;

	if (cs->src->sink.event)
		cs->src->sink.event(cs->src->sink.user, ev);
}

int can_src_init(struct can_src *cs, struct tc_source *src, const struct tc_config *cfg)
{
	struct can_rx_map map;
	int rc;

	memset(cs, 0, sizeof(*cs));
	cs->src = src;
	cs->cont_timer = -1;
	if ((rc = can_bridge_cfg_load(cfg, &cs->bridge)) < 0 ||
	    (rc = can_rx_map_from_config(&map, cfg, &cs->bridge)) < 0)
		return rc;
	can_rx_init(&cs->rx, &map, &src->stats, rx_event, cs);
	return 0;
}

/* The bridge is silent when nothing good came for 5 s or 3 scan periods, whichever is longer. */
static int watchdog(struct tc_loop *l, void *ctx, double now)
{
	struct can_src *cs = ctx;
	double silence = 3 * cs->rx.period_s > 5.0 ? 3 * cs->rx.period_s : 5.0;

	(void)l;
	if (!cs->ended)
		can_rx_watch(&cs->rx, now, cs->started, silence);
	return 0;
}

void can_src_start(struct can_src *cs, struct tc_loop *loop, int (*cont)(void *ctx), void *ctx)
{
	cs->loop = loop;
	cs->cont = cont;
	cs->cont_ctx = ctx;
	cs->started = tc_clock_now(loop->clock);
	if (tc_loop_add_timer(loop, cs->started + 1.0, 1.0, watchdog, cs) < 0)
		tc_warn("bus: no timer left for the bridge's watchdog");
}

int can_src_frame(struct can_src *cs, const struct tc_frame *f)
{
	if (cs->src->sink.frame)
		cs->src->sink.frame(cs->src->sink.user, f);
	return can_rx_push(&cs->rx, f);
}

int can_src_deliver(struct can_src *cs)
{
	struct tc_scan s;

	if (!can_rx_pop(&cs->rx, &s))
		return 0;
	if (cs->src->clock)
		tc_clock_advance_to(cs->src->clock, s.t); /* MAX mode: time follows the bus */
	if (cs->src->sink.scan)
		cs->src->sink.scan(cs->src->sink.user, &s);
	return 1;
}

void can_src_device_drops(struct can_src *cs, uint64_t n, const char *fmt, ...)
{
	char text[TC_EV_TEXT_LEN];
	va_list ap;

	if (!n)
		return;
	cs->rx.st.device_drops += n;
	cs->src->stats.lost_frames += n;
	va_start(ap, fmt);
	vsnprintf(text, sizeof(text), fmt, ap);
	va_end(ap);
	can_src_event(cs, TC_EV_DROPOUT, "%s", text);
}

static int cont_fire(struct tc_loop *l, void *ctx, double now)
{
	struct can_src *cs = ctx;

	(void)l;
	(void)now;
	cs->cont_timer = -1;
	return cs->cont ? cs->cont(cs->cont_ctx) : 0;
}

int can_src_again(struct can_src *cs)
{
	int h;

	if (cs->cont_timer >= 0 || !cs->loop)
		return 0;
	h = tc_loop_add_timer(cs->loop, tc_clock_now(cs->loop->clock), 0, cont_fire, cs);
	if (h < 0)
		return h;
	cs->cont_timer = h;
	return 0;
}

void can_src_event(struct can_src *cs, enum tc_event_kind kind, const char *fmt, ...)
{
	struct tc_event ev;
	va_list ap;
	double t = cs->src->clock ? tc_clock_now(cs->src->clock) : 0.0;

	memset(&ev, 0, sizeof(ev));
	ev.t = t;
	ev.kind = kind;
	ev.value = NAN;
	va_start(ap, fmt);
	vsnprintf(ev.text, sizeof(ev.text), fmt, ap);
	va_end(ap);
	if (cs->src->sink.event)
		cs->src->sink.event(cs->src->sink.user, &ev);
}

void can_src_end(struct can_src *cs, const char *why)
{
	double t;

	if (cs->ended)
		return;
	cs->ended = 1;
	t = cs->src->clock ? tc_clock_now(cs->src->clock) : cs->rx.now;
	can_rx_flush(&cs->rx, t);
	while (can_src_deliver(cs))
		;
	if (why)
		can_src_event(cs, TC_EV_DROPOUT, "%s", why);
	if (cs->src->sink.end)
		cs->src->sink.end(cs->src->sink.user);
}
