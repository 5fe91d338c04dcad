/*
 * bench_can.c - how fast the bus path is (figures only, never a pass or fail):
 *  1. frames decoded per second from a candump log: lines parsed (replay/candump.h) and pushed
 *     through the bridge decoder into scans (drivers/can), from a file of 2.2 million frames;
 *  2. the same from an slcan byte stream in memory (splitter, parser, decoder);
 *  3. a full 1 Mbit/s bus, 8000 frames a second, read live over slcan on a pseudo-terminal by
 *     the slcan driver on the event loop for 5 s: the reader's CPU (getrusage) as a share of
 *     one core, and the frames and scans it got.
 * Run from the repository's folder (it reads config/rig.conf).
 */
#include "../drivers/can/can_rx.h"
#include "../drivers/slcan/protocol.h"
#include "../replay/candump.h"

#include <pty.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define NSCANS 200000 /* 2.2 million frames with the heartbeats */
#define NCH 9

static const struct can_rx_map *bench_map(void)
{
	static struct can_rx_map m = {.node = 1, .nch = NCH, .period_s = 1, .fill_max_s = 600};

	for (int i = 0; i < NCH; i++) {
		m.wire[i] = i;
		m.kind[i] = i < 5 ? TC_CH_STRAIN : TC_CH_TEMPERATURE;
		snprintf(m.name[i], sizeof(m.name[i]), "ch%d", i);
	}
	return &m;
}

/* The bridge's frames of scan c (SCAN + 9 CHAN), plus a heartbeat. */
static int scan_frames(uint32_t c, struct tc_frame *out)
{
	struct fwbus_frame bf;
	struct fwbus_scan sc = {.counter = c, .period_us = 1000000};
	struct fwbus_heartbeat hb = {.state = FWBUS_STATE_OPERATIONAL, .version = 1, .nch = NCH};
	int n = 0;

	fwbus_encode_scan(&bf, 1, &sc);
	out[n++] = (struct tc_frame){.id = bf.id, .len = bf.len};
	memcpy(out[n - 1].data, bf.data, 8);
	for (int i = 0; i < NCH; i++) {
		struct fwbus_chan ch = {.counter = (uint16_t)c, .channel = (uint8_t)i,
					.unit = i < 5 ? 0 : 1, .last = i == NCH - 1,
					.value = (int32_t)(c * 7 + (uint32_t)i * 1000)};
		fwbus_encode_chan(&bf, 1, &ch);
		out[n++] = (struct tc_frame){.id = bf.id, .len = bf.len};
		memcpy(out[n - 1].data, bf.data, 8);
	}
	fwbus_encode_heartbeat(&bf, 1, &hb);
	out[n++] = (struct tc_frame){.id = bf.id, .len = bf.len};
	memcpy(out[n - 1].data, bf.data, 8);
	return n;
}

static double now_s(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static double cpu_s(void)
{
	struct rusage ru;

	getrusage(RUSAGE_SELF, &ru);
	return ru.ru_utime.tv_sec + ru.ru_utime.tv_usec * 1e-6 + ru.ru_stime.tv_sec +
	       ru.ru_stime.tv_usec * 1e-6;
}

static void bench_candump(void)
{
	static struct can_rx rx;
	char path[] = "/tmp/tcrig-bench-XXXXXX", line[CANDUMP_LINE_MAX], *buf = NULL;
	struct tc_frame fr[NCH + 2];
	struct candump_line l;
	struct tc_scan s;
	uint64_t frames = 0, scans = 0;
	size_t cap = 0;
	ssize_t len;
	double t0, t1;
	int fd = mkstemp(path);
	FILE *f = fd >= 0 ? fdopen(fd, "w+") : NULL;

	if (!f) {
		perror("bench_can: temporary file");
		return;
	}
	for (uint32_t c = 0; c < NSCANS; c++) {
		int n = scan_frames(c, fr);
		for (int i = 0; i < n; i++) {
			candump_format_line(line, sizeof(line), 1436509052 + c, i * 100, "can0", &fr[i]);
			fputs(line, f);
		}
	}
	fflush(f);
	rewind(f);
	can_rx_init(&rx, bench_map(), NULL, NULL, NULL);
	t0 = now_s();
	while ((len = getline(&buf, &cap, f)) > 0) {
		if (candump_parse_line(buf, (size_t)len, &l) < 0 || l.kind != CANDUMP_FRAME)
			continue;
		l.f.t = (double)(l.sec - 1436509052) + l.nsec * 1e-9;
		while (can_rx_pop(&rx, &s))
			scans++;
		can_rx_push(&rx, &l.f);
		frames++;
	}
	can_rx_flush(&rx, 0);
	while (can_rx_pop(&rx, &s))
		scans++;
	t1 = now_s();
	printf("bus: candump log decoded (read, parsed, reassembled): %.2f million frames/s "
	       "(%llu frames, %llu scans in %.2f s; target >= 2 million frames/s)\n",
	       frames / (t1 - t0) / 1e6, (unsigned long long)frames, (unsigned long long)scans,
	       t1 - t0);
	free(buf);
	fclose(f);
	unlink(path);
}

static void bench_slcan_stream(void)
{
	static struct can_rx rx;
	struct tc_frame fr[NCH + 2];
	struct slcan_splitter sp;
	struct slcan_msg m;
	struct tc_scan s;
	size_t n = 0, cap = (size_t)NSCANS * (NCH + 2) * 28, pos = 0;
	char *text = malloc(cap);
	uint64_t frames = 0, scans = 0;
	enum slcan_split r;
	double t0, t1;

	if (!text)
		return;
	for (uint32_t c = 0; c < NSCANS; c++) {
		int k = scan_frames(c, fr);
		for (int i = 0; i < k; i++)
			n += (size_t)slcan_format_frame(text + n, SLCAN_LINE_MAX, &fr[i], -1);
	}
	memset(&sp, 0, sizeof(sp));
	can_rx_init(&rx, bench_map(), NULL, NULL, NULL);
	t0 = now_s();
	while ((r = slcan_split(&sp, text, n, &pos)) != SLCAN_SPLIT_NONE) {
		if (r != SLCAN_SPLIT_LINE || slcan_parse_line(sp.line, sp.len, 0, &m) < 0 ||
		    m.kind != SLCAN_FRAME)
			continue;
		m.f.t = frames * 1e-4;
		while (can_rx_pop(&rx, &s))
			scans++;
		can_rx_push(&rx, &m.f);
		frames++;
	}
	t1 = now_s();
	printf("bus: slcan stream decoded (split, parsed, reassembled): %.2f million frames/s "
	       "(%llu frames, %.1f MB)\n",
	       frames / (t1 - t0) / 1e6, (unsigned long long)frames, n / 1e6);
	free(text);
}

/* ---- a full bus, live, over a pseudo-terminal --------------------------------------------- */

#define LIVE_S 5.0
#define RATE 8000 /* frames a second: a 1 Mbit/s bus full of 8-byte frames */

static void writer(int master)
{
	struct tc_frame fr[NCH + 2];
	struct timespec next;
	char line[SLCAN_LINE_MAX * 8 + 1];
	uint32_t c = 0;
	int k = 0, nfr = 0;

	clock_gettime(CLOCK_MONOTONIC, &next);
	for (long ms = 0; ms < (long)(LIVE_S * 1000); ms++) {
		size_t n = 0;

		for (int i = 0; i < RATE / 1000; i++) {
			if (k == nfr) {
				nfr = scan_frames(c++, fr) - 1; /* no heartbeats: 10 frames a scan */
				k = 0;
			}
			n += (size_t)slcan_format_frame(line + n, SLCAN_LINE_MAX, &fr[k++], -1);
		}
		for (size_t off = 0; off < n;) {
			ssize_t w = write(master, line + off, n - off);
			if (w <= 0)
				_exit(1);
			off += (size_t)w;
		}
		next.tv_nsec += 1000000;
		if (next.tv_nsec >= 1000000000) {
			next.tv_nsec -= 1000000000;
			next.tv_sec++;
		}
		clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
	}
	_exit(0);
}

static uint64_t live_scans;

static void live_scan(void *u, const struct tc_scan *s)
{
	(void)u;
	(void)s;
	live_scans++;
}

static int live_stop(struct tc_loop *l, void *ctx, double now)
{
	(void)ctx;
	(void)now;
	tc_loop_stop(l, 0);
	return 0;
}

static void bench_slcan_live(void)
{
	struct tc_config cfg;
	struct tc_clock clock;
	struct tc_loop loop;
	struct tc_source src;
	int master, slave, status;
	char name[256];
	double c0, w0, c1, w1;
	pid_t pid;

	if (tc_config_load(&cfg, "config/rig.conf") < 0) {
		printf("bus: slcan live: %s\n", tc_err_msg());
		return;
	}
	if (openpty(&master, &slave, name, NULL, NULL) < 0) {
		perror("bench_can: openpty");
		tc_config_free(&cfg);
		return;
	}
	tc_clock_init(&clock, TC_CLOCK_REAL, 1);
	tc_loop_init(&loop, &clock);
	memset(&src, 0, sizeof(src));
	src.sink = (struct tc_sink){.scan = live_scan};
	src.clock = &clock;
	src.arg = name;
	tc_log_set_level(TC_LOG_ERROR);
	if (tc_source_open(&src, "slcan", &cfg) < 0 || src.ops->start(&src, &loop) < 0) {
		printf("bus: slcan live: %s\n", tc_err_msg());
		tc_config_free(&cfg);
		return;
	}
	pid = fork();
	if (pid == 0) {
		close(slave);
		writer(master);
	}
	tc_loop_add_timer(&loop, LIVE_S + 0.3, 0, live_stop, NULL);
	c0 = cpu_s();
	w0 = now_s();
	tc_loop_run(&loop);
	c1 = cpu_s();
	w1 = now_s();
	waitpid(pid, &status, 0);
	printf("bus: full 1 Mbit/s bus (%d frames/s) read live over slcan on a pty: %.2f %% of one "
	       "core (%llu frames, %llu scans, %llu lost, in %.1f s; target < 5 %%)\n",
	       RATE, 100.0 * (c1 - c0) / (w1 - w0), (unsigned long long)src.stats.frames,
	       (unsigned long long)live_scans, (unsigned long long)src.stats.lost_frames,
	       w1 - w0);
	tc_source_close(&src);
	close(master);
	close(slave);
	tc_config_free(&cfg);
}

int main(void)
{
	signal(SIGPIPE, SIG_IGN);
	bench_candump();
	bench_slcan_stream();
	bench_slcan_live();
	return 0;
}
