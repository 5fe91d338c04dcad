/*
 * slcan/api.c - the bridge read through a serial (USB) CAN adapter speaking slcan (Lawicel).
 * Opens the tty raw at the configured line speed, sets the adapter up (close, bit rate,
 * timestamps, open or listen-only), wakes the bridge (NMT start, node guarding), and from then
 * on splits what arrives into lines: frames go into the shared frame path (drivers/can), the
 * adapter's replies are matched to the commands sent, and what is neither (empty lines, a peer's
 * own commands, garbage) is tolerated, counted and reported. A tty that goes away is reopened
 * for rig.slcan.reconnect_s.
 *
 * rig.slcan = { tty = "/dev/ttyACM0"; baud = 115200; bitrate = 1000000; timestamps = false;
 *               listen_only = false; nmt_start = true; reconnect_s = 30; };
 */
#include "protocol.h"
#include "../can/can_rx.h"

#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <unistd.h>

#define PENDING_MAX 8

struct slcan_dev {
	struct can_src cs;
	char tty[TC_PATH_LEN];
	long baud, bitrate;
	int timestamps, listen_only, nmt_start;
	double reconnect_s;
	int fd;
	struct tc_loop *loop;
	char buf[8192];
	size_t len, pos;
	struct slcan_splitter sp;
	char pending[PENDING_MAX][8]; /* commands awaiting the adapter's reply, oldest first */
	int npending;
	double gone_wall;	      /* wall time the tty went away (reconnecting) */
	int reconnect_timer;
	uint64_t lines, bad_lines, fd_frames, refused, peer_commands;
};

/* ---- configuration ------------------------------------------------------------------------ */

static const struct {
	long baud;
	speed_t code;
} bauds[] = {
	{9600, B9600},	   {19200, B19200},   {38400, B38400},	 {57600, B57600},
	{115200, B115200}, {230400, B230400}, {460800, B460800}, {500000, B500000},
	{921600, B921600}, {1000000, B1000000}, {2000000, B2000000}, {3000000, B3000000},
	{4000000, B4000000},
};

static int baud_code(long baud, speed_t *out)
{
	for (size_t i = 0; i < TC_ARRAY_SIZE(bauds); i++) {
		if (bauds[i].baud == baud) {
			*out = bauds[i].code;
			return 0;
		}
	}
	return -EINVAL;
}

static int load_config(struct slcan_dev *d, const struct tc_config *cfg, const char *arg)
{
	static const char *const known[] = {"tty",	   "baud",	"bitrate",     "timestamps",
					    "listen_only", "nmt_start", "reconnect_s", NULL};
	struct tc_cfg_ctx cx = {.label = cfg->path};
	const config_setting_t *g = cfg->tree ? config_lookup(cfg->tree, "rig.slcan") : NULL;
	double baud = 115200, bitrate = 1000000;
	char where[512];
	speed_t sp;
	int rc;

	d->reconnect_s = 30;
	d->nmt_start = 1;
	if (g && !config_setting_is_group(g))
		return tc_err(-EINVAL, "%s: expected a group { tty = ...; }",
			      tc_cfg_where(&cx, g, where, sizeof(where)));
	if (!g) {
		if (!arg)
			return tc_err(-EINVAL,
				      "%s: source = \"slcan\" needs a group rig.slcan = { tty = "
				      "\"/dev/ttyACM0\"; } naming the adapter's tty",
				      cfg->path);
		tc_strlcpy(d->tty, arg, sizeof(d->tty));
		d->baud = 115200;
		d->bitrate = 1000000;
		return 0;
	}
	if ((rc = tc_cfg_only(&cx, g, known)) < 0 ||
	    (rc = tc_cfg_string(&cx, g, "tty", !arg, arg ? arg : "", d->tty, sizeof(d->tty))) < 0 ||
	    (rc = tc_cfg_number(&cx, g, "baud", 0, 115200, 1200, 4000000, "baud", &baud)) < 0 ||
	    (rc = tc_cfg_number(&cx, g, "bitrate", 0, 1000000, 10000, 1000000, "bit/s",
				&bitrate)) < 0 ||
	    (rc = can_cfg_bool(&cx, g, "timestamps", 0, &d->timestamps)) < 0 ||
	    (rc = can_cfg_bool(&cx, g, "listen_only", 0, &d->listen_only)) < 0 ||
	    (rc = can_cfg_bool(&cx, g, "nmt_start", 1, &d->nmt_start)) < 0 ||
	    (rc = tc_cfg_number(&cx, g, "reconnect_s", 0, 30, 0, 3600, "s", &d->reconnect_s)) < 0)
		return rc;
	if (arg)
		tc_strlcpy(d->tty, arg, sizeof(d->tty));
	d->baud = (long)baud;
	d->bitrate = (long)bitrate;
	if (baud_code(d->baud, &sp) < 0)
		return tc_err(-EINVAL, "%s: expected a standard line speed (9600 .. 4000000), got %ld",
			      tc_cfg_where(&cx, config_setting_get_member(g, "baud"), where,
					   sizeof(where)),
			      d->baud);
	if (slcan_bitrate_code(d->bitrate) < 0)
		return tc_err(-EINVAL,
			      "%s: expected one of slcan's bit rates (10000, 20000, 50000, 100000, "
			      "125000, 250000, 500000, 800000, 1000000, 83333), got %ld",
			      tc_cfg_where(&cx, config_setting_get_member(g, "bitrate"), where,
					   sizeof(where)),
			      d->bitrate);
	return 0;
}

/* ---- the tty ------------------------------------------------------------------------------ */

static int open_tty(struct slcan_dev *d)
{
	struct termios tio;
	speed_t sp = B115200;
	int fd;

	baud_code(d->baud, &sp);
	fd = open(d->tty, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
	if (fd < 0)
		return tc_err(-errno, "slcan: %s: %s", d->tty, strerror(errno));
	if (!isatty(fd)) {
		close(fd);
		return tc_err(-ENOTTY, "slcan: %s: not a terminal (expected the adapter's tty, e.g. "
				       "/dev/ttyACM0)",
			      d->tty);
	}
	if (tcgetattr(fd, &tio) < 0) {
		int e = errno;
		close(fd);
		return tc_err(-e, "slcan: %s: %s", d->tty, strerror(e));
	}
	cfmakeraw(&tio);
	tio.c_cflag |= CLOCAL | CREAD;
	tio.c_cc[VMIN] = 0;
	tio.c_cc[VTIME] = 0;
	cfsetispeed(&tio, sp);
	cfsetospeed(&tio, sp);
	if (tcsetattr(fd, TCSANOW, &tio) < 0) {
		int e = errno;
		close(fd);
		return tc_err(-e, "slcan: %s: cannot set the line up: %s", d->tty, strerror(e));
	}
	d->fd = fd;
	return 0;
}

static int write_all(int fd, const char *s, size_t n)
{
	for (int tries = 0; n && tries < 50; tries++) {
		ssize_t w = write(fd, s, n);

		if (w > 0) {
			s += w;
			n -= (size_t)w;
			continue;
		}
		if (w < 0 && errno != EAGAIN && errno != EINTR)
			return -errno;
		struct pollfd p = {.fd = fd, .events = POLLOUT};
		poll(&p, 1, 20);
	}
	return n ? -EAGAIN : 0;
}

/* Sends a command line and remembers it until the adapter replies. */
static void send_command(struct slcan_dev *d, const char *cmd)
{
	char line[SLCAN_LINE_MAX + 2];
	int n = snprintf(line, sizeof(line), "%s\r", cmd);
	int rc = write_all(d->fd, line, (size_t)n);

	if (rc < 0) {
		tc_warn("slcan: %s: cannot send \"%s\": %s", d->tty, cmd, strerror(-rc));
		return;
	}
	if (d->npending == PENDING_MAX) {
		memmove(d->pending[0], d->pending[1], sizeof(d->pending[0]) * (PENDING_MAX - 1));
		d->npending--;
	}
	tc_strlcpy(d->pending[d->npending++], cmd, sizeof(d->pending[0]));
}

static void send_frame(struct slcan_dev *d, const struct fwbus_frame *bf)
{
	struct tc_frame f = {.id = bf->id, .len = bf->len};
	char line[SLCAN_LINE_MAX];

	memcpy(f.data, bf->data, sizeof(f.data));
	if (slcan_format_frame(line, sizeof(line), &f, -1) > 0) {
		line[strlen(line) - 1] = '\0'; /* send_command adds the CR */
		send_command(d, line);
	}
}

/* Close, bit rate, timestamps, open; then wake the bridge and ask for its heartbeat. */
static void set_adapter_up(struct slcan_dev *d)
{
	char cmd[8];
	struct fwbus_frame f;

	d->npending = 0;
	send_command(d, "C");
	snprintf(cmd, sizeof(cmd), "S%d", slcan_bitrate_code(d->bitrate));
	send_command(d, cmd);
	send_command(d, d->timestamps ? "Z1" : "Z0");
	send_command(d, d->listen_only ? "L" : "O");
	if (d->listen_only)
		return;
	if (d->nmt_start && fwbus_encode_nmt(&f, FWBUS_NMT_START, (uint8_t)d->cs.bridge.node_id) ==
				    FWBUS_OK)
		send_frame(d, &f);
	if (fwbus_encode_guard(&f, (uint8_t)d->cs.bridge.node_id) == FWBUS_OK)
		send_frame(d, &f);
}

/* ---- lines -------------------------------------------------------------------------------- */

/* A line as text fit for a message: printable ASCII, the rest as '?'. */
static const char *printable(const char *s, size_t n, char *buf, size_t bn)
{
	size_t k = 0;

	for (size_t i = 0; i < n && k + 4 < bn && i < 40; i++)
		buf[k++] = s[i] >= 0x20 && s[i] < 0x7f ? s[i] : '?';
	if (n > 40 && k + 4 < bn) {
		memcpy(buf + k, "...", 3);
		k += 3;
	}
	buf[k] = '\0';
	return buf;
}

static void bad_line(struct slcan_dev *d, const char *why)
{
	char text[64];

	d->bad_lines++;
	d->cs.src->stats.bad_frames++;
	can_rx_report(&d->cs.rx, CAN_EV_BADLINE, TC_EV_DROPOUT, "slcan: %s: bad line \"%s\": %s",
		      d->tty, printable(d->sp.line, d->sp.len, text, sizeof(text)), why);
}

static void reply(struct slcan_dev *d, int ok)
{
	char cmd[8] = "";

	if (d->npending) {
		tc_strlcpy(cmd, d->pending[0], sizeof(cmd));
		memmove(d->pending[0], d->pending[1], sizeof(d->pending[0]) * (PENDING_MAX - 1));
		d->npending--;
	}
	if (ok)
		return;
	d->refused++;
	if (cmd[0] == 'C')
		return; /* closing a channel that was closed: adapters say BEL, harmlessly */
	if (cmd[0])
		can_src_event(&d->cs, TC_EV_ALARM, "slcan: %s: the adapter refused \"%s\"", d->tty,
			      cmd);
	else
		can_rx_report(&d->cs.rx, CAN_EV_BADLINE, TC_EV_DROPOUT,
			      "slcan: %s: an error reply (BEL) from the adapter", d->tty);
}

static void handle_line(struct slcan_dev *d, enum slcan_split how)
{
	struct slcan_msg m;

	d->lines++;
	if (how == SLCAN_SPLIT_OVERLONG) {
		d->bad_lines++;
		d->cs.src->stats.bad_frames++;
		can_rx_report(&d->cs.rx, CAN_EV_BADLINE, TC_EV_DROPOUT,
			      "slcan: %s: garbage (a line longer than %d characters) skipped up to "
			      "the next CR",
			      d->tty, SLCAN_LINE_MAX);
		return;
	}
	if (slcan_parse_line(d->sp.line, d->sp.len, how == SLCAN_SPLIT_BEL, &m) < 0) {
		bad_line(d, m.why);
		return;
	}
	switch (m.kind) {
	case SLCAN_FRAME:
		m.f.t = tc_clock_now(d->cs.src->clock);
		can_src_frame(&d->cs, &m.f);
		break;
	case SLCAN_OK:
	case SLCAN_TX_OK:
		reply(d, 1);
		break;
	case SLCAN_ERROR:
		reply(d, 0);
		break;
	case SLCAN_COMMAND:
		d->peer_commands++; /* a peer that is a host too (python-can) opens its side */
		break;
	case SLCAN_REPLY:
		reply(d, 1);
		tc_info("slcan: %s: adapter says %s", d->tty, d->sp.line);
		break;
	case SLCAN_FD:
		d->fd_frames++;
		d->cs.src->stats.unknown_ids++;
		can_rx_report(&d->cs.rx, CAN_EV_UNKNOWN, TC_EV_DROPOUT,
			      "slcan: %s: CAN FD frames on the bus; skipped", d->tty);
		break;
	case SLCAN_BAD:
		break;
	}
}

/* Hands on one scan if one is ready, else splits lines until one is; keeps the rest for the
 * next turn of the loop. */
static int process(void *ctx)
{
	struct slcan_dev *d = ctx;

	for (;;) {
		enum slcan_split r;

		if (can_src_deliver(&d->cs)) {
			if (can_rx_ready(&d->cs.rx) || d->pos < d->len)
				return can_src_again(&d->cs);
			return 0;
		}
		r = slcan_split(&d->sp, d->buf, d->len, &d->pos);
		if (r == SLCAN_SPLIT_NONE) {
			d->len = d->pos = 0;
			return 0;
		}
		handle_line(d, r);
	}
}

/* ---- the tty going away and coming back --------------------------------------------------- */

static int on_readable(struct tc_loop *l, void *ctx, int fd, short revents);

static int try_reconnect(struct tc_loop *l, void *ctx, double now)
{
	struct slcan_dev *d = ctx;

	(void)now;
	if (open_tty(d) == 0) {
		tc_loop_cancel_timer(l, d->reconnect_timer);
		d->reconnect_timer = -1;
		if (tc_loop_add_fd(l, d->fd, POLLIN, on_readable, d) < 0)
			return -ENOSPC;
		memset(&d->sp, 0, sizeof(d->sp));
		set_adapter_up(d);
		can_src_event(&d->cs, TC_EV_DROPOUT, "slcan: %s: back after %.1f s", d->tty,
			      tc_wall_now() - d->gone_wall);
		return 0;
	}
	if (tc_wall_now() - d->gone_wall > d->reconnect_s) {
		tc_loop_cancel_timer(l, d->reconnect_timer);
		d->reconnect_timer = -1;
		can_src_end(&d->cs, NULL);
	}
	return 0;
}

static void tty_gone(struct slcan_dev *d, const char *why)
{
	struct tc_clock *c = d->loop->clock;

	tc_loop_remove_fd(d->loop, d->fd);
	close(d->fd);
	d->fd = -1;
	d->len = d->pos = 0;
	if (d->reconnect_s > 0 && c->mode != TC_CLOCK_MAX) {
		can_src_event(&d->cs, TC_EV_DROPOUT, "slcan: %s: %s; reopening it for up to %g s",
			      d->tty, why, d->reconnect_s);
		d->gone_wall = tc_wall_now();
		/* every half second of wall time, whatever the clock's speed */
		d->reconnect_timer = tc_loop_add_timer(d->loop, tc_clock_now(c), 0.5 * c->speed,
						       try_reconnect, d);
		if (d->reconnect_timer >= 0)
			return;
	}
	{
		char msg[TC_EV_TEXT_LEN];
		snprintf(msg, sizeof(msg), "slcan: %.100s: %.60s; the source ends", d->tty, why);
		can_src_end(&d->cs, msg);
	}
}

static int on_readable(struct tc_loop *l, void *ctx, int fd, short revents)
{
	struct slcan_dev *d = ctx;
	ssize_t n;

	(void)l;
	if (d->pos == d->len)
		d->len = d->pos = 0;
	if (d->pos > 0 && d->len == sizeof(d->buf)) {
		memmove(d->buf, d->buf + d->pos, d->len - d->pos);
		d->len -= d->pos;
		d->pos = 0;
	}
	if (d->len < sizeof(d->buf)) {
		n = read(fd, d->buf + d->len, sizeof(d->buf) - d->len);
		if (n > 0) {
			d->len += (size_t)n;
		} else if (n == 0 || (errno != EAGAIN && errno != EINTR)) {
			tty_gone(d, n == 0 ? "end of file" : strerror(errno));
			return 0;
		} else if (revents & (POLLHUP | POLLERR)) {
			tty_gone(d, "hung up");
			return 0;
		}
	}
	return process(d);
}

/* ---- the table of operations -------------------------------------------------------------- */

static void slcan_close(struct tc_source *src)
{
	struct slcan_dev *d = src->priv;

	if (!d)
		return;
	if (d->fd >= 0) {
		write_all(d->fd, "C\r", 2);
		close(d->fd);
	}
	if (d->lines)
		tc_debug("slcan: %s: %llu lines, %llu bad, %llu refused commands, %llu peer "
			 "commands, %llu CAN FD frames skipped",
			 d->tty, (unsigned long long)d->lines, (unsigned long long)d->bad_lines,
			 (unsigned long long)d->refused, (unsigned long long)d->peer_commands,
			 (unsigned long long)d->fd_frames);
	free(d);
	src->priv = NULL;
}

static int slcan_open(struct tc_source *src, const struct tc_config *cfg)
{
	struct slcan_dev *d = calloc(1, sizeof(*d));
	int rc;

	if (!d)
		return tc_err(-ENOMEM, "slcan: out of memory");
	d->fd = -1;
	d->reconnect_timer = -1;
	src->priv = d;
	if ((rc = load_config(d, cfg, src->arg)) < 0 || (rc = can_src_init(&d->cs, src, cfg)) < 0 ||
	    (rc = open_tty(d)) < 0) {
		slcan_close(src);
		return rc;
	}
	return 0;
}

static int slcan_start(struct tc_source *src, struct tc_loop *loop)
{
	struct slcan_dev *d = src->priv;
	int rc;

	d->loop = loop;
	can_src_start(&d->cs, loop, process, d);
	rc = tc_loop_add_fd(loop, d->fd, POLLIN, on_readable, d);
	if (rc < 0)
		return rc;
	set_adapter_up(d);
	return 0;
}

const struct tc_source_ops tc_source_slcan = {
	.name = "slcan",
	.description = "the bridge through a serial CAN adapter speaking slcan (Lawicel)",
	.open = slcan_open,
	.start = slcan_start,
	.close = slcan_close,
};
