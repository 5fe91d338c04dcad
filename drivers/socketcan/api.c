/*
 * socketcan/api.c - the bridge read through a Linux CAN interface (can0, vcan0, a USB adapter
 * with a kernel driver). A raw socket filtered to the bridge's ids (or everything, to count the
 * other nodes), kernel receive timestamps for the frames' receive times, the kernel's dropped
 * frames (SO_RXQ_OVFL) counted and reported, error frames (bus-off, error passive, ...) through
 * the shared frame path as events. The interface's bit rate is the system's business
 * (`ip link set can0 type can bitrate 1000000`).
 *
 * rig.socketcan = { iface = "can0"; filter = true; nmt_start = true; };
 */
#include "protocol.h"
#include "../can/can_rx.h"

#include <stdlib.h>
#include <string.h>
#include <sys/time.h>
#include <unistd.h>

struct socketcan_dev {
	struct can_src cs;
	char iface[32];
	int filter, nmt_start;
	int fd;
	struct tc_loop *loop;
	int have_drops;
	uint32_t drops; /* the kernel's cumulative count at the last frame */
};

static int load_config(struct socketcan_dev *d, const struct tc_config *cfg, const char *arg)
{
	static const char *const known[] = {"iface", "filter", "nmt_start", NULL};
	struct tc_cfg_ctx cx = {.label = cfg->path};
	const config_setting_t *g = cfg->tree ? config_lookup(cfg->tree, "rig.socketcan") : NULL;
	char where[512];
	int rc;

	d->filter = 1;
	d->nmt_start = 1;
	tc_strlcpy(d->iface, arg ? arg : "can0", sizeof(d->iface));
	if (!g)
		return 0;
	if (!config_setting_is_group(g))
		return tc_err(-EINVAL, "%s: expected a group { iface = ...; }",
			      tc_cfg_where(&cx, g, where, sizeof(where)));
	if ((rc = tc_cfg_only(&cx, g, known)) < 0 ||
	    (rc = tc_cfg_string(&cx, g, "iface", 0, d->iface, d->iface, sizeof(d->iface))) < 0 ||
	    (rc = can_cfg_bool(&cx, g, "filter", 1, &d->filter)) < 0 ||
	    (rc = can_cfg_bool(&cx, g, "nmt_start", 1, &d->nmt_start)) < 0)
		return rc;
	if (arg)
		tc_strlcpy(d->iface, arg, sizeof(d->iface));
	if (strlen(d->iface) >= 16) /* IFNAMSIZ */
		return tc_err(-EINVAL, "%s: iface: \"%s\" is longer than an interface name can be",
			      tc_cfg_where(&cx, g, where, sizeof(where)), d->iface);
	return 0;
}

/* The session time of a kernel timestamp: now, less how long ago the kernel received it. */
static double receive_time(const struct socketcan_dev *d, const struct socketcan_rx *rx)
{
	struct tc_clock *c = d->cs.src->clock;
	double now = tc_clock_now(c);
	struct timeval tv;

	if (!rx->has_ts || c->mode == TC_CLOCK_MAX)
		return now;
	gettimeofday(&tv, NULL);
	double ago = (double)tv.tv_sec + tv.tv_usec * 1e-6 - rx->ts_wall;
	if (ago < 0 || ago > 10)
		return now;
	return now - ago * c->speed;
}

static int process(void *ctx)
{
	struct socketcan_dev *d = ctx;
	struct socketcan_rx rx;

	for (;;) {
		int rc;

		if (can_src_deliver(&d->cs))
			return can_src_again(&d->cs); /* the socket may hold more */
		rc = socketcan_read(d->fd, &rx);
		if (rc == 0)
			return 0;
		if (rc < 0) {
			char why[TC_EV_TEXT_LEN];
			snprintf(why, sizeof(why), "socketcan: %s: %s; the source ends", d->iface,
				 strerror(-rc));
			tc_loop_remove_fd(d->loop, d->fd);
			can_src_end(&d->cs, why);
			return 0;
		}
		if (rx.has_drops) {
			if (d->have_drops && rx.drops != d->drops)
				can_src_device_drops(&d->cs, (uint32_t)(rx.drops - d->drops),
						     "socketcan: %s: the kernel dropped %u frames (the "
						     "socket's receive queue was full)",
						     d->iface, (unsigned)(rx.drops - d->drops));
			else if (!d->have_drops && rx.drops)
				can_src_device_drops(&d->cs, rx.drops,
						     "socketcan: %s: the kernel had dropped %u frames "
						     "before the first one read",
						     d->iface, (unsigned)rx.drops);
			d->drops = rx.drops;
			d->have_drops = 1;
		}
		rx.f.t = receive_time(d, &rx);
		can_src_frame(&d->cs, &rx.f);
	}
}

static int on_readable(struct tc_loop *l, void *ctx, int fd, short revents)
{
	(void)l;
	(void)fd;
	(void)revents;
	return process(ctx);
}

static void socketcan_close(struct tc_source *src)
{
	struct socketcan_dev *d = src->priv;

	if (!d)
		return;
	if (d->fd >= 0)
		close(d->fd);
	free(d);
	src->priv = NULL;
}

static int socketcan_open_src(struct tc_source *src, const struct tc_config *cfg)
{
	struct socketcan_dev *d = calloc(1, sizeof(*d));
	int rc;

	if (!d)
		return tc_err(-ENOMEM, "socketcan: out of memory");
	d->fd = -1;
	src->priv = d;
	if ((rc = load_config(d, cfg, src->arg)) < 0 || (rc = can_src_init(&d->cs, src, cfg)) < 0 ||
	    (rc = socketcan_open(d->iface, d->filter ? d->cs.bridge.node_id : 0, &d->fd)) < 0) {
		socketcan_close(src);
		return rc;
	}
	return 0;
}

static int socketcan_start(struct tc_source *src, struct tc_loop *loop)
{
	struct socketcan_dev *d = src->priv;
	struct fwbus_frame bf;
	struct tc_frame f;
	int rc;

	d->loop = loop;
	can_src_start(&d->cs, loop, process, d);
	rc = tc_loop_add_fd(loop, d->fd, POLLIN, on_readable, d);
	if (rc < 0)
		return rc;
	if (d->nmt_start &&
	    fwbus_encode_nmt(&bf, FWBUS_NMT_START, (uint8_t)d->cs.bridge.node_id) == FWBUS_OK) {
		f = (struct tc_frame){.id = bf.id, .len = bf.len};
		memcpy(f.data, bf.data, sizeof(f.data));
		if ((rc = socketcan_write(d->fd, &f)) < 0)
			tc_warn("socketcan: %s: cannot send NMT start: %s", d->iface, strerror(-rc));
	}
	if (fwbus_encode_guard(&bf, (uint8_t)d->cs.bridge.node_id) == FWBUS_OK) {
		f = (struct tc_frame){.id = bf.id, .len = bf.len};
		if ((rc = socketcan_write(d->fd, &f)) < 0)
			tc_warn("socketcan: %s: cannot send the node guarding request: %s",
				d->iface, strerror(-rc));
	}
	return 0;
}

const struct tc_source_ops tc_source_socketcan = {
	.name = "socketcan",
	.description = "the bridge through a Linux CAN interface (SocketCAN raw socket)",
	.open = socketcan_open_src,
	.start = socketcan_start,
	.close = socketcan_close,
};
