/*
 * fw_bus.h - the bridge's CAN protocol, version 1 (firmware-io/PROTOCOL.md): identifiers, frame
 * layouts and the codec that the bridge firmware and the host share. It allocates nothing, uses
 * no floating point and no stdio, so it builds for a microcontroller as it is; values travel as
 * integer counts (0.01 µε, 0.001 °C) and the host converts them.
 *
 * Worked examples (node 1, candump notation ID#DATA, bytes little-endian):
 *
 *   701#00                 boot-up (CANopen's)
 *   701#0501090000000000   heartbeat: operational, version 1, 9 channels, flags 0, TEC 0, REC 0,
 *                          0 frames dropped
 *   181#302A000040420F00   SCAN: counter 10800 = 0x2A30, period 1000000 µs: t = 10800 s
 *   281#302A0000C7CFFFFF   CHAN: scan 0x2A30, channel 0, strain, -12345 counts = -123.45 µε
 *   281#302A085094260000   CHAN: scan 0x2A30, channel 8, temperature (0x10) + last (0x40),
 *                          9876 counts = 9.876 °C
 *   281#302A020200000080   CHAN: scan 0x2A30, channel 2, over range (status 0x02), no value
 *   081#10FF80FF302A0000   EMCY: code 0xFF10 (link lost), register 0x80, no channel, scan 10800
 *   000#0101               NMT: start node 1
 *   701#R                  GUARD: heartbeat request to node 1
 */
#ifndef FW_BUS_H
#define FW_BUS_H

#include <stdint.h>

#define FWBUS_VERSION 1

/* Identifier flags, the same bits as struct tc_frame's (core.h) and close to SocketCAN's. */
#define FWBUS_EFF 0x80000000u	  /* 29-bit extended identifier */
#define FWBUS_RTR 0x40000000u	  /* remote request */
#define FWBUS_ERR 0x20000000u	  /* error frame (SocketCAN) */
#define FWBUS_ID_MASK 0x1fffffffu /* the identifier itself */

struct fwbus_frame {
	uint32_t id; /* identifier | FWBUS_* flags */
	uint8_t len; /* 0..8 */
	uint8_t data[8];
};

/* CANopen function codes; the identifier is the code plus the node id (NMT: 0 alone). */
enum fwbus_fn {
	FWBUS_FN_NMT = 0x000,
	FWBUS_FN_EMCY = 0x080,
	FWBUS_FN_SCAN = 0x180,	    /* TPDO1 */
	FWBUS_FN_CHAN = 0x280,	    /* TPDO2, multiplexed by channel */
	FWBUS_FN_HEARTBEAT = 0x700, /* also the GUARD request (RTR) */
};

#define FWBUS_NODE_MIN 1
#define FWBUS_NODE_MAX 127

/* Channel status bits: the same as /acq/status (TC_ST_* in core.h). */
enum fwbus_status {
	FWBUS_ST_NOVALUE = 1u << 0,
	FWBUS_ST_OVERRANGE = 1u << 1,
	FWBUS_ST_OPEN = 1u << 2,
	FWBUS_ST_FAULT = 1u << 3,
};
#define FWBUS_ST_MASK 0x0fu

/* Units of a CHAN value. */
enum fwbus_unit {
	FWBUS_UNIT_STRAIN = 0, /* 0.01 µε per count */
	FWBUS_UNIT_TEMP = 1,   /* 0.001 °C per count */
};
#define FWBUS_STRAIN_PER_UE 100	 /* counts per µε */
#define FWBUS_TEMP_PER_C 1000	 /* counts per °C */
#define FWBUS_NO_VALUE INT32_MIN /* the value field of a channel without a value */

/* NMT states (heartbeat byte 0) and commands (NMT byte 0), CANopen's values. */
enum fwbus_nmt_state {
	FWBUS_STATE_BOOT = 0x00,
	FWBUS_STATE_STOPPED = 0x04,
	FWBUS_STATE_OPERATIONAL = 0x05,
	FWBUS_STATE_PREOP = 0x7f,
};
enum fwbus_nmt_cmd {
	FWBUS_NMT_START = 0x01,
	FWBUS_NMT_STOP = 0x02,
	FWBUS_NMT_PREOP = 0x80,
	FWBUS_NMT_RESET_NODE = 0x81,
	FWBUS_NMT_RESET_COMM = 0x82,
};

/* Heartbeat flags (byte 3). */
enum fwbus_hb_flag {
	FWBUS_HB_LINK_DOWN = 1u << 0,
	FWBUS_HB_ERROR_PASSIVE = 1u << 1,
	FWBUS_HB_BUS_OFF_RECOVERED = 1u << 2,
	FWBUS_HB_TX_OVERFLOW = 1u << 3,
};

/* EMCY error codes and error register bits. */
enum fwbus_emcy_code {
	FWBUS_EMCY_RESET = 0x0000,
	FWBUS_EMCY_CAN_OVERRUN = 0x8110,
	FWBUS_EMCY_ERROR_PASSIVE = 0x8120,
	FWBUS_EMCY_BUS_OFF_RECOVERED = 0x8140,
	FWBUS_EMCY_LINK_LOST = 0xff10,
};
#define FWBUS_ERREG_GENERIC 0x01u
#define FWBUS_ERREG_COMM 0x10u
#define FWBUS_ERREG_MANUFACTURER 0x80u
#define FWBUS_EMCY_NO_CHANNEL 0xffu

/* ---- the messages ----------------------------------------------------------------------- */

struct fwbus_scan {
	uint32_t counter;
	uint32_t period_us;
};

struct fwbus_chan {
	uint16_t counter; /* low 16 bits of the scan counter */
	uint8_t channel;
	uint8_t status; /* FWBUS_ST_* */
	uint8_t unit;	/* FWBUS_UNIT_* */
	uint8_t last;	/* 1: the last channel of its scan */
	int32_t value;	/* counts; FWBUS_NO_VALUE when status != 0 */
};

struct fwbus_heartbeat {
	uint8_t state; /* FWBUS_STATE_* */
	uint8_t version;
	uint8_t nch;
	uint8_t flags; /* FWBUS_HB_* */
	uint8_t tec, rec;
	uint16_t dropped;
};

struct fwbus_emcy {
	uint16_t code;
	uint8_t reg;
	uint8_t channel;
	uint32_t counter;
};

struct fwbus_nmt {
	uint8_t cmd;
	uint8_t node; /* 0: all */
};

enum fwbus_type {
	FWBUS_NMT,
	FWBUS_EMCY,
	FWBUS_SCAN,
	FWBUS_CHAN,
	FWBUS_BOOTUP,
	FWBUS_HEARTBEAT,
	FWBUS_GUARD,
};

struct fwbus_msg {
	enum fwbus_type type;
	uint8_t node; /* the sender (bridge frames) or the node addressed (NMT, GUARD; 0 = all) */
	union {
		struct fwbus_scan scan;
		struct fwbus_chan chan;
		struct fwbus_heartbeat hb;
		struct fwbus_emcy emcy;
		struct fwbus_nmt nmt;
	} u;
};

/* What the codec returns: FWBUS_OK or one of the reasons a frame was refused. */
enum fwbus_result {
	FWBUS_OK = 0,
	FWBUS_E_FOREIGN = -1, /* not a frame of this protocol (unknown id, extended, error frame) */
	FWBUS_E_NODE = -2,    /* a frame of this protocol from or to another node */
	FWBUS_E_LEN = -3,     /* a frame of this protocol with the wrong length */
	FWBUS_E_FIELD = -4,   /* a field outside what the protocol allows */
};

const char *fwbus_result_name(enum fwbus_result r);

/* ---- encoding (the bridge; the host for NMT and GUARD) -------------------------------------
 * Each writes one frame and returns FWBUS_OK, or FWBUS_E_FIELD for a node id outside 1..127,
 * a status or unit outside its bits, a period of 0, or (CHAN) a value of FWBUS_NO_VALUE with no
 * status bit. A CHAN with a status bit gets FWBUS_NO_VALUE as its value whatever was given. */
int fwbus_encode_scan(struct fwbus_frame *f, uint8_t node, const struct fwbus_scan *s);
int fwbus_encode_chan(struct fwbus_frame *f, uint8_t node, const struct fwbus_chan *c);
int fwbus_encode_bootup(struct fwbus_frame *f, uint8_t node);
int fwbus_encode_heartbeat(struct fwbus_frame *f, uint8_t node, const struct fwbus_heartbeat *h);
int fwbus_encode_emcy(struct fwbus_frame *f, uint8_t node, const struct fwbus_emcy *e);
/* node 0 addresses all nodes. */
int fwbus_encode_nmt(struct fwbus_frame *f, uint8_t cmd, uint8_t node);
int fwbus_encode_guard(struct fwbus_frame *f, uint8_t node);

/* ---- decoding ----------------------------------------------------------------------------
 * Decodes f as a frame of this protocol for node (1..127; 0 accepts any node, and m->node says
 * which). Returns FWBUS_OK with *m filled in, or why not: FWBUS_E_FOREIGN, FWBUS_E_NODE (m->node
 * is the other node), FWBUS_E_LEN, FWBUS_E_FIELD (a CHAN with a reserved unit; m is filled in so
 * that the caller can name the channel). Never reads beyond f->len or 8. */
int fwbus_decode(const struct fwbus_frame *f, uint8_t node, struct fwbus_msg *m);

/* The unit a channel of a kind travels in (0 strain, 1 temperature) and its counts per unit. */
static inline int32_t fwbus_unit_scale(uint8_t unit)
{
	return unit == FWBUS_UNIT_TEMP ? FWBUS_TEMP_PER_C : FWBUS_STRAIN_PER_UE;
}

#endif
