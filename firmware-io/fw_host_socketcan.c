/*
 * fw_host_socketcan.c - the host build's CAN controller on a SocketCAN interface (--can IFACE):
 * frames out with write, the host's NMT and guarding in with read, the error counters from the
 * kernel's error frames.
 */
#include "fw_host.h"
#include "../drivers/socketcan/protocol.h"

#include <stdlib.h>
#include <string.h>
#include <unistd.h>

struct sockcan {
	int fd;
	char name[32];
	struct fw_can_status st;
};

static int sc_ready(struct fw_host_can *c)
{
	(void)c;
	return 1;
}

static int sc_send(struct fw_host_can *c, const struct fwbus_frame *bf)
{
	struct sockcan *s = c->priv;
	struct tc_frame f = {.id = bf->id, .len = bf->len};
	int rc;

	memcpy(f.data, bf->data, sizeof(f.data));
	rc = socketcan_write(s->fd, &f);
	return rc == 0 ? FW_OK : rc == -EAGAIN ? FW_BUSY : FW_EIO;
}

static int sc_recv(struct fw_host_can *c, struct fwbus_frame *f)
{
	struct sockcan *s = c->priv;
	struct socketcan_rx rx;

	for (;;) {
		if (socketcan_read(s->fd, &rx) != 1)
			return 0;
		if (rx.f.id & TC_FRAME_ERR) {
			/* controller state: error passive (data[1] & 0x30), bus-off (class 0x40),
			 * restarted (0x100), counters in data[6], data[7] */
			if ((rx.f.id & 0x004) && rx.f.len > 1)
				s->st.error_passive = (rx.f.data[1] & 0x30) != 0;
			if (rx.f.id & 0x100)
				s->st.bus_off_recoveries++;
			if (rx.f.len == 8) {
				s->st.tec = rx.f.data[6];
				s->st.rec = rx.f.data[7];
			}
			continue;
		}
		f->id = rx.f.id;
		f->len = rx.f.len;
		memcpy(f->data, rx.f.data, sizeof(f->data));
		return 1;
	}
}

static void sc_status(struct fw_host_can *c, struct fw_can_status *st)
{
	struct sockcan *s = c->priv;

	*st = s->st;
}

static short sc_events(struct fw_host_can *c)
{
	(void)c;
	return POLLIN;
}

static void sc_io(struct fw_host_can *c, short revents)
{
	(void)c;
	(void)revents; /* frames are read when the firmware asks */
}

static int sc_closed_by_host(struct fw_host_can *c)
{
	(void)c;
	return 0;
}

static void sc_close(struct fw_host_can *c)
{
	struct sockcan *s = c->priv;

	if (!s)
		return;
	if (s->fd >= 0)
		close(s->fd);
	free(s);
	c->priv = NULL;
}

int fw_host_socketcan_open(struct fw_host_can *c, const char *iface)
{
	struct sockcan *s = calloc(1, sizeof(*s));
	int rc;

	if (!s)
		return tc_err(-ENOMEM, "bridge: out of memory");
	memset(c, 0, sizeof(*c));
	s->fd = -1;
	c->priv = s;
	c->close = sc_close;
	rc = socketcan_open(iface, 0, &s->fd);
	if (rc < 0) {
		sc_close(c);
		return tc_err_prefix(rc, "bridge");
	}
	tc_strlcpy(s->name, iface, sizeof(s->name));
	c->fd = s->fd;
	c->name = s->name;
	c->ready = sc_ready;
	c->send = sc_send;
	c->recv = sc_recv;
	c->status = sc_status;
	c->events = sc_events;
	c->io = sc_io;
	c->closed_by_host = sc_closed_by_host;
	return 0;
}
