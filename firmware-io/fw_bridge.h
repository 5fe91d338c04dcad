/*
 * fw_bridge.h - the bridge's firmware loop: it reads scans from the DM-YB1820 and puts them on
 * the CAN bus in the protocol of PROTOCOL.md, answers NMT and node guarding, sends heartbeats
 * and emergencies. Written as it runs on the board: everything lives in one struct fw_bridge that
 * the caller places (statically on the board), no heap at all, bounded queues, and the hardware
 * behind a hardware-abstraction layer (struct fw_hal): a clock, a CAN controller and the link to
 * the DM-YB1820. The board's main() is
 *
 *	static struct fw_bridge bridge;
 *	fw_bridge_init(&bridge, &cfg, &board_hal);
 *	for (;;) {
 *		uint64_t next = fw_bridge_step(&bridge);
 *		board_hal.sys->wait(board_hal.sys_ctx, next, fw_bridge_tx_pending(&bridge) > 0);
 *	}
 *
 * and the host build (fw_host.h, `tcrig bridge`) runs the same loop over a host HAL.
 */
#ifndef FW_BRIDGE_H
#define FW_BRIDGE_H

#include "fw_bus.h"

#define FW_MAX_CH 32
#define FW_TXQ_LEN 80	  /* transmit queue, frames: two scans of 32 channels and spare */
#define FW_TXQ_RESERVE 4  /* slots only heartbeats, boot-up and EMCY may use */
#define FW_RX_PER_STEP 16 /* received frames handled per step, so that a flood cannot starve */
#define FW_LINK_TIMEOUT_PERIODS 3

/* What the HAL's calls return. */
enum fw_result {
	FW_OK = 0,
	FW_BUSY = -11, /* no room now (a full transmit mailbox or buffer): try again later */
	FW_EIO = -5,   /* the device failed */
};

/* One reading of the DM-YB1820, in bus counts (0.01 µε, 0.001 °C), with FWBUS_ST_* status. */
struct fw_reading {
	int32_t value;
	uint8_t status;
};

/* One scan, in the order of the bridge's channel table. */
struct fw_scan {
	uint8_t n;
	struct fw_reading r[FW_MAX_CH];
};

struct fw_can_status {
	uint8_t tec, rec;	     /* the controller's error counters */
	uint8_t error_passive;	     /* 1 while error passive */
	uint32_t bus_off_recoveries; /* times the controller came back from bus-off */
};

/* The clock and idling. */
struct fw_sys_ops {
	uint64_t (*now_us)(void *ctx);
	/* Sleeps until deadline_us or until the CAN controller or the link has something (on the
	 * board: WFI until an interrupt). tx_waiting: frames are queued that the controller would
	 * not take (wake when it has room). */
	void (*wait)(void *ctx, uint64_t deadline_us, int tx_waiting);
};

/* The CAN controller. */
struct fw_can_ops {
	int (*ready)(void *ctx); /* 1 once the controller is on the bus */
	/* FW_OK (taken), FW_BUSY (no free mailbox), FW_EIO (lost). */
	int (*send)(void *ctx, const struct fwbus_frame *f);
	/* 1 with a received frame in *f, 0 when there is none. */
	int (*recv)(void *ctx, struct fwbus_frame *f);
	void (*status)(void *ctx, struct fw_can_status *st);
};

/* The link to the DM-YB1820. */
struct fw_link_ops {
	int (*start)(void *ctx); /* start scanning: FW_OK or FW_EIO */
	/* 1 with the next scan in *out, 0 when none is ready, FW_EIO when the link failed. */
	int (*poll)(void *ctx, struct fw_scan *out);
};

struct fw_hal {
	const struct fw_sys_ops *sys;
	void *sys_ctx;
	const struct fw_can_ops *can;
	void *can_ctx;
	const struct fw_link_ops *link;
	void *link_ctx;
};

struct fw_bridge_cfg {
	uint8_t node;	       /* 1..127 */
	uint16_t heartbeat_ms; /* 0: none */
	uint8_t autostart;     /* operational after boot without waiting for NMT start */
	uint32_t period_us;    /* the DM-YB1820's scan period */
	uint8_t nch;
	uint8_t channel[FW_MAX_CH]; /* channel number on the bus of each table entry */
	uint8_t unit[FW_MAX_CH];    /* FWBUS_UNIT_* */
};

struct fw_bridge_stats {
	uint32_t scans;	       /* scans read from the DM-YB1820 */
	uint32_t scans_sent;   /* scans queued whole for the bus */
	uint32_t frames_sent;  /* frames the controller took */
	uint32_t frames_dropped; /* frames lost: queue full or send failure */
	uint32_t frames_received, nmt, guards, ignored;
	uint32_t emcy, resets, link_errors;
};

struct fw_bridge {
	struct fw_bridge_cfg cfg;
	struct fw_hal hal;
	uint8_t state;	  /* FWBUS_STATE_*; BOOT until the boot-up message is queued */
	uint32_t counter; /* the next scan's counter */
	uint64_t next_hb_us, last_scan_us;
	uint8_t link_started, link_down, error_passive, guard_pending, reset_pending;
	uint8_t hb_latched; /* heartbeat flags kept until the next heartbeat */
	uint8_t overflowing; /* in an overflow episode (one EMCY per episode) */
	uint32_t bus_off_seen;
	uint16_t dropped; /* frames dropped, as the heartbeat reports it (wraps) */
	struct fw_can_status can_st;
	struct fw_bridge_stats stats;
	struct fwbus_frame txq[FW_TXQ_LEN];
	uint16_t tx_head, tx_len;
	struct fw_scan scan; /* scratch for the link */
};

/* Checks cfg (node id, channel count, units, period) and prepares b; FW_OK or FW_EIO. */
int fw_bridge_init(struct fw_bridge *b, const struct fw_bridge_cfg *cfg, const struct fw_hal *hal);
/* One pass of the loop: received frames, boot, the link's scans, the controller's state,
 * heartbeats, the transmit queue. Returns the time (HAL µs) it must run again at the latest. */
uint64_t fw_bridge_step(struct fw_bridge *b);
/* Frames queued but not yet taken by the controller. */
unsigned fw_bridge_tx_pending(const struct fw_bridge *b);

#endif
