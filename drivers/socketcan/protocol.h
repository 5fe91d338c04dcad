/*
 * socketcan/protocol.h - the byte level of a Linux raw CAN socket: opening and binding it with
 * the bridge's receive filters, error frames, kernel receive timestamps and the kernel's count
 * of dropped frames; reading one frame with its ancillary data; writing one. Used by the
 * socketcan driver (api.c) and by the host build of the bridge (--can IFACE).
 */
#ifndef TC_SOCKETCAN_PROTOCOL_H
#define TC_SOCKETCAN_PROTOCOL_H

#include "../../core/core.h"

/* Opens a raw CAN socket on iface, non-blocking. With filter_node 1..127 only the bridge's
 * frames of that node (and error frames) pass the kernel's filter; with 0 everything does.
 * Asks for receive timestamps and the drop counter. -EAFNOSUPPORT (with a message saying that
 * the kernel has no SocketCAN) where AF_CAN is missing; -ENODEV for an unknown interface. */
int socketcan_open(const char *iface, int filter_node, int *fd);

struct socketcan_rx {
	struct tc_frame f;   /* f.t left 0 */
	int has_ts;
	double ts_wall;	     /* kernel receive time, CLOCK_REALTIME seconds */
	int has_drops;
	uint32_t drops;	     /* the socket's cumulative count of frames the kernel dropped */
};

/* Reads one frame: 1 with *out filled, 0 when none is waiting, negative errno on failure. */
int socketcan_read(int fd, struct socketcan_rx *out);
/* Writes one classic frame: 0, -EAGAIN (queue full), or negative errno. */
int socketcan_write(int fd, const struct tc_frame *f);

#endif
