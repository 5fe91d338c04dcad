/*
 * candump.h - can-utils' log format (`candump -l`, canplayer, log2long, log2asc), read and
 * written: one line per frame, `(seconds.fraction) interface frame`, plus the DROPCOUNT lines
 * candump writes when the kernel dropped frames. The reader is also a gauge source, "candump",
 * that feeds a log's frames through the bridge decoder at their recorded pace (or as fast as it
 * goes with --speed max), which is what `tcrig replay BUS.log` runs.
 *
 * Lines, as can-utils writes them (compact frame notation of lib.h):
 *
 *   (1436509052.249713) can0 181#302A000040420F00   standard id 0x181, 8 bytes
 *   (1436509052.249713) can0 12345678#DEADBEEF      extended id (8 hex digits), 4 bytes
 *   (1436509052.249713) can0 701#R                  remote request, length 0
 *   (1436509052.249713) can0 123#R5                 remote request, length 5
 *   (1436509052.249713) can0 123#                   no data
 *   (1436509052.249713) can0 123#11.22.33           data with '.' separators (lib.h accepts them)
 *   (1436509052.249713) can0 20000040#0000000000000000   error frame (CAN_ERR_FLAG, bus-off)
 *   (1436509052.249713) can0 123##1112233           CAN FD: skipped and counted
 *   (1436509052.249713123) vcan0 123#00             nanoseconds (9 digits): accepted
 *   (1436509052.249713) can0 123#11 R               a trailing direction flag (candump -x)
 *   DROPCOUNT: dropped 3 CAN frames on 'can0' socket (total drops 7)
 *   # anything else that does not start with '(': ignored and counted
 *
 * Refused (CANDUMP_BAD, with a reason): a fraction of other than 6 or 9 digits, a missing ')'
 * or interface, an id of other than 3 or 8 hex digits, a standard id above 7FF, an extended id
 * with bit 30 or 31 set, an odd number of data digits, more than 8 bytes, bad hex, trailing
 * garbage.
 */
#ifndef TC_REPLAY_CANDUMP_H
#define TC_REPLAY_CANDUMP_H

#include "../core/core.h"

enum candump_kind {
	CANDUMP_FRAME,	   /* a classic CAN frame (or an error frame) */
	CANDUMP_DROPCOUNT, /* candump's report of frames the kernel dropped */
	CANDUMP_FD,	   /* a CAN FD (or XL) frame: skipped */
	CANDUMP_IGNORED,   /* a line that does not start with '(' (comments, blank lines) */
	CANDUMP_BAD,	   /* a line that starts with '(' but is not a frame */
};

struct candump_line {
	enum candump_kind kind;
	int64_t sec;  /* timestamp (FRAME, FD) */
	int32_t nsec; /* its fraction in nanoseconds */
	int frac_digits; /* 6 or 9 */
	char iface[17];
	struct tc_frame f; /* FRAME (f.t left 0) */
	uint32_t dropped, total_drops; /* DROPCOUNT */
	const char *why;	       /* BAD: what was wrong */
};

/* Parses one line (without or with its '\n' / "\r\n"). Returns 0, or -EINVAL for CANDUMP_BAD
 * (with out->why). Never reads beyond len. */
int candump_parse_line(const char *s, size_t len, struct candump_line *out);

/* Writes f as candump -l does: "(%010lld.%06d) iface ID#DATA\n". Returns the length or
 * -EINVAL (a length above 8). buf needs CANDUMP_LINE_MAX bytes. */
#define CANDUMP_LINE_MAX 96
int candump_format_line(char *buf, size_t n, int64_t sec, int32_t usec, const char *iface,
			const struct tc_frame *f);

/* The counts a log's reading ends with. */
struct candump_counts {
	uint64_t lines, frames, fd_skipped, ignored, bad, dropcount_lines, dropped;
};

#endif
