/*
 * bench_monitor.c - two figures of a live run with the twin alongside and the monitor:
 *   - latency from a scan's arrival (the run records it) to its appearance in the monitor's
 *     event stream, as a client on loopback reads it (target: under 100 ms);
 *   - the twin's lead over the scans (how far ahead its predictions are when a scan arrives)
 *     and how many times faster than real time it computes.
 * A simulated test runs at --speed 20 for about 20 s of wall time. Prints figures only.
 */
#include "../app/app_watch.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#define MAX_ROWS 100000

static double arrival[MAX_ROWS]; /* wall time each row (scan) was recorded */
static double seen[MAX_ROWS];	 /* wall time the client read it in the stream */
static uint64_t nrows;
static int port;
static volatile int done;

static void on_scan(void *ctx, const struct tc_scan *s, const struct tc_metrics *m)
{
	(void)ctx;
	(void)s;
	(void)m;
	if (nrows < MAX_ROWS)
		arrival[nrows] = tc_wall_now();
	nrows++;
}

static int stop_after(struct tc_loop *l, void *ctx, double now)
{
	(void)l;
	(void)now;
	tc_run_control(ctx, TC_CTL_ABORT, "benchmark over");
	return 0;
}

/* Reads the event stream (HTTP/1.0: no chunking) and stamps each "id: K" line. */
static void *client(void *arg)
{
	struct sockaddr_in a = {.sin_family = AF_INET, .sin_port = htons((uint16_t)port)};
	char buf[65536], line[256];
	size_t ll = 0;
	int fd = socket(AF_INET, SOCK_STREAM, 0);
	const char *req = "GET /api/stream HTTP/1.0\r\nHost: bench\r\n\r\n";

	(void)arg;
	inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
	if (fd < 0 || connect(fd, (struct sockaddr *)&a, sizeof(a)) < 0 ||
	    write(fd, req, strlen(req)) < 0) {
		perror("bench_monitor: connect");
		return NULL;
	}
	while (!done) {
		ssize_t n = read(fd, buf, sizeof(buf));
		double now = tc_wall_now();

		if (n <= 0)
			break;
		for (ssize_t i = 0; i < n; i++) {
			if (buf[i] != '\n') {
				if (ll < sizeof(line) - 1)
					line[ll++] = buf[i];
				continue;
			}
			line[ll] = '\0';
			ll = 0;
			if (strncmp(line, "id: ", 4) == 0) {
				unsigned long long k = strtoull(line + 4, NULL, 10);
				if (k < MAX_ROWS && seen[k] == 0)
					seen[k] = now;
			}
		}
	}
	close(fd);
	return NULL;
}

/* main.c has the command line's; the benchmark runs from the source tree's top */
const char *tc_default_config(void)
{
	return "config/rig.conf";
}

static int cmp(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

int main(void)
{
	struct tc_run_opts o;
	struct tc_watch_opts wo = {.monitor = "127.0.0.1:0"};
	struct tc_run_observer obs = {.scan = on_scan};
	struct tc_twin_stats ts;
	struct tc_watch *w;
	struct tc_run *r;
	pthread_t th;
	double *lat;
	size_t n = 0;

	tc_run_opts_init(&o);
	o.config = "config/rig.conf";
	o.sim = 1;
	o.speed = "20";
	o.quiet = 1;
	o.out = "/tmp/tcrig-bench-monitor.h5";
	if (tc_run_create(&r, &o) < 0 || tc_run_add_observer(r, &obs) < 0 ||
	    tc_watch_attach(&w, r, &wo) < 0) {
		fprintf(stderr, "bench_monitor: %s\n", tc_err_msg());
		return 1;
	}
	port = tc_monitor_port(tc_watch_monitor(w));
	tc_loop_add_timer(tc_run_loop(r), 400.0, 0, stop_after, r); /* 400 s of test = 20 s */
	pthread_create(&th, NULL, client, NULL);
	tc_run_execute(r);
	usleep(300 * 1000);
	done = 1;
	tc_watch_twin_stats(w, &ts);
	tc_watch_destroy(w); /* closes the stream: the client's read returns */
	pthread_join(th, NULL);
	tc_run_destroy(r);
	remove(o.out);

	lat = malloc(sizeof(double) * (nrows < MAX_ROWS ? nrows : MAX_ROWS) + 1);
	for (uint64_t k = 0; k < nrows && k < MAX_ROWS; k++)
		if (seen[k] > 0)
			lat[n++] = (seen[k] - arrival[k]) * 1e3;
	qsort(lat, n, sizeof(double), cmp);
	if (n)
		printf("monitor: scan arrival to the event stream (loopback client, %zu of %llu scans "
		       "at 20 scans/s): median %.2f ms, 99th percentile %.2f ms, max %.2f ms "
		       "(target under 100 ms)\n",
		       n, (unsigned long long)nrows, lat[n / 2], lat[(size_t)(0.99 * (n - 1))],
		       lat[n - 1]);
	else
		printf("monitor: no scan reached the stream client\n");
	printf("twin alongside (simple predictor, --speed 20): lead over the scans min %.1f s, mean "
	       "%.1f s (horizon 10 s past the last air reading); %llu predictions in %.3f s of "
	       "compute: %.0f times faster than real time\n",
	       ts.lead_min_s, ts.lead_n ? ts.lead_sum_s / ts.lead_n : NAN,
	       (unsigned long long)ts.rows, ts.compute_s,
	       ts.compute_s > 0 ? ts.rows / ts.compute_s : NAN);
	free(lat);
	return 0;
}
