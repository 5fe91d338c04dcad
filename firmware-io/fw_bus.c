/*
 * fw_bus.c - the codec of the bridge's CAN protocol (PROTOCOL.md, fw_bus.h): one encoder per frame
 * type and one decoder, byte by byte, little-endian. Shared by the firmware and the host.
 */
#include "fw_bus.h"

#include <string.h>

static void put_u16(uint8_t *p, uint16_t v)
{
	p[0] = (uint8_t)v;
	p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
	p[0] = (uint8_t)v;
	p[1] = (uint8_t)(v >> 8);
	p[2] = (uint8_t)(v >> 16);
	p[3] = (uint8_t)(v >> 24);
}

static uint16_t get_u16(const uint8_t *p)
{
	return (uint16_t)(p[0] | (uint16_t)p[1] << 8);
}

static uint32_t get_u32(const uint8_t *p)
{
	return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static int node_ok(uint8_t node)
{
	return node >= FWBUS_NODE_MIN && node <= FWBUS_NODE_MAX;
}

static void frame_init(struct fwbus_frame *f, uint32_t id, uint8_t len)
{
	memset(f, 0, sizeof(*f));
	f->id = id;
	f->len = len;
}

const char *fwbus_result_name(enum fwbus_result r)
{
	switch (r) {
	case FWBUS_OK:
		return "ok";
	case FWBUS_E_FOREIGN:
		return "not a frame of the bridge protocol";
	case FWBUS_E_NODE:
		return "a frame of another node";
	case FWBUS_E_LEN:
		return "wrong length";
	case FWBUS_E_FIELD:
		return "a field outside the protocol";
	}
	return "?";
}

int fwbus_encode_scan(struct fwbus_frame *f, uint8_t node, const struct fwbus_scan *s)
{
	if (!node_ok(node) || s->period_us == 0)
		return FWBUS_E_FIELD;
	frame_init(f, FWBUS_FN_SCAN + node, 8);
	put_u32(f->data, s->counter);
	put_u32(f->data + 4, s->period_us);
	return FWBUS_OK;
}

int fwbus_encode_chan(struct fwbus_frame *f, uint8_t node, const struct fwbus_chan *c)
{
	int32_t v = c->value;

	if (!node_ok(node) || c->status > FWBUS_ST_MASK || c->unit > FWBUS_UNIT_TEMP)
		return FWBUS_E_FIELD;
	if (c->status)
		v = FWBUS_NO_VALUE;
	else if (v == FWBUS_NO_VALUE)
		return FWBUS_E_FIELD;
	frame_init(f, FWBUS_FN_CHAN + node, 8);
	put_u16(f->data, c->counter);
	f->data[2] = c->channel;
	f->data[3] = (uint8_t)(c->status | c->unit << 4 | (c->last ? 0x40 : 0));
	put_u32(f->data + 4, (uint32_t)v);
	return FWBUS_OK;
}

int fwbus_encode_bootup(struct fwbus_frame *f, uint8_t node)
{
	if (!node_ok(node))
		return FWBUS_E_FIELD;
	frame_init(f, FWBUS_FN_HEARTBEAT + node, 1);
	f->data[0] = FWBUS_STATE_BOOT;
	return FWBUS_OK;
}

static int state_ok(uint8_t s)
{
	return s == FWBUS_STATE_STOPPED || s == FWBUS_STATE_OPERATIONAL || s == FWBUS_STATE_PREOP;
}

int fwbus_encode_heartbeat(struct fwbus_frame *f, uint8_t node, const struct fwbus_heartbeat *h)
{
	if (!node_ok(node) || !state_ok(h->state))
		return FWBUS_E_FIELD;
	frame_init(f, FWBUS_FN_HEARTBEAT + node, 8);
	f->data[0] = h->state;
	f->data[1] = h->version;
	f->data[2] = h->nch;
	f->data[3] = h->flags;
	f->data[4] = h->tec;
	f->data[5] = h->rec;
	put_u16(f->data + 6, h->dropped);
	return FWBUS_OK;
}

int fwbus_encode_emcy(struct fwbus_frame *f, uint8_t node, const struct fwbus_emcy *e)
{
	if (!node_ok(node))
		return FWBUS_E_FIELD;
	frame_init(f, FWBUS_FN_EMCY + node, 8);
	put_u16(f->data, e->code);
	f->data[2] = e->reg;
	f->data[3] = e->channel;
	put_u32(f->data + 4, e->counter);
	return FWBUS_OK;
}

static int nmt_cmd_ok(uint8_t c)
{
	return c == FWBUS_NMT_START || c == FWBUS_NMT_STOP || c == FWBUS_NMT_PREOP ||
	       c == FWBUS_NMT_RESET_NODE || c == FWBUS_NMT_RESET_COMM;
}

int fwbus_encode_nmt(struct fwbus_frame *f, uint8_t cmd, uint8_t node)
{
	if (!nmt_cmd_ok(cmd) || node > FWBUS_NODE_MAX)
		return FWBUS_E_FIELD;
	frame_init(f, FWBUS_FN_NMT, 2);
	f->data[0] = cmd;
	f->data[1] = node;
	return FWBUS_OK;
}

int fwbus_encode_guard(struct fwbus_frame *f, uint8_t node)
{
	if (!node_ok(node))
		return FWBUS_E_FIELD;
	frame_init(f, (FWBUS_FN_HEARTBEAT + node) | FWBUS_RTR, 0);
	return FWBUS_OK;
}

/* ---- decoding ----------------------------------------------------------------------------- */

static int decode_nmt(const struct fwbus_frame *f, uint8_t node, struct fwbus_msg *m)
{
	if (f->id & FWBUS_RTR)
		return FWBUS_E_FOREIGN;
	if (f->len != 2)
		return FWBUS_E_LEN;
	m->type = FWBUS_NMT;
	m->u.nmt.cmd = f->data[0];
	m->u.nmt.node = f->data[1];
	m->node = f->data[1];
	if (!nmt_cmd_ok(f->data[0]) || f->data[1] > FWBUS_NODE_MAX)
		return FWBUS_E_FIELD;
	if (node && f->data[1] && f->data[1] != node)
		return FWBUS_E_NODE;
	return FWBUS_OK;
}

static int decode_heartbeat(const struct fwbus_frame *f, struct fwbus_msg *m)
{
	if (f->id & FWBUS_RTR) {
		m->type = FWBUS_GUARD;
		return f->len <= 1 ? FWBUS_OK : FWBUS_E_LEN;
	}
	if (f->len == 1) {
		m->type = FWBUS_BOOTUP;
		return f->data[0] == FWBUS_STATE_BOOT ? FWBUS_OK : FWBUS_E_FIELD;
	}
	m->type = FWBUS_HEARTBEAT;
	if (f->len != 8)
		return FWBUS_E_LEN;
	m->u.hb.state = f->data[0];
	m->u.hb.version = f->data[1];
	m->u.hb.nch = f->data[2];
	m->u.hb.flags = f->data[3];
	m->u.hb.tec = f->data[4];
	m->u.hb.rec = f->data[5];
	m->u.hb.dropped = get_u16(f->data + 6);
	return state_ok(f->data[0]) ? FWBUS_OK : FWBUS_E_FIELD;
}

static int decode_chan(const struct fwbus_frame *f, struct fwbus_msg *m)
{
	struct fwbus_chan *c = &m->u.chan;

	m->type = FWBUS_CHAN;
	if (f->len != 8)
		return FWBUS_E_LEN;
	c->counter = get_u16(f->data);
	c->channel = f->data[2];
	c->status = f->data[3] & FWBUS_ST_MASK;
	c->unit = (f->data[3] >> 4) & 0x3;
	c->last = (f->data[3] >> 6) & 0x1;
	c->value = (int32_t)get_u32(f->data + 4);
	return c->unit > FWBUS_UNIT_TEMP ? FWBUS_E_FIELD : FWBUS_OK;
}

int fwbus_decode(const struct fwbus_frame *f, uint8_t node, struct fwbus_msg *m)
{
	uint32_t id, fn;
	uint8_t n;

	memset(m, 0, sizeof(*m));
	if (f->id & (FWBUS_EFF | FWBUS_ERR))
		return FWBUS_E_FOREIGN;
	if (f->len > 8)
		return FWBUS_E_LEN;
	id = f->id & FWBUS_ID_MASK;
	if (id > 0x7ff)
		return FWBUS_E_FOREIGN;
	if (id == FWBUS_FN_NMT)
		return decode_nmt(f, node, m);
	fn = id & 0x780;
	n = (uint8_t)(id & 0x7f);
	if (n == 0 || (fn != FWBUS_FN_EMCY && fn != FWBUS_FN_SCAN && fn != FWBUS_FN_CHAN &&
		       fn != FWBUS_FN_HEARTBEAT))
		return FWBUS_E_FOREIGN;
	if ((f->id & FWBUS_RTR) && fn != FWBUS_FN_HEARTBEAT)
		return FWBUS_E_FOREIGN;
	m->node = n;
	if (node && n != node) {
		m->type = fn == FWBUS_FN_SCAN	  ? FWBUS_SCAN
			  : fn == FWBUS_FN_CHAN	  ? FWBUS_CHAN
			  : fn == FWBUS_FN_EMCY	  ? FWBUS_EMCY
			  : f->id & FWBUS_RTR	  ? FWBUS_GUARD
						  : FWBUS_HEARTBEAT;
		return FWBUS_E_NODE;
	}
	switch (fn) {
	case FWBUS_FN_EMCY:
		m->type = FWBUS_EMCY;
		if (f->len != 8)
			return FWBUS_E_LEN;
		m->u.emcy.code = get_u16(f->data);
		m->u.emcy.reg = f->data[2];
		m->u.emcy.channel = f->data[3];
		m->u.emcy.counter = get_u32(f->data + 4);
		return FWBUS_OK;
	case FWBUS_FN_SCAN:
		m->type = FWBUS_SCAN;
		if (f->len != 8)
			return FWBUS_E_LEN;
		m->u.scan.counter = get_u32(f->data);
		m->u.scan.period_us = get_u32(f->data + 4);
		return m->u.scan.period_us ? FWBUS_OK : FWBUS_E_FIELD;
	case FWBUS_FN_CHAN:
		return decode_chan(f, m);
	default:
		return decode_heartbeat(f, m);
	}
}
