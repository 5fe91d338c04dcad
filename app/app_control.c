/*
 * app_control.c - operator control of a running test from another shell: `tcrig run` listens on
 * a Unix socket next to its session file (SESSION.h5.ctl, or --control PATH), and
 * `tcrig control` sends it one action. Every action goes through tc_run_control, as the
 * signals (SIGUSR1 hold, SIGUSR2 resume) and the monitor's POST /api/control do.
 *
 * The protocol is one line each way:
 *
 *   client: "hold\n"                     server: "ok: hold\n"
 *   client: "note door opened at -5\n"   server: "ok: note\n"
 *   client: "jump\n"                     server: "error: unknown control action \"jump\" ...\n"
 *
 * The socket is polled from a loop timer (every 0.25 s of session time), not added to the loop
 * as a descriptor, so that it costs nothing in a --speed max run, where the loop does not wait.
 */
#include "app.h"

#include <fcntl.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#define CTL_POLL_S 0.25
#define CTL_LINE 512

struct ctl {
	struct tc_run *r;
	int fd;
	char path[sizeof(((struct sockaddr_un *)0)->sun_path)];
};

static int ctl_address(const char *path, struct sockaddr_un *a)
{
	memset(a, 0, sizeof(*a));
	a->sun_family = AF_UNIX;
	if (tc_strlcpy(a->sun_path, path, sizeof(a->sun_path)) < 0)
		return tc_err(-ENAMETOOLONG,
			      "control socket %s: longer than the %zu characters a Unix socket path "
			      "may have (give a shorter one with --control PATH)",
			      path, sizeof(a->sun_path) - 1);
	return 0;
}

/* Reads one line from a client (bounded in time), acts on it, answers. */
static void ctl_serve(struct ctl *c, int fd)
{
	struct timeval tv = {.tv_sec = 1};
	char line[CTL_LINE], reply[CTL_LINE + 64], *sp, *nl;
	enum tc_control_action a;
	size_t len = 0;
	ssize_t n;

	setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
	setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof(tv));
	while (len < sizeof(line) - 1 && (n = read(fd, line + len, sizeof(line) - 1 - len)) > 0) {
		len += (size_t)n;
		if (memchr(line, '\n', len))
			break;
	}
	line[len] = '\0';
	nl = strchr(line, '\n');
	if (nl)
		*nl = '\0';
	sp = strchr(line, ' ');
	if (sp)
		*sp++ = '\0';
	if (tc_control_parse(line, &a) < 0) {
		snprintf(reply, sizeof(reply), "error: %s\n", tc_err_msg());
	} else if (a == TC_CTL_NOTE && (!sp || !*sp)) {
		snprintf(reply, sizeof(reply), "error: note: expected a text to record\n");
	} else {
		tc_run_control(c->r, a, sp ? sp : "");
		snprintf(reply, sizeof(reply), "ok: %s\n", tc_control_name(a));
	}
	if (write(fd, reply, strlen(reply)) < 0)
		tc_debug("control: reply not sent: %s", strerror(errno));
}

static int ctl_poll(struct tc_loop *l, void *ctx, double now)
{
	struct ctl *c = ctx;
	int fd;

	(void)l;
	(void)now;
	while (c->fd >= 0 && (fd = accept4(c->fd, NULL, NULL, SOCK_CLOEXEC)) >= 0) {
		ctl_serve(c, fd);
		close(fd);
	}
	return 0;
}

static void ctl_finish(void *ctx)
{
	struct ctl *c = ctx;

	if (c->fd >= 0) {
		close(c->fd);
		unlink(c->path);
	}
	free(c);
}

int tc_control_listen(struct tc_run *r, const char *path)
{
	struct tc_run_observer obs = {.finish = ctl_finish};
	struct sockaddr_un a;
	struct ctl *c;
	int fd, rc;

	if ((rc = ctl_address(path, &a)) < 0)
		return rc;
	/* a socket left by a test that ended badly is removed; one still answering is not */
	fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
	if (fd < 0)
		return tc_err(-errno, "control socket: %s", strerror(errno));
	if (connect(fd, (struct sockaddr *)&a, sizeof(a)) == 0) {
		close(fd);
		return tc_err(-EADDRINUSE, "control socket %s: another running test listens there",
			      path);
	}
	close(fd);
	unlink(path);
	fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
	if (fd < 0)
		return tc_err(-errno, "control socket: %s", strerror(errno));
	if (bind(fd, (struct sockaddr *)&a, sizeof(a)) < 0 || listen(fd, 4) < 0) {
		rc = tc_err(-errno, "control socket %s: %s", path, strerror(errno));
		close(fd);
		return rc;
	}
	c = calloc(1, sizeof(*c));
	if (!c) {
		close(fd);
		unlink(path);
		return tc_err(-ENOMEM, "out of memory");
	}
	c->r = r;
	c->fd = fd;
	tc_strlcpy(c->path, path, sizeof(c->path));
	obs.ctx = c;
	if ((rc = tc_run_add_observer(r, &obs)) < 0 ||
	    (rc = tc_loop_add_timer(tc_run_loop(r), 0.0, CTL_POLL_S, ctl_poll, c)) < 0) {
		ctl_finish(c);
		return rc;
	}
	return 0;
}

/* ---- the client: tcrig control ------------------------------------------------------------ */

static void control_usage(FILE *f)
{
	fprintf(f,
		"usage: tcrig control SESSION.h5|SOCKET hold|resume|abort|note TEXT\n"
		"Acts on a running test: hold the program (the set point stays where it is), resume\n"
		"it, abort the test (the chamber keeps its set point), or record a note in /events.\n"
		"SESSION.h5 is the session file the test writes (its socket is SESSION.h5.ctl), or\n"
		"give the socket itself (tcrig run --control PATH).\n");
}

int tc_cmd_control(int argc, char **argv)
{
	char path[PATH_MAX + 8], msg[CTL_LINE], reply[CTL_LINE + 64];
	enum tc_control_action a;
	struct sockaddr_un addr;
	struct timeval tv = {.tv_sec = 5};
	struct stat st;
	size_t len = 0;
	ssize_t n;
	int fd;

	if (argc >= 2 && (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0)) {
		control_usage(stdout);
		return 0;
	}
	if (argc < 3) {
		control_usage(stderr);
		fprintf(stderr, "tcrig: control: expected a session (or socket) and an action\n");
		return 2;
	}
	if (tc_control_parse(argv[2], &a) < 0) {
		fprintf(stderr, "tcrig: control: %s\n", tc_err_msg());
		return 2;
	}
	len = (size_t)snprintf(msg, sizeof(msg), "%s", argv[2]);
	for (int i = 3; i < argc && len < sizeof(msg); i++)
		len += (size_t)snprintf(msg + len, sizeof(msg) - len, " %s", argv[i]);
	if (a == TC_CTL_NOTE && argc < 4) {
		fprintf(stderr, "tcrig: control: note: expected a text to record\n");
		return 2;
	}
	if (len >= sizeof(msg) - 1) {
		fprintf(stderr, "tcrig: control: the text is longer than %d characters\n",
			CTL_LINE - 2);
		return 2;
	}
	msg[len++] = '\n';
	if (stat(argv[1], &st) == 0 && S_ISSOCK(st.st_mode))
		snprintf(path, sizeof(path), "%s", argv[1]);
	else
		snprintf(path, sizeof(path), "%s.ctl", argv[1]);
	if (ctl_address(path, &addr) < 0) {
		fprintf(stderr, "tcrig: control: %s\n", tc_err_msg());
		return 2;
	}
	fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
	if (fd < 0 || connect(fd, (struct sockaddr *)&addr, sizeof(addr)) < 0) {
		fprintf(stderr, "tcrig: control: no running test listens on %s: %s\n", path,
			strerror(errno));
		if (fd >= 0)
			close(fd);
		return 2;
	}
	setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
	if (write(fd, msg, len) != (ssize_t)len) {
		fprintf(stderr, "tcrig: control: %s: %s\n", path, strerror(errno));
		close(fd);
		return 2;
	}
	len = 0;
	while (len < sizeof(reply) - 1 && (n = read(fd, reply + len, sizeof(reply) - 1 - len)) > 0)
		len += (size_t)n;
	close(fd);
	reply[len] = '\0';
	if (strncmp(reply, "ok", 2) != 0) {
		fprintf(stderr, "tcrig: control: %s",
			len ? reply : "the test did not answer within 5 s\n");
		return 2;
	}
	fputs(reply, stdout);
	return 0;
}
