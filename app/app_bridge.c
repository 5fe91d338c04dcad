/*
 * app_bridge.c - `tcrig bridge`: the bridge firmware's loop built for the host (fw_host.h),
 * turning the simulated DM-YB1820 into real CAN frames on an slcan tty or pseudo-terminal, or
 * on a SocketCAN interface.
 */
#include "app.h"
#include "../firmware-io/fw_host.h"

#include <getopt.h>
#include <stdlib.h>
#include <string.h>

static void usage(FILE *f)
{
	fprintf(f,
		"usage: tcrig bridge [-c rig.conf] --sim [--speed X|max] [--final T]\n"
		"                    (--slcan TTY [--pty] [--baud B] | --can IFACE)\n"
		"                    [--log BUS.log] [--drop P] [--linger S] [--quiet]\n"
		"Runs the CAN bridge's firmware loop on this machine: the simulated DM-YB1820 (the\n"
		"rig's channels, its simulator and chamber, the test program) becomes the bridge's\n"
		"frames (firmware-io/PROTOCOL.md) on a bus.\n"
		"  -c FILE        rig configuration (default config/rig.conf): channels, rig.bridge\n"
		"  --sim          the simulated DM-YB1820 (the host build has no real link)\n"
		"  --speed X      run X times faster than real time; max: as fast as the bus takes it\n"
		"  --final T      final temperature of the simulated test, °C\n"
		"  --slcan TTY    play an slcan adapter on TTY (what tcrig run's slcan source opens)\n"
		"  --pty          make a pseudo-terminal and link its other end at TTY\n"
		"  --baud B       line speed of TTY (default 115200)\n"
		"  --can IFACE    send on a SocketCAN interface (can0, vcan0)\n"
		"  --log FILE     write every frame on the bus to FILE in candump -l format\n"
		"  --drop P       lose each frame on the wire with probability P (a fault, for tests)\n"
		"  --linger S     after the simulated test, wait up to S s for the host to close the\n"
		"                 channel (default 10)\n"
		"  --quiet        no start and end lines\n"
		"The simulated test starts when the host opens the channel (slcan O or L), or at once\n"
		"on SocketCAN.\n");
}

static int parse_number(const char *opt, const char *text, double lo, double hi, double *out)
{
	char *end;
	double v = strtod(text, &end);

	if (end == text || *end || !(v >= lo && v <= hi))
		return tc_err(-EINVAL, "%s: expected a number in [%g, %g], got \"%s\"", opt, lo, hi,
			      text);
	*out = v;
	return 0;
}

static int parse_opts(int argc, char **argv, struct fw_host_opts *o)
{
	static const struct option lo[] = {
		{"sim", no_argument, NULL, 's'},	{"speed", required_argument, NULL, 'x'},
		{"final", required_argument, NULL, 'f'}, {"slcan", required_argument, NULL, 'l'},
		{"pty", no_argument, NULL, 'p'},	{"baud", required_argument, NULL, 'b'},
		{"can", required_argument, NULL, 'n'},	{"log", required_argument, NULL, 'g'},
		{"drop", required_argument, NULL, 'd'}, {"linger", required_argument, NULL, 'L'},
		{"quiet", no_argument, NULL, 'q'},	{"help", no_argument, NULL, 'h'},
		{NULL, 0, NULL, 0},
	};
	double v;
	int c, rc;

	fw_host_opts_init(o);
	optind = 1;
	while ((c = getopt_long(argc, argv, "c:h", lo, NULL)) != -1) {
		switch (c) {
		case 'c':
			o->config = optarg;
			break;
		case 's':
			o->sim = 1;
			break;
		case 'x':
			o->speed = optarg;
			break;
		case 'f':
			if ((rc = parse_number("--final", optarg, -60, 60, &o->final_C)) < 0)
				return rc;
			break;
		case 'l':
			o->slcan = optarg;
			break;
		case 'p':
			o->pty = 1;
			break;
		case 'b':
			if ((rc = parse_number("--baud", optarg, 1200, 4000000, &v)) < 0)
				return rc;
			o->baud = (long)v;
			break;
		case 'n':
			o->can = optarg;
			break;
		case 'g':
			o->log = optarg;
			break;
		case 'd':
			if ((rc = parse_number("--drop", optarg, 0, 1, &o->drop)) < 0)
				return rc;
			break;
		case 'L':
			if ((rc = parse_number("--linger", optarg, 0, 86400, &o->linger_s)) < 0)
				return rc;
			break;
		case 'q':
			o->quiet = 1;
			break;
		case 'h':
			usage(stdout);
			return 1;
		default:
			usage(stderr);
			return tc_err(-EINVAL, "bridge: bad usage");
		}
	}
	if (optind < argc)
		return tc_err(-EINVAL, "bridge: unexpected argument \"%s\"", argv[optind]);
	if (o->pty && !o->slcan)
		return tc_err(-EINVAL, "bridge: --pty needs --slcan TTY (where to link the pty)");
	if (!o->config)
		o->config = tc_default_config();
	return 0;
}

int tc_cmd_bridge(int argc, char **argv)
{
	struct fw_host_opts o;
	int rc = parse_opts(argc, argv, &o);

	if (rc)
		return rc > 0 ? 0 : (fprintf(stderr, "tcrig: %s\n", tc_err_msg()), 2);
	rc = fw_host_run(&o);
	if (rc < 0) {
		fprintf(stderr, "tcrig: %s\n", tc_err_msg());
		return 2;
	}
	return 0;
}
