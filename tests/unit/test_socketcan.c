/*
 * test_socketcan.c - the SocketCAN driver (drivers/socketcan) on a real kernel CAN interface.
 * Where the kernel has no AF_CAN (this sandbox) it checks the clear refusal and skips the rest
 * with a message; where AF_CAN exists it needs a vcan0 interface (modprobe vcan; ip link add
 * dev vcan0 type vcan; ip link set up vcan0) and reads the bridge's frames sent on it from
 * another socket: values and times.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"

#include <net/if.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "../../drivers/drivers.h"
#include "../../drivers/socketcan/protocol.h"
#include "../../firmware-io/fw_bus.h"

#ifndef PF_CAN
#define PF_CAN 29
#endif

static int have_af_can(void)
{
	int fd = socket(PF_CAN, SOCK_RAW, 1 /* CAN_RAW */);

	if (fd < 0)
		return 0;
	close(fd);
	return 1;
}

static struct tc_scan scans[16];
static int nscans;
static struct tc_event events[32];
static int nevents;
static struct tc_loop *the_loop;

static void on_scan(void *u, const struct tc_scan *s)
{
	(void)u;
	if (nscans < 16)
		scans[nscans++] = *s;
	if (nscans == 3)
		tc_loop_stop(the_loop, 0);
}

static void on_event(void *u, const struct tc_event *ev)
{
	(void)u;
	if (nevents < 32)
		events[nevents++] = *ev;
}

static int give_up(struct tc_loop *l, void *ctx, double now)
{
	(void)ctx;
	(void)now;
	tc_loop_stop(l, -ETIMEDOUT);
	return 0;
}

static void without_af_can_the_driver_says_so(void **state)
{
	int fd = -1;

	(void)state;
	if (have_af_can())
		skip();
	assert_int_equal(socketcan_open("can0", 1, &fd), -EAFNOSUPPORT);
	assert_non_null(strstr(tc_err_msg(), "this kernel has no SocketCAN (AF_CAN)"));
	assert_int_equal(fd, -1);
	print_message("SocketCAN: this kernel has no AF_CAN; the driver refuses clearly, and the "
		      "test on vcan0 is skipped\n");
}

static void reads_the_bridges_frames_on_vcan0(void **state)
{
	struct tc_config cfg;
	struct tc_clock clock;
	struct tc_loop loop;
	struct tc_source src;
	int tx = -1;

	(void)state;
	if (!have_af_can()) {
		print_message("SKIP: no AF_CAN in this kernel: SocketCAN cannot be tested here\n");
		skip();
	}
	if (!if_nametoindex("vcan0")) {
		print_message("SKIP: no vcan0 interface (modprobe vcan; ip link add dev vcan0 type "
			      "vcan; ip link set up vcan0)\n");
		skip();
	}
	assert_int_equal(tc_config_load(&cfg, "config/rig.conf"), 0);
	tc_clock_init(&clock, TC_CLOCK_REAL, 1);
	tc_loop_init(&loop, &clock);
	the_loop = &loop;
	memset(&src, 0, sizeof(src));
	src.sink = (struct tc_sink){.scan = on_scan, .event = on_event};
	src.clock = &clock;
	src.arg = "vcan0";
	assert_int_equal(tc_source_open(&src, "socketcan", &cfg), 0);
	assert_int_equal(src.ops->start(&src, &loop), 0);
	assert_int_equal(socketcan_open("vcan0", 0, &tx), 0);
	for (uint32_t c = 0; c < 3; c++) {
		struct fwbus_frame bf;
		struct fwbus_scan sc = {.counter = c, .period_us = 1000000};
		struct tc_frame f;

		fwbus_encode_scan(&bf, 1, &sc);
		f = (struct tc_frame){.id = bf.id, .len = bf.len};
		memcpy(f.data, bf.data, 8);
		assert_int_equal(socketcan_write(tx, &f), 0);
		for (int i = 0; i < cfg.nch; i++) {
			struct fwbus_chan ch = {
				.counter = (uint16_t)c,
				.channel = (uint8_t)cfg.ch[i].id,
				.unit = cfg.ch[i].kind == TC_CH_STRAIN ? 0 : 1,
				.last = i == cfg.nch - 1,
				.value = (int32_t)(1000 * c + (uint32_t)i)};
			fwbus_encode_chan(&bf, 1, &ch);
			f = (struct tc_frame){.id = bf.id, .len = bf.len};
			memcpy(f.data, bf.data, 8);
			assert_int_equal(socketcan_write(tx, &f), 0);
		}
	}
	tc_loop_add_timer(&loop, 5.0, 0, give_up, NULL);
	assert_int_equal(tc_loop_run(&loop), 0);
	assert_int_equal(nscans, 3);
	for (int k = 0; k < 3; k++) {
		assert_near(scans[k].t - scans[0].t, k, 1e-9);
		assert_near(scans[k].v[0], (1000 * k) / 100.0, 1e-9);
	}
	close(tx);
	tc_source_close(&src);
	tc_config_free(&cfg);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(without_af_can_the_driver_says_so),
		cmocka_unit_test(reads_the_bridges_frames_on_vcan0),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
