/*
 * fw_host_slcan.c - the host build's CAN controller as an slcan adapter on a tty: the bridge's
 * frames go out as slcan frame lines, and the Lawicel commands of the host on the other end
 * (O, L, C, S, s, Z, V, N, F, and frames to transmit) are answered as an adapter answers them.
 * With a pseudo-terminal (--pty) the bridge makes the pty itself and links its other end where
 * the host will open it. Bounded buffers; output that the tty will not take yet makes the
 * controller busy, which is the bus's back-pressure on the firmware.
 */
#include "fw_host.h"
#include "../drivers/slcan/protocol.h"
#include "../config/config.h"

#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#define RXQ_LEN 16

struct adapter {
	int fd, slave_fd;
	char link[TC_PATH_LEN]; /* the symlink made for a pty */
	int state;		/* 0 closed, 1 open, 2 listen-only */
	int ever_opened, closed_after_use, timestamps;
	char out[16384];
	size_t olen;
	char in[4096];
	struct slcan_splitter sp;
	struct fwbus_frame rxq[RXQ_LEN];
	int rxh, rxn;
};

static void flush_out(struct adapter *a)
{
	while (a->olen) {
		ssize_t n = write(a->fd, a->out, a->olen);

		if (n <= 0)
			return;
		memmove(a->out, a->out + n, a->olen - (size_t)n);
		a->olen -= (size_t)n;
	}
}

static void put_out(struct adapter *a, const char *s, size_t n)
{
	if (a->olen + n > sizeof(a->out))
		flush_out(a);
	if (a->olen + n > sizeof(a->out))
		return; /* a host that does not read its replies loses them */
	memcpy(a->out + a->olen, s, n);
	a->olen += n;
}

static void command(struct adapter *a, const struct slcan_msg *m)
{
	switch (m->cmd) {
	case 'O':
	case 'L':
		a->state = m->cmd == 'O' ? 1 : 2;
		a->ever_opened = 1;
		a->closed_after_use = 0;
		put_out(a, "\r", 1);
		return;
	case 'C':
		if (a->state)
			a->closed_after_use = 1;
		a->state = 0;
		put_out(a, "\r", 1);
		return;
	case 'S':
	case 's':
		put_out(a, a->state ? "\a" : "\r", 1); /* only while closed, as adapters do */
		return;
	case 'Z':
		a->timestamps = m->arg == 1;
		put_out(a, "\r", 1);
		return;
	case 'V':
		put_out(a, "V1013\r", 6);
		return;
	case 'v':
		put_out(a, "v1013\r", 6);
		return;
	case 'N':
		put_out(a, "NTC01\r", 6);
		return;
	case 'F':
		put_out(a, "F00\r", 4);
		return;
	default:
		put_out(a, "\r", 1); /* filters and the rest: accepted, no effect */
	}
}

static void handle_line(struct adapter *a, enum slcan_split how)
{
	struct slcan_msg m;

	if (how != SLCAN_SPLIT_LINE)
		return; /* BEL or garbage from the host: adapters ignore it */
	if (slcan_parse_line(a->sp.line, a->sp.len, 0, &m) < 0) {
		put_out(a, "\a", 1);
		return;
	}
	switch (m.kind) {
	case SLCAN_COMMAND:
		command(a, &m);
		break;
	case SLCAN_FRAME:
		if (a->state != 1) {
			put_out(a, "\a", 1);
			break;
		}
		if (a->rxn < RXQ_LEN) {
			struct fwbus_frame *f = &a->rxq[(a->rxh + a->rxn++) % RXQ_LEN];
			f->id = m.f.id;
			f->len = m.f.len;
			memcpy(f->data, m.f.data, sizeof(f->data));
		}
		put_out(a, (m.f.id & TC_FRAME_EFF) ? "Z\r" : "z\r", 2);
		break;
	case SLCAN_FD:
		put_out(a, "\a", 1);
		break;
	default:
		break; /* empty lines, replies: nothing to answer */
	}
}

static void read_in(struct adapter *a)
{
	for (;;) {
		ssize_t n = read(a->fd, a->in, sizeof(a->in));
		size_t pos = 0;
		enum slcan_split r;

		if (n <= 0)
			return;
		while ((r = slcan_split(&a->sp, a->in, (size_t)n, &pos)) != SLCAN_SPLIT_NONE)
			handle_line(a, r);
	}
}

static int ad_ready(struct fw_host_can *c)
{
	struct adapter *a = c->priv;

	read_in(a);
	return a->ever_opened;
}

static int ad_send(struct fw_host_can *c, const struct fwbus_frame *bf)
{
	struct adapter *a = c->priv;
	struct tc_frame f = {.id = bf->id, .len = bf->len};
	char line[SLCAN_LINE_MAX];
	long ts = -1;
	int n;

	if (!a->state)
		return FW_OK; /* the host has closed its adapter: nobody listens */
	memcpy(f.data, bf->data, sizeof(f.data));
	if (a->timestamps)
		ts = (long)((c->now_us(c->now_ctx) / 1000u) % 60000u);
	n = slcan_format_frame(line, sizeof(line), &f, ts);
	if (n < 0)
		return FW_EIO;
	if (a->olen + (size_t)n > sizeof(a->out))
		flush_out(a);
	if (a->olen + (size_t)n > sizeof(a->out))
		return FW_BUSY;
	memcpy(a->out + a->olen, line, (size_t)n);
	a->olen += (size_t)n;
	if (a->olen > sizeof(a->out) / 2)
		flush_out(a);
	return FW_OK;
}

static int ad_recv(struct fw_host_can *c, struct fwbus_frame *f)
{
	struct adapter *a = c->priv;

	if (!a->rxn)
		read_in(a);
	if (!a->rxn)
		return 0;
	*f = a->rxq[a->rxh];
	a->rxh = (a->rxh + 1) % RXQ_LEN;
	a->rxn--;
	return 1;
}

static void ad_status(struct fw_host_can *c, struct fw_can_status *st)
{
	(void)c;
	memset(st, 0, sizeof(*st)); /* a tty has no bus errors to report */
}

static short ad_events(struct fw_host_can *c)
{
	struct adapter *a = c->priv;

	return (short)(POLLIN | (a->olen ? POLLOUT : 0));
}

static void ad_io(struct fw_host_can *c, short revents)
{
	struct adapter *a = c->priv;

	if (revents & POLLIN)
		read_in(a);
	if (a->olen)
		flush_out(a);
}

static int ad_closed_by_host(struct fw_host_can *c)
{
	struct adapter *a = c->priv;

	return a->closed_after_use;
}

static void ad_close(struct fw_host_can *c)
{
	struct adapter *a = c->priv;

	if (!a)
		return;
	if (a->fd >= 0) {
		/* give the host what is still queued, for at most a second */
		for (int i = 0; i < 50 && a->olen; i++) {
			struct pollfd p = {.fd = a->fd, .events = POLLOUT};
			poll(&p, 1, 20);
			flush_out(a);
		}
		close(a->fd);
	}
	if (a->slave_fd >= 0)
		close(a->slave_fd);
	if (a->link[0])
		unlink(a->link);
	free(a);
	c->priv = NULL;
}

static int raw_mode(int fd, long baud)
{
	struct termios tio;

	if (tcgetattr(fd, &tio) < 0)
		return -errno;
	cfmakeraw(&tio);
	tio.c_cflag |= CLOCAL | CREAD;
	tio.c_cc[VMIN] = 0;
	tio.c_cc[VTIME] = 0;
	if (baud == 115200) {
		cfsetispeed(&tio, B115200);
		cfsetospeed(&tio, B115200);
	} else if (baud == 921600) {
		cfsetispeed(&tio, B921600);
		cfsetospeed(&tio, B921600);
	} else if (baud == 3000000) {
		cfsetispeed(&tio, B3000000);
		cfsetospeed(&tio, B3000000);
	}
	return tcsetattr(fd, TCSANOW, &tio) < 0 ? -errno : 0;
}

static int make_pty(struct adapter *a, const char *link)
{
	struct stat st;
	const char *name;
	int rc;

	if (lstat(link, &st) == 0) {
		if (!S_ISLNK(st.st_mode))
			return tc_err(-EEXIST, "bridge: %s exists and is not a symbolic link; "
					       "--pty will not replace it",
				      link);
		unlink(link);
	}
	a->fd = posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
	if (a->fd < 0 || grantpt(a->fd) < 0 || unlockpt(a->fd) < 0 || !(name = ptsname(a->fd)))
		return tc_err(-errno, "bridge: cannot make a pseudo-terminal: %s", strerror(errno));
	/* keep the other end open, in raw mode, so that the host's open and close never hang
	 * the line up, and nothing it writes is echoed or translated */
	a->slave_fd = open(name, O_RDWR | O_NOCTTY | O_CLOEXEC);
	if (a->slave_fd < 0)
		return tc_err(-errno, "bridge: %s: %s", name, strerror(errno));
	if ((rc = raw_mode(a->slave_fd, 115200)) < 0 || (rc = raw_mode(a->fd, 115200)) < 0)
		return tc_err(rc, "bridge: %s: %s", name, strerror(-rc));
	if (symlink(name, link) < 0)
		return tc_err(-errno, "bridge: cannot link %s to %s: %s", link, name,
			      strerror(errno));
	tc_strlcpy(a->link, link, sizeof(a->link));
	return 0;
}

int fw_host_slcan_open(struct fw_host_can *c, const char *tty, int pty, long baud)
{
	struct adapter *a = calloc(1, sizeof(*a));
	int rc;

	if (!a)
		return tc_err(-ENOMEM, "bridge: out of memory");
	a->fd = a->slave_fd = -1;
	memset(c, 0, sizeof(*c));
	c->priv = a;
	c->close = ad_close;
	if (pty) {
		rc = make_pty(a, tty);
	} else {
		a->fd = open(tty, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
		if (a->fd < 0)
			rc = tc_err(-errno, "bridge: %s: %s", tty, strerror(errno));
		else if ((rc = raw_mode(a->fd, baud)) < 0)
			rc = tc_err(rc, "bridge: %s: not a terminal, or cannot set it up: %s", tty,
				    strerror(-rc));
	}
	if (rc < 0) {
		ad_close(c);
		return rc;
	}
	c->fd = a->fd;
	c->name = "slcan0";
	c->ready = ad_ready;
	c->send = ad_send;
	c->recv = ad_recv;
	c->status = ad_status;
	c->events = ad_events;
	c->io = ad_io;
	c->closed_by_host = ad_closed_by_host;
	return 0;
}
