/*
 * slcan/protocol.h - the byte level of slcan (the Lawicel CAN232/CANUSB ASCII protocol spoken by
 * serial and USB CAN adapters, Linux's slcan line discipline and python-can's slcan interface):
 * splitting a byte stream into lines, parsing a line, formatting a frame or a command. No device
 * logic and no allocation; used by the slcan driver (api.c) and by the host build of the bridge,
 * which plays the adapter's part on a pseudo-terminal.
 */
#ifndef TC_SLCAN_PROTOCOL_H
#define TC_SLCAN_PROTOCOL_H

#include "../../core/core.h"

/* The longest line a classic-CAN adapter sends: "T" 8 id, 1 dlc, 16 data, 4 timestamp. */
#define SLCAN_LINE_MAX 64

enum slcan_kind {
	SLCAN_FRAME,   /* t, T, r, R: a CAN frame (received from the bus, or to transmit) */
	SLCAN_OK,      /* an empty line: a command's positive reply (CR) */
	SLCAN_TX_OK,   /* z or Z: the reply to a transmitted frame */
	SLCAN_ERROR,   /* BEL (0x07): a command's negative reply */
	SLCAN_COMMAND, /* O, L, C, S0-S8, sXXYY, Z0/Z1, V, N, F, ...: a command (from a host) */
	SLCAN_REPLY,   /* Vhhss, Nxxxx, Fxx: the reply to a query */
	SLCAN_FD,      /* d, D, b, B: a CAN FD frame (skipped: the bridge speaks classic CAN) */
	SLCAN_BAD,     /* none of these */
};

struct slcan_msg {
	enum slcan_kind kind;
	struct tc_frame f;   /* SLCAN_FRAME (f.t is left 0) */
	int has_ts;	     /* the frame carried the adapter's 4-digit millisecond stamp */
	unsigned ts_ms;	     /* 0..59999 */
	char cmd;	     /* SLCAN_COMMAND, SLCAN_REPLY: the letter */
	int arg;	     /* S0-S8, Z0/Z1: the digit; -1 when none */
	const char *why;     /* SLCAN_BAD: what was wrong */
};

/*
 * Parses one line without its terminator (CR, or BEL for SLCAN_ERROR; pass is_bel). Hex digits
 * may be upper or lower case. The length tells a frame with a timestamp from one without, so
 * adapters with `Z1` and without both parse. Examples:
 *
 *   ""                        -> SLCAN_OK (the reply CR)
 *   "t123811223344AABBCCDD"   -> frame 0x123, 8 bytes 11 22 33 44 AA BB CC DD
 *   "t1230"                   -> frame 0x123, no data
 *   "t7010"                   -> frame 0x701, no data
 *   "t18180000000000000000EA5F" -> frame 0x181, 8 zero bytes, timestamp 59999 ms
 *   "T1234567820102"          -> extended frame 0x12345678, 2 bytes 01 02
 *   "r7011"                   -> remote request 0x701, dlc 1
 *   "R123456780"              -> extended remote request 0x12345678, dlc 0
 *   "z", "Z"                  -> SLCAN_TX_OK
 *   "O", "L", "C", "S8", "Z1", "V", "N", "F" -> SLCAN_COMMAND (arg 8 for S8, 1 for Z1)
 *   "V1013", "NA123", "F00"   -> SLCAN_REPLY
 *   "d1230"                   -> SLCAN_FD
 *   "t12", "t1239", "t123211", "tX230", "T2000000010" -> SLCAN_BAD (truncated, dlc > 8, odd
 *                               data, bad hex, extended id above 29 bits)
 * Returns 0 for everything but SLCAN_BAD, -EINVAL (with m->why) for that.
 */
int slcan_parse_line(const char *line, size_t len, int is_bel, struct slcan_msg *m);

/* Formats f as an slcan frame line with its CR ("t1230\r"); with ts >= 0 appends the 4-digit
 * millisecond timestamp ts % 60000. Returns the length, or -EINVAL for an error frame or a
 * length above 8 (nothing is written). buf needs SLCAN_LINE_MAX bytes. */
int slcan_format_frame(char *buf, size_t n, const struct tc_frame *f, long ts);

/* The S command's digit for a CAN bit rate (10 k .. 1 M, and 83.3 k), or -EINVAL. */
int slcan_bitrate_code(long bitrate);

/*
 * Splits a byte stream into lines. Terminators are CR, LF and BEL (BEL is also the negative
 * reply, so it is reported). A line longer than SLCAN_LINE_MAX is garbage: the splitter drops
 * it up to the next terminator and reports it once as an overlong line, so that it
 * resynchronises after noise on the line.
 */
struct slcan_splitter {
	char line[SLCAN_LINE_MAX + 1];
	size_t len;
	int overflow; /* dropping an overlong line */
	int handed;   /* line was handed out; cleared on the next call */
};

enum slcan_split {
	SLCAN_SPLIT_NONE,     /* all input consumed, no complete line */
	SLCAN_SPLIT_LINE,     /* a line (possibly empty) ended by CR or LF */
	SLCAN_SPLIT_BEL,      /* a line ended by BEL */
	SLCAN_SPLIT_OVERLONG, /* an overlong line was dropped */
};

/* Consumes bytes from buf[*pos..n) up to and including the next terminator. On a LINE or BEL
 * result the line is in s->line (NUL-terminated, s->len bytes) until the next call. A CR LF
 * pair gives one line and an empty one; callers treat empty lines as the OK reply. */
enum slcan_split slcan_split(struct slcan_splitter *s, const char *buf, size_t n, size_t *pos);

#endif
