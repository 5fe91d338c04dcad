/*
 * can/can_rx.h - the host's side of the bridge protocol (firmware-io/PROTOCOL.md), shared by every
 * source that reads the bus: the slcan and SocketCAN drivers and the candump log reader. Frames go
 * in one at a time (can_rx_push); whole scans come out (can_rx_pop), each channel with its value or
 * NaN and its status for that scan; what was lost, late, bad, foreign or reset is counted and
 * reported as events. This is the one frame path: a frame read from a tty, a socket or a log is
 * decoded by exactly this code.
 *
 * Below it, can_src_*: the plumbing those sources share (one scan handed on per turn of the event
 * loop, the session clock moved forward from the scans' times in TC_CLOCK_MAX mode, raw frames to
 * the sink) and the rig.bridge group of the configuration.
 */
#ifndef TC_CAN_RX_H
#define TC_CAN_RX_H

#include "../drivers.h"
#include "../../firmware-io/fw_bus.h"

/* rig.bridge: the bridge as the host and the bridge firmware's host build both see it. */
struct can_bridge_cfg {
	int node_id;	      /* 1..127 */
	int heartbeat_ms;     /* the bridge's heartbeat period (0: none) */
	int autostart;	      /* the bridge goes operational without an NMT start */
	double fill_max_s;    /* gaps up to this long are recorded as rows of missing values */
};

/* Reads and checks rig.bridge (absent: the defaults); file:line messages. */
int can_bridge_cfg_load(const struct tc_config *cfg, struct can_bridge_cfg *out);
/* A boolean setting of a driver's group (true/false); absent: def. */
int can_cfg_bool(const struct tc_cfg_ctx *cx, const config_setting_t *grp, const char *key,
		 int def, int *out);

/* How the configured channels appear on the bus. */
struct can_rx_map {
	uint8_t node;
	int nch;				/* configured channels */
	int wire[TC_MAX_CH];			/* bus channel number of each (0..255) */
	enum tc_ch_kind kind[TC_MAX_CH];
	char name[TC_MAX_CH][TC_EV_CHANNEL_LEN];
	double period_s;   /* the configured scan period, until the bridge says otherwise */
	double fill_max_s; /* longest gap recorded as rows of missing values */
};

/* Builds the map from the configuration; refuses channel ids the bus cannot carry (> 255). */
int can_rx_map_from_config(struct can_rx_map *map, const struct tc_config *cfg,
			   const struct can_bridge_cfg *bridge);

/* What the decoder has seen, in more detail than struct tc_source_stats. */
struct can_rx_stats {
	uint64_t frames; /* pushed */
	uint64_t ok;	 /* used: decoded and placed */
	/* used, but the value is recorded as a decode error: a reserved unit, a unit that is not
	 * the channel's kind, no value and no status */
	uint64_t decode_errors;
	/* rejected (can_rx_push < 0): each such frame counts in exactly one of these */
	uint64_t bad_len, bad_field; /* the bridge's ids with a wrong length or field */
	uint64_t duplicates, late;   /* a second copy; a frame of a scan already closed */
	uint64_t foreign;	     /* ids this protocol does not use, extended frames */
	uint64_t other_node;	     /* this protocol's ids of another node */
	uint64_t error_frames;	     /* CAN error frames (reported, not data) */
	uint64_t unknown_channel;    /* CHAN frames of a channel not configured */
	uint64_t before_sync;	     /* CHAN frames before the first SCAN (joined mid-scan) */
	/* neither */
	uint64_t host; /* NMT and node guarding: a master's traffic */
	uint64_t lost_scans, lost_frames, bridge_dropped, filled_scans;
	uint64_t resets;
	uint64_t scans, missing_values;
	uint64_t device_drops; /* frames a device said it lost (kernel queue, candump DROPCOUNT) */
};

/* Event classes, each rate-limited (a token bucket): losses and bad frames show the first at
 * once and then at most one a minute (with the count of those not shown); the bridge's own
 * reports (state, flags, emergencies, resets) up to 20 a minute. */
enum can_rx_evclass {
	CAN_EV_GAP,
	CAN_EV_MISSING,
	CAN_EV_BAD,
	CAN_EV_BADLINE, /* the device's own input: lines of a tty or a log that are not frames */
	CAN_EV_UNKNOWN,
	CAN_EV_ERRFRAME,
	CAN_EV_BRIDGE,
	CAN_EV_NCLASS
};

struct can_rx_limiter {
	double tokens, refilled; /* the bucket and when it was last refilled */
	double last_t;		 /* session time of the last event emitted (NaN: none yet) */
	uint64_t suppressed;	 /* occurrences since then not shown */
	char last_text[TC_EV_TEXT_LEN];
};

#define CAN_RX_QLEN 4
#define CAN_RX_SEEN_IDS 32

struct can_rx_item {
	int fill;		 /* 1: a run of missing scans [from, to) */
	uint32_t from, to, base; /* the counter at t_base */
	double t_base, period;	 /* their times: t_base + (counter - base) x period */
	struct tc_scan scan;	 /* fill == 0 */
};

struct can_rx {
	struct can_rx_map map;
	int16_t index_of[256]; /* bus channel number -> configured channel (-1: none) */
	struct tc_source_stats *stats; /* the source's counters, kept up to date */
	struct can_rx_stats st;
	void (*event)(void *user, const struct tc_event *ev);
	void *user;

	/* timing */
	int synced;		   /* a SCAN frame has anchored the counter */
	double period_s;	   /* the bridge's period */
	uint32_t anchor_c;	   /* counter at anchor_t */
	double anchor_t;
	double last_t;		   /* time of the last scan handed on (NaN: none) */
	uint32_t last_c;	   /* highest counter opened */
	int seen_scan;		   /* any scan since start (a boot-up after it is a reset) */
	double last_bridge_t;	   /* receive time of the bridge's last good frame (NaN: none) */
	int silent;		   /* the bridge has been reported silent */

	/* the scan being assembled */
	int open;
	uint32_t cur_c;
	struct tc_scan cur;
	uint8_t got[TC_MAX_CH];

	/* scans ready to hand on */
	struct can_rx_item q[CAN_RX_QLEN];
	int qhead, qlen;

	/* what the bridge last said */
	int hb_seen;
	struct fwbus_heartbeat hb;
	int nch_warned, version_warned, period_warned;

	/* ids already reported as unknown */
	uint32_t seen_ids[CAN_RX_SEEN_IDS];
	int nseen_ids;
	uint8_t unknown_ch_seen[256 / 8];

	struct can_rx_limiter lim[CAN_EV_NCLASS];
	double now; /* receive time of the frame being handled */
};

/* Why can_rx_push did not use a frame, besides fw_bus.h's FWBUS_E_* (all negative). */
enum can_rx_result {
	CAN_RX_E_DUPLICATE = -10, /* a second copy of a frame of the scan */
	CAN_RX_E_LATE = -11,	  /* a frame of a scan already closed */
	CAN_RX_E_CHANNEL = -12,	  /* a channel rig.conf does not configure */
	CAN_RX_E_UNSYNCED = -13,  /* a channel before the first SCAN frame */
	CAN_RX_E_ERRFRAME = -14,  /* a CAN error frame (reported as an event) */
};

/* The number of frames rejected so far (the sum of the rejection counters). */
uint64_t can_rx_rejected(const struct can_rx *rx);

/* Prepares rx (no allocation). stats may be NULL; event may be NULL. */
void can_rx_init(struct can_rx *rx, const struct can_rx_map *map, struct tc_source_stats *stats,
		 void (*event)(void *user, const struct tc_event *ev), void *user);
/*
 * Takes one frame (f->t: its receive time, session seconds). Returns 0 when it was used (a value
 * recorded as a decode error counts as used), or why it was not: FWBUS_E_* of fw_bus.h or
 * CAN_RX_E_*, each counted in one of the rejection counters. Must not be called while a scan is
 * ready (can_rx_ready): callers hand those on first.
 */
int can_rx_push(struct can_rx *rx, const struct tc_frame *f);
/* Scans ready to hand on (complete or closed by a later one). */
int can_rx_ready(const struct can_rx *rx);
/* The next ready scan into *out: 1, or 0 when none. */
int can_rx_pop(struct can_rx *rx, struct tc_scan *out);
/* The stream ended (end of a log, a closed bus) at time t: the scan being assembled is closed and
 * the suppressed event counts are reported. */
void can_rx_flush(struct can_rx *rx, double t);
/* A rate-limited event of class cls at the time of the last frame (the first at once, then at
 * most one a minute with a count), for the sources' own troubles (bad lines of a tty or a log). */
void can_rx_report(struct can_rx *rx, enum can_rx_evclass cls, enum tc_event_kind kind,
		   const char *fmt, ...) __attribute__((format(printf, 4, 5)));
/* The watchdog: at time now, reports once when the bridge has sent nothing good for silence_s
 * (since `since` if it never has), and (in can_rx_push) when it is heard again. */
void can_rx_watch(struct can_rx *rx, double now, double since, double silence_s);
/* One line of what the decoder saw, for a summary ("12000 frames, 3 lost, ..."). */
void can_rx_describe(const struct can_rx *rx, char *buf, size_t n);

/* ---- the plumbing shared by the bus sources ---------------------------------------------- */

/*
 * A bus source pulls frames from its device (a line of a tty, a datagram of a socket, a line of a
 * log) and pushes them through can_src_frame; can_src_deliver hands on at most one scan, moving
 * the clock forward to its time first in TC_CLOCK_MAX mode, so that the loop runs the timers due
 * (the chamber, the program) between scans exactly as with the simulated source. When a driver
 * still has input or scans after a delivery it calls can_src_again, which runs its continue
 * function from the loop at the current time.
 */
struct can_src {
	struct tc_source *src;
	struct tc_loop *loop;
	struct can_rx rx;
	struct can_bridge_cfg bridge;
	int (*cont)(void *ctx); /* the driver's "go on reading" */
	void *cont_ctx;
	int cont_timer;		/* -1: none pending */
	int ended;
	double started;		/* session time the source started */
};

/* Loads rig.bridge and the channel map and prepares cs for src. */
int can_src_init(struct can_src *cs, struct tc_source *src, const struct tc_config *cfg);
void can_src_start(struct can_src *cs, struct tc_loop *loop, int (*cont)(void *ctx), void *ctx);
/* A frame from the device: to the sink's raw frames and through the decoder. */
int can_src_frame(struct can_src *cs, const struct tc_frame *f);
/* Hands on one ready scan; 1 if it did. */
int can_src_deliver(struct can_src *cs);
/* Frames the device says it lost (SocketCAN's SO_RXQ_OVFL, candump's DROPCOUNT): counted as
 * lost and written as a dropout event with the text given. */
void can_src_device_drops(struct can_src *cs, uint64_t n, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));
/* Asks the loop to call the driver's continue function again at the current time. */
int can_src_again(struct can_src *cs);
/* The device is gone for good or the log ended: the last scan, the summary, the sink's end. */
void can_src_end(struct can_src *cs, const char *why);
/* An event of the source's own (a closed tty, a refused command). */
void can_src_event(struct can_src *cs, enum tc_event_kind kind, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));

#endif
