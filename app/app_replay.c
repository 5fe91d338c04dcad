/*
 * app_replay.c - `tcrig replay FILE`: a recording run again through the same pipeline as a live
 * test (app.h's run API) and written to a new session. What FILE is decides how: the table of
 * replay kinds below recognises it by its content. A candump log of the bus goes through the
 * bridge decoder as the live bus would (source "candump", no chamber: the chamber is not on the
 * bus; the T-air channel records the air). A tcrig session (HDF5) is recognised, but replaying
 * one is not in this build yet, and it says so.
 */
#include "app.h"
#include "../replay/candump.h"

#include <getopt.h>
#include <stdlib.h>
#include <string.h>

struct replay_args {
	const char *file;
	const char *config;
	const char *out;
	const char *speed; /* NULL: the recorded pace */
	double final_C;
	int with_raw, quiet, check, update, json;
};

/* ---- the kinds of recording --------------------------------------------------------------- */

static int probe_session(const unsigned char *head, size_t n)
{
	static const unsigned char sig[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};

	return n >= sizeof(sig) && memcmp(head, sig, sizeof(sig)) == 0;
}

/* A candump log: text, with a frame or DROPCOUNT line among its first lines. */
static int probe_candump(const unsigned char *head, size_t n)
{
	const char *s = (const char *)head;
	size_t start = 0;

	if (memchr(head, '\0', n))
		return 0;
	while (start < n) {
		const char *nl = memchr(s + start, '\n', n - start);
		size_t end = nl ? (size_t)(nl - s) : n;
		struct candump_line l;

		if (!nl && start > 0)
			break; /* a line cut by the probe's window */
		if (candump_parse_line(s + start, end - start, &l) == 0 &&
		    (l.kind == CANDUMP_FRAME || l.kind == CANDUMP_DROPCOUNT || l.kind == CANDUMP_FD))
			return 1;
		start = end + 1;
	}
	return 0;
}

static int replay_session(const struct replay_args *a)
{
	return tc_err(-ENOTSUP,
		      "%s: a tcrig session; session replay (and --check) is not available in this "
		      "build: only candump logs of the bus replay",
		      a->file);
}

static int replay_candump(const struct replay_args *a)
{
	struct tc_run_opts o;
	struct tc_run *r;
	int rc;

	if (a->check || a->update || a->json)
		return tc_err(-EINVAL, "%s: --check, --update and --json compare a session replay "
				       "with its expected results; a candump log has none",
			      a->file);
	if (strcmp(a->out, a->file) == 0)
		return tc_err(-EINVAL, "%s: give -o: the session would overwrite the log", a->file);
	tc_run_opts_init(&o);
	o.config = a->config;
	o.out = a->out;
	o.speed = a->speed;
	o.final_C = a->final_C;
	o.source = "candump";
	o.source_arg = a->file;
	o.no_chamber = 1;
	o.with_raw = a->with_raw;
	o.quiet = a->quiet;
	rc = tc_run_create(&r, &o);
	if (rc < 0)
		return rc;
	rc = tc_run_execute(r);
	tc_run_destroy(r);
	return rc;
}

static const struct replay_kind {
	const char *name;
	int (*probe)(const unsigned char *head, size_t n);
	int (*replay)(const struct replay_args *a);
} kinds[] = {
	{"tcrig session", probe_session, replay_session},
	{"candump log", probe_candump, replay_candump},
};

static int replay_file(const struct replay_args *a)
{
	unsigned char head[4096];
	size_t n;
	FILE *f = fopen(a->file, "rb");

	if (!f)
		return tc_err(-errno, "%s: %s", a->file, strerror(errno));
	n = fread(head, 1, sizeof(head), f);
	fclose(f);
	if (n == 0)
		return tc_err(-EINVAL, "%s: empty file (expected a candump log or a tcrig session)",
			      a->file);
	for (size_t i = 0; i < TC_ARRAY_SIZE(kinds); i++)
		if (kinds[i].probe(head, n))
			return kinds[i].replay(a);
	return tc_err(-EINVAL,
		      "%s: neither a tcrig session (HDF5) nor a candump log (no line like "
		      "\"(1436509052.249713) can0 181#302A000040420F00\" in its first 4 KB)",
		      a->file);
}

/* ---- the command line --------------------------------------------------------------------- */

static void usage(FILE *f)
{
	fprintf(f,
		"usage: tcrig replay BUS.log [-c rig.conf] [--speed X|--fast] [--final T]\n"
		"                    [-o session.h5] [--no-raw] [--quiet]\n"
		"Runs a recording through the same pipeline as a live test and writes a session.\n"
		"  BUS.log        a candump -l log of the bridge's bus (firmware-io/PROTOCOL.md)\n"
		"  -c FILE        rig configuration: channels, program, rig.bridge (default\n"
		"                 config/rig.conf)\n"
		"  --speed X      X times the recorded pace (default: the recorded pace)\n"
		"  --fast         as fast as it goes\n"
		"  --final T      final temperature of the program the log ran, °C\n"
		"  -o FILE        session to write (default: the log's name with .h5)\n"
		"  --no-raw       do not keep the frames in /raw\n"
		"  --quiet        no progress line, no phase lines\n"
		"SESSION.h5 (a session replay, --check, --update, --json) is not in this build.\n");
}

static int parse_opts(int argc, char **argv, struct replay_args *a, char *outbuf, size_t outlen)
{
	static const struct option lo[] = {
		{"speed", required_argument, NULL, 'x'}, {"fast", no_argument, NULL, 'F'},
		{"final", required_argument, NULL, 'f'}, {"no-raw", no_argument, NULL, 'R'},
		{"quiet", no_argument, NULL, 'q'},	 {"check", no_argument, NULL, 'k'},
		{"update", no_argument, NULL, 'u'},	 {"json", no_argument, NULL, 'j'},
		{"help", no_argument, NULL, 'h'},	 {NULL, 0, NULL, 0},
	};
	int c;

	memset(a, 0, sizeof(*a));
	a->final_C = NAN;
	a->with_raw = 1;
	optind = 1;
	while ((c = getopt_long(argc, argv, "c:o:h", lo, NULL)) != -1) {
		char *end;

		switch (c) {
		case 'c':
			a->config = optarg;
			break;
		case 'o':
			a->out = optarg;
			break;
		case 'x':
			if (a->speed && strcmp(a->speed, "max") == 0)
				return tc_err(-EINVAL, "replay: --speed and --fast exclude each other");
			a->speed = optarg;
			break;
		case 'F':
			if (a->speed)
				return tc_err(-EINVAL, "replay: --speed and --fast exclude each other");
			a->speed = "max";
			break;
		case 'f':
			a->final_C = strtod(optarg, &end);
			if (end == optarg || *end)
				return tc_err(-EINVAL,
					      "--final: expected a temperature in °C, got \"%s\"",
					      optarg);
			break;
		case 'R':
			a->with_raw = 0;
			break;
		case 'q':
			a->quiet = 1;
			break;
		case 'k':
			a->check = 1;
			break;
		case 'u':
			a->update = 1;
			break;
		case 'j':
			a->json = 1;
			break;
		case 'h':
			usage(stdout);
			return 1;
		default:
			usage(stderr);
			return tc_err(-EINVAL, "replay: bad usage");
		}
	}
	if (optind >= argc) {
		usage(stderr);
		return tc_err(-EINVAL, "replay: which recording? (BUS.log)");
	}
	a->file = argv[optind++];
	if (optind < argc)
		return tc_err(-EINVAL, "replay: unexpected argument \"%s\"", argv[optind]);
	if (!a->out) {
		const char *dot = strrchr(a->file, '.'), *slash = strrchr(a->file, '/');
		size_t stem = dot && (!slash || dot > slash) ? (size_t)(dot - a->file)
							     : strlen(a->file);
		if (stem + 4 >= outlen)
			return tc_err(-ENAMETOOLONG, "replay: %s: name too long", a->file);
		memcpy(outbuf, a->file, stem);
		memcpy(outbuf + stem, ".h5", 4);
		a->out = outbuf;
	}
	return 0;
}

int tc_cmd_replay(int argc, char **argv)
{
	struct replay_args a;
	char out[4096];
	int rc = parse_opts(argc, argv, &a, out, sizeof(out));

	if (rc)
		return rc > 0 ? 0 : (fprintf(stderr, "tcrig: %s\n", tc_err_msg()), 2);
	rc = replay_file(&a);
	if (rc < 0) {
		fprintf(stderr, "tcrig: replay: %s\n", tc_err_msg());
		return 2;
	}
	return rc;
}
