/*
 * socketcan/protocol.c - raw CAN sockets (protocol.h): socket, filters, timestamps, drop counts,
 * one frame in or out. struct can_frame's id flags are the same bits as struct tc_frame's.
 */
#include "protocol.h"
#include "../../firmware-io/fw_bus.h"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

_Static_assert(CAN_EFF_FLAG == TC_FRAME_EFF && CAN_RTR_FLAG == TC_FRAME_RTR &&
		       CAN_ERR_FLAG == TC_FRAME_ERR && CAN_EFF_MASK == TC_FRAME_ID_MASK,
	       "struct tc_frame's id flags are SocketCAN's");

#ifndef SO_RXQ_OVFL
#define SO_RXQ_OVFL 40
#endif

int socketcan_open(const char *iface, int filter_node, int *out)
{
	static const uint32_t fns[] = {FWBUS_FN_EMCY, FWBUS_FN_SCAN, FWBUS_FN_CHAN,
				       FWBUS_FN_HEARTBEAT};
	struct can_filter flt[TC_ARRAY_SIZE(fns)];
	struct sockaddr_can addr;
	can_err_mask_t errmask = CAN_ERR_MASK;
	unsigned idx;
	int fd, one = 1, e;

	fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
	if (fd < 0) {
		e = errno;
		if (e == EAFNOSUPPORT || e == EPROTONOSUPPORT)
			return tc_err(-EAFNOSUPPORT,
				      "socketcan: this kernel has no SocketCAN (AF_CAN): %s; load "
				      "the can and can_raw modules, or use source = \"slcan\"",
				      strerror(e));
		return tc_err(-e, "socketcan: cannot open a CAN socket: %s", strerror(e));
	}
	idx = if_nametoindex(iface);
	if (!idx) {
		close(fd);
		return tc_err(-ENODEV, "socketcan: no CAN interface \"%s\" (see `ip link`)", iface);
	}
	if (filter_node >= FWBUS_NODE_MIN && filter_node <= FWBUS_NODE_MAX) {
		for (size_t i = 0; i < TC_ARRAY_SIZE(fns); i++) {
			flt[i].can_id = fns[i] + (uint32_t)filter_node;
			flt[i].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
		}
		if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, flt, sizeof(flt)) < 0)
			goto fail;
	}
	if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &errmask, sizeof(errmask)) < 0 ||
	    setsockopt(fd, SOL_SOCKET, SO_TIMESTAMP, &one, sizeof(one)) < 0 ||
	    setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof(one)) < 0)
		goto fail;
	memset(&addr, 0, sizeof(addr));
	addr.can_family = AF_CAN;
	addr.can_ifindex = (int)idx;
	if (bind(fd, (struct sockaddr *)&addr, sizeof(addr)) < 0)
		goto fail;
	*out = fd;
	return 0;
fail:
	e = errno;
	close(fd);
	return tc_err(-e, "socketcan: %s: %s", iface, strerror(e));
}

int socketcan_read(int fd, struct socketcan_rx *out)
{
	struct can_frame cf;
	struct iovec iov = {.iov_base = &cf, .iov_len = sizeof(cf)};
	char ctrl[CMSG_SPACE(sizeof(struct timeval)) + CMSG_SPACE(sizeof(uint32_t))];
	struct msghdr msg = {.msg_iov = &iov,
			     .msg_iovlen = 1,
			     .msg_control = ctrl,
			     .msg_controllen = sizeof(ctrl)};
	ssize_t n = recvmsg(fd, &msg, MSG_DONTWAIT);

	if (n < 0)
		return errno == EAGAIN || errno == EINTR ? 0 : -errno;
	memset(out, 0, sizeof(*out));
	if ((size_t)n < sizeof(cf))
		return -EIO; /* a CAN FD or truncated frame: this socket is classic-only */
	out->f.id = cf.can_id;
	out->f.len = cf.can_dlc > 8 ? 8 : cf.can_dlc;
	memcpy(out->f.data, cf.data, out->f.len);
	for (struct cmsghdr *c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c)) {
		if (c->cmsg_level != SOL_SOCKET)
			continue;
		if (c->cmsg_type == SO_TIMESTAMP) {
			struct timeval tv;
			memcpy(&tv, CMSG_DATA(c), sizeof(tv));
			out->has_ts = 1;
			out->ts_wall = (double)tv.tv_sec + tv.tv_usec * 1e-6;
		} else if (c->cmsg_type == SO_RXQ_OVFL) {
			memcpy(&out->drops, CMSG_DATA(c), sizeof(out->drops));
			out->has_drops = 1;
		}
	}
	return 1;
}

int socketcan_write(int fd, const struct tc_frame *f)
{
	struct can_frame cf;
	ssize_t n;

	if (f->len > 8 || (f->id & TC_FRAME_ERR))
		return -EINVAL;
	memset(&cf, 0, sizeof(cf));
	cf.can_id = f->id;
	cf.can_dlc = f->len;
	memcpy(cf.data, f->data, f->len);
	n = write(fd, &cf, sizeof(cf));
	if (n == (ssize_t)sizeof(cf))
		return 0;
	if (n < 0 && (errno == EAGAIN || errno == ENOBUFS))
		return -EAGAIN;
	return n < 0 ? -errno : -EIO;
}
