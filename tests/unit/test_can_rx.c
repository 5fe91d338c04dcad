/*
 * test_can_rx.c - the host's decoder and reassembler (drivers/can/can_rx.h): clean scans; a lost
 * channel frame leaves that channel NaN and missing for that scan only; lost SCAN frames, gaps,
 * resets, late and duplicate frames, other nodes, unknown ids, bad lengths, unit mismatches,
 * heartbeats, emergencies, error frames; the 16-bit counter's wrap; the rate limit of events; a
 * flood of random frames, every one of them accounted for.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"

#include <stdlib.h>
#include <string.h>

#include "../../drivers/can/can_rx.h"

#define NCH 4
#define MAXS 4096
#define MAXE 256

struct out {
	struct tc_scan s[MAXS];
	int ns;
	struct tc_event e[MAXE];
	int ne;
};

static struct out *out;
static long events_total;
static struct can_rx rx;
static struct tc_source_stats stats;

static void on_event(void *user, const struct tc_event *ev)
{
	(void)user;
	events_total++;
	if (out->ne < MAXE)
		out->e[out->ne++] = *ev;
}

/* channels: 0 strain "s0" wire 0, 1 strain "s1" wire 1, 2 temperature "T0" wire 5, 3 "T1"
 * wire 8 (wire numbers are the config's ids, not positions) */
static int setup(void **state)
{
	struct can_rx_map m = {.node = 1, .nch = NCH, .period_s = 1.0, .fill_max_s = 600};
	static const int wire[NCH] = {0, 1, 5, 8};
	static const char *const names[NCH] = {"s0", "s1", "T0", "T1"};

	(void)state;
	out = calloc(1, sizeof(*out));
	events_total = 0;
	for (int i = 0; i < NCH; i++) {
		m.wire[i] = wire[i];
		m.kind[i] = i < 2 ? TC_CH_STRAIN : TC_CH_TEMPERATURE;
		strcpy(m.name[i], names[i]);
	}
	memset(&stats, 0, sizeof(stats));
	can_rx_init(&rx, &m, &stats, on_event, NULL);
	return 0;
}

static int teardown(void **state)
{
	(void)state;
	free(out);
	return 0;
}

static void drain(void)
{
	while (out->ns < MAXS && can_rx_pop(&rx, &out->s[out->ns]))
		out->ns++;
}

static int push(const struct fwbus_frame *bf, double t)
{
	struct tc_frame f = {.t = t, .id = bf->id, .len = bf->len};
	int rc;

	memcpy(f.data, bf->data, 8);
	drain();
	rc = can_rx_push(&rx, &f);
	drain();
	return rc;
}

static void send_scan_frame(uint32_t c, double t)
{
	struct fwbus_frame f;
	struct fwbus_scan s = {.counter = c, .period_us = 1000000};

	fwbus_encode_scan(&f, 1, &s);
	assert_int_equal(push(&f, t), 0);
}

static int send_chan(uint32_t c, uint8_t wire, int32_t value, uint8_t status, int last,
		     double t)
{
	struct fwbus_frame f;
	struct fwbus_chan ch = {.counter = (uint16_t)c, .channel = wire, .value = value,
				.status = status, .last = (uint8_t)last,
				.unit = wire >= 5 ? FWBUS_UNIT_TEMP : FWBUS_UNIT_STRAIN};

	fwbus_encode_chan(&f, 1, &ch);
	return push(&f, t);
}

/* A whole scan c with values derived from c; skip: a wire number whose frame is lost. */
static void send_full(uint32_t c, int skip)
{
	static const uint8_t wires[NCH] = {0, 1, 5, 8};
	double t = c + 0.01;

	send_scan_frame(c, t);
	for (int i = 0; i < NCH; i++)
		if (wires[i] != skip)
			assert_int_equal(send_chan(c, wires[i], (int32_t)(c * 10 + i), 0,
						   i == NCH - 1, t),
					 0);
}

static int has_event(enum tc_event_kind k, const char *needle)
{
	for (int i = 0; i < out->ne; i++)
		if (out->e[i].kind == k && strstr(out->e[i].text, needle))
			return 1;
	return 0;
}

static void clean_scans_are_exact_and_dated_by_counter(void **state)
{
	(void)state;
	for (uint32_t c = 0; c < 5; c++)
		send_full(c, -1);
	assert_int_equal(out->ns, 5);
	for (int k = 0; k < 5; k++) {
		assert_near(out->s[k].t, k, 1e-12);
		assert_int_equal(out->s[k].seq, k);
		assert_int_equal(out->s[k].n, NCH);
		assert_near(out->s[k].v[0], (k * 10 + 0) / 100.0, 1e-12);
		assert_near(out->s[k].v[1], (k * 10 + 1) / 100.0, 1e-12);
		assert_near(out->s[k].v[2], (k * 10 + 2) / 1000.0, 1e-12);
		assert_near(out->s[k].v[3], (k * 10 + 3) / 1000.0, 1e-12);
		for (int i = 0; i < NCH; i++)
			assert_int_equal(out->s[k].status[i], 0);
	}
	assert_int_equal(stats.scans, 5);
	assert_int_equal(stats.frames, 25);
	assert_int_equal(stats.lost_frames + stats.bad_frames + stats.unknown_ids, 0);
	assert_int_equal(out->ne, 0);
}

static void a_lost_channel_frame_is_missing_for_that_scan_only(void **state)
{
	(void)state;
	send_full(0, -1);
	send_full(1, 5); /* T0's frame of scan 1 lost */
	send_full(2, -1);
	assert_int_equal(out->ns, 3);
	assert_true(isnan(out->s[1].v[2]));
	assert_int_equal(out->s[1].status[2], TC_ST_MISSING);
	/* its neighbours exact, in their own places: nothing shifted, nothing stale */
	assert_near(out->s[1].v[3], 13 / 1000.0, 1e-12);
	assert_near(out->s[1].v[1], 11 / 100.0, 1e-12);
	assert_near(out->s[2].v[2], 22 / 1000.0, 1e-12);
	assert_int_equal(out->s[2].status[2], 0);
	assert_int_equal(stats.lost_frames, 1);
	assert_int_equal(stats.missing, 1);
	assert_true(has_event(TC_EV_DROPOUT, "scan 1 at 1 s: no frame for T0"));
}

static void the_last_frame_lost_closes_at_the_next_scan(void **state)
{
	(void)state;
	send_full(0, 8); /* the last channel (with the last bit) lost: the scan stays open */
	assert_int_equal(out->ns, 0);
	send_full(1, -1);
	assert_int_equal(out->ns, 2);
	assert_true(isnan(out->s[0].v[3]));
	assert_int_equal(out->s[0].status[3], TC_ST_MISSING);
	assert_near(out->s[1].v[3], 13 / 1000.0, 1e-12);
}

static void a_lost_scan_frame_still_gives_the_scan(void **state)
{
	(void)state;
	send_full(0, -1);
	/* scan 1 without its SCAN frame: the CHAN frames carry the counter */
	for (int i = 0; i < NCH; i++) {
		static const uint8_t wires[NCH] = {0, 1, 5, 8};
		assert_int_equal(send_chan(1, wires[i], 100 + i, 0, i == NCH - 1, 1.01), 0);
	}
	assert_int_equal(out->ns, 2);
	assert_near(out->s[1].t, 1.0, 1e-12);
	assert_near(out->s[1].v[0], 1.0, 1e-12);
	assert_int_equal(stats.lost_frames, 1);
}

static void a_gap_is_recorded_as_missing_rows(void **state)
{
	(void)state;
	send_full(0, -1);
	send_full(1, -1);
	send_full(5, -1); /* scans 2, 3, 4 lost whole */
	assert_int_equal(out->ns, 6);
	for (int k = 2; k <= 4; k++) {
		assert_near(out->s[k].t, k, 1e-12);
		assert_int_equal(out->s[k].seq, k);
		for (int i = 0; i < NCH; i++) {
			assert_true(isnan(out->s[k].v[i]));
			assert_int_equal(out->s[k].status[i], TC_ST_MISSING);
		}
	}
	assert_near(out->s[5].t, 5, 1e-12);
	assert_near(out->s[5].v[0], 0.5, 1e-12);
	assert_int_equal(stats.lost_frames, 3 * (NCH + 1));
	assert_true(has_event(TC_EV_DROPOUT, "3 scans lost (3 s): the scan counter jumped from 1 "
					     "to 5; recorded as missing"));
}

static void a_long_gap_keeps_the_time_but_adds_no_rows(void **state)
{
	(void)state;
	send_full(0, -1);
	send_full(1000, -1); /* 999 s > fill_max_s 600 */
	assert_int_equal(out->ns, 2);
	assert_near(out->s[1].t, 1000, 1e-9);
	assert_true(has_event(TC_EV_DROPOUT, "too long to record as rows"));
}

static void a_bridge_reset_is_counted_and_time_goes_on(void **state)
{
	struct fwbus_frame f;

	(void)state;
	for (uint32_t c = 0; c < 3; c++)
		send_full(c, -1);
	fwbus_encode_bootup(&f, 1);
	assert_int_equal(push(&f, 3.5), 0);
	/* after the restart the counter starts again at 0 */
	send_full(0, -1);
	send_full(1, -1);
	assert_int_equal(out->ns, 5);
	assert_int_equal(stats.resets, 1);
	assert_true(out->s[3].t > out->s[2].t);
	assert_near(out->s[3].t, 3.0, 1e-9);
	assert_near(out->s[4].t, 4.0, 1e-9);
	assert_int_equal(out->s[3].seq, 0);
	assert_true(has_event(TC_EV_DROPOUT, "bridge reset: the bridge restarted (boot-up"));
	/* the counter going back without a boot-up is a reset too */
	send_full(0, -1);
	assert_int_equal(stats.resets, 2);
	assert_true(has_event(TC_EV_DROPOUT, "the scan counter went back from 1 to 0"));
	assert_near(out->s[out->ns - 1].t, 5.0, 1e-9);
}

static void stray_late_and_duplicate_frames_are_dropped(void **state)
{
	(void)state;
	for (uint32_t c = 100; c < 103; c++)
		send_full(c, -1);
	/* a SCAN with an old counter that is not a restart */
	{
		struct fwbus_frame f;
		struct fwbus_scan s = {.counter = 50, .period_us = 1000000};
		fwbus_encode_scan(&f, 1, &s);
		assert_int_equal(push(&f, 3.1), CAN_RX_E_LATE);
	}
	/* a CHAN of scan 101, after scan 102 closed */
	assert_int_equal(send_chan(101, 0, 7, 0, 0, 3.2), CAN_RX_E_LATE);
	send_scan_frame(103, 3.3);
	assert_int_equal(send_chan(103, 0, 1, 0, 0, 3.3), 0);
	assert_int_equal(send_chan(103, 0, 2, 0, 0, 3.3), CAN_RX_E_DUPLICATE);
	assert_int_equal(send_chan(103, 8, 3, 0, 1, 3.3), 0);
	assert_int_equal(out->ns, 4);
	assert_near(out->s[3].v[0], 0.01, 1e-12); /* the first copy kept */
	assert_int_equal(stats.resets, 0);
	assert_int_equal(rx.st.late, 2);
	assert_int_equal(rx.st.duplicates, 1);
	assert_int_equal(can_rx_rejected(&rx), 3);
}

static void status_bits_pass_through_and_bad_values_are_decode_errors(void **state)
{
	struct fwbus_frame f;

	(void)state;
	send_scan_frame(0, 0);
	assert_int_equal(send_chan(0, 0, 0, FWBUS_ST_OVERRANGE, 0, 0), 0);
	assert_int_equal(send_chan(0, 1, 0, FWBUS_ST_OPEN | FWBUS_ST_FAULT, 0, 0), 0);
	assert_int_equal(send_chan(0, 5, 0, FWBUS_ST_NOVALUE, 0, 0), 0);
	assert_int_equal(send_chan(0, 8, 0, 0xf, 1, 0), 0);
	assert_int_equal(out->ns, 1);
	assert_int_equal(out->s[0].status[0], TC_ST_OVERRANGE);
	assert_int_equal(out->s[0].status[1], TC_ST_OPEN | TC_ST_DECODE);
	assert_int_equal(out->s[0].status[2], TC_ST_MISSING);
	assert_int_equal(out->s[0].status[3], 0xf);
	for (int i = 0; i < NCH; i++)
		assert_true(isnan(out->s[0].v[i]));
	/* a temperature channel arriving as strain, a reserved unit, no value without status */
	send_scan_frame(1, 1);
	{
		struct fwbus_chan ch = {.counter = 1, .channel = 5, .unit = FWBUS_UNIT_STRAIN,
					.value = 5};
		fwbus_encode_chan(&f, 1, &ch);
		assert_int_equal(push(&f, 1), 0);
	}
	fwbus_encode_chan(&f, 1, &(struct fwbus_chan){.counter = 1, .channel = 0, .value = 5});
	f.data[3] |= 0x30; /* unit 3 */
	assert_int_equal(push(&f, 1), 0);
	fwbus_encode_chan(&f, 1, &(struct fwbus_chan){.counter = 1, .channel = 1, .value = 5});
	memcpy(f.data + 4, "\x00\x00\x00\x80", 4);
	assert_int_equal(push(&f, 1), 0);
	assert_int_equal(send_chan(1, 8, 5, 0, 1, 1), 0);
	assert_int_equal(out->ns, 2);
	assert_int_equal(out->s[1].status[2], TC_ST_DECODE);
	assert_int_equal(out->s[1].status[0], TC_ST_DECODE);
	assert_int_equal(out->s[1].status[1], TC_ST_DECODE);
	assert_near(out->s[1].v[3], 0.005, 1e-12);
	assert_int_equal(rx.st.decode_errors, 3);
	assert_int_equal(stats.bad_frames, 3);
}

static void other_nodes_unknown_ids_and_bad_lengths_are_counted(void **state)
{
	struct fwbus_frame f;
	struct fwbus_scan s = {.counter = 0, .period_us = 1000000};

	(void)state;
	send_full(0, -1);
	fwbus_encode_scan(&f, 2, &s); /* node 2's scan */
	for (int i = 0; i < 3; i++)
		assert_int_equal(push(&f, 1), FWBUS_E_NODE);
	f = (struct fwbus_frame){.id = 0x123, .len = 2};
	assert_int_equal(push(&f, 1), FWBUS_E_FOREIGN);
	f = (struct fwbus_frame){.id = 0x181 | FWBUS_EFF, .len = 8};
	assert_int_equal(push(&f, 1), FWBUS_E_FOREIGN);
	fwbus_encode_scan(&f, 1, &s);
	f.len = 5;
	assert_int_equal(push(&f, 1), FWBUS_E_LEN);
	/* a channel the configuration does not have: ignored, but its last bit still counts */
	send_scan_frame(1, 1);
	assert_int_equal(send_chan(1, 0, 1, 0, 0, 1), 0);
	assert_int_equal(send_chan(1, 1, 1, 0, 0, 1), 0);
	assert_int_equal(send_chan(1, 5, 1, 0, 0, 1), 0);
	assert_int_equal(send_chan(1, 8, 1, 0, 0, 1), 0);
	assert_int_equal(send_chan(1, 200, 1, 0, 1, 1), CAN_RX_E_CHANNEL);
	assert_int_equal(out->ns, 2);
	assert_int_equal(rx.st.other_node, 3);
	assert_int_equal(rx.st.foreign, 2);
	assert_int_equal(rx.st.bad_len, 1);
	assert_int_equal(rx.st.unknown_channel, 1);
	assert_int_equal(stats.unknown_ids, 6);
	assert_true(has_event(TC_EV_DROPOUT, "frames of node 2 on the bus (first: 182#"));
	assert_true(has_event(TC_EV_DROPOUT, "an id the bridge does not use (first: 123#0000)"));
	assert_true(has_event(TC_EV_DROPOUT, "bad SCAN frame 181#0000000040: wrong length"));
	assert_true(has_event(TC_EV_DROPOUT, "channel 200, which rig.conf does not configure"));
	/* node 2's frames were reported once, not three times */
	int n = 0;
	for (int i = 0; i < out->ne; i++)
		n += strstr(out->e[i].text, "node 2") != NULL;
	assert_int_equal(n, 1);
	assert_int_equal(can_rx_rejected(&rx), 7);
}

static void heartbeats_and_emergencies_become_events(void **state)
{
	struct fwbus_frame f;
	struct fwbus_heartbeat hb = {.state = FWBUS_STATE_OPERATIONAL, .version = 1, .nch = 9};
	struct fwbus_emcy em = {.code = FWBUS_EMCY_LINK_LOST, .channel = 0xff, .counter = 7};

	(void)state;
	fwbus_encode_heartbeat(&f, 1, &hb);
	assert_int_equal(push(&f, 0), 0);
	assert_true(has_event(TC_EV_ALARM, "the bridge sends 9 channels, rig.conf configures 4"));
	hb.dropped = 12;
	hb.flags = FWBUS_HB_LINK_DOWN | FWBUS_HB_TX_OVERFLOW;
	fwbus_encode_heartbeat(&f, 1, &hb);
	push(&f, 1);
	assert_true(has_event(TC_EV_DROPOUT, "the bridge dropped 12 frames"));
	assert_true(has_event(TC_EV_ALARM, "lost its link to the DM-YB1820"));
	hb.state = FWBUS_STATE_STOPPED;
	hb.flags = 0;
	fwbus_encode_heartbeat(&f, 1, &hb);
	push(&f, 2);
	assert_true(has_event(TC_EV_ALARM, "the bridge is stopped"));
	assert_true(has_event(TC_EV_ALARM, "link to the DM-YB1820 is back"));
	fwbus_encode_emcy(&f, 1, &em);
	push(&f, 3);
	assert_true(has_event(TC_EV_ALARM, "0xFF10: link to the DM-YB1820 lost at scan 7"));
	assert_int_equal(rx.st.bridge_dropped, 12);
	/* the host's own NMT and guarding are neither used nor refused */
	fwbus_encode_nmt(&f, FWBUS_NMT_START, 1);
	assert_int_equal(push(&f, 4), 0);
	fwbus_encode_guard(&f, 1);
	assert_int_equal(push(&f, 4), 0);
	assert_int_equal(rx.st.host, 2);
}

static void error_frames_are_reported(void **state)
{
	struct fwbus_frame f = {.id = FWBUS_ERR | 0x040, .len = 8};

	(void)state;
	assert_int_equal(push(&f, 1), CAN_RX_E_ERRFRAME);
	assert_true(has_event(TC_EV_ALARM, "CAN error frame: bus-off"));
	f = (struct fwbus_frame){.id = FWBUS_ERR | 0x004, .len = 8, .data = {0, 0x20}};
	push(&f, 2);
	assert_true(has_event(TC_EV_ALARM, "controller problem") ||
		    has_event(TC_EV_ALARM, "transmit passive"));
	f = (struct fwbus_frame){.id = FWBUS_ERR | 0x020, .len = 8};
	push(&f, 3);
	assert_true(has_event(TC_EV_DROPOUT, "no acknowledgement"));
	assert_int_equal(rx.st.error_frames, 3);
}

static void the_16_bit_counter_wraps_without_scan_frames(void **state)
{
	static const uint8_t wires[NCH] = {0, 1, 5, 8};

	(void)state;
	send_full(65534, -1); /* arrives at 65534.01 s: dated 65534 s */
	/* scans 65535, 65536, 65537 with their SCAN frames lost: CHAN's low 16 bits wrap */
	for (uint32_t c = 65535; c <= 65537; c++)
		for (int i = 0; i < NCH; i++)
			assert_int_equal(send_chan(c, wires[i], 1, 0, i == NCH - 1, c - 65534), 0);
	assert_int_equal(out->ns, 4);
	assert_int_equal(out->s[3].seq, 65537);
	assert_near(out->s[3].t, 65537.0, 1e-9);
	assert_int_equal(stats.lost_frames, 3);
}

/* Forward jumps add up past 2^32: the times keep going forward (found by fuzzing). */
static void scan_times_never_go_back_over_the_32_bit_wrap(void **state)
{
	uint32_t c = 0xfffffff0u;

	(void)state;
	send_full(c, -1);
	for (int k = 0; k < 4; k++) {
		c += 0x7fffff00u;
		send_full(c, -1);
	}
	assert_int_equal(out->ns, 5);
	for (int k = 1; k < 5; k++)
		assert_near(out->s[k].t - out->s[k - 1].t, (double)0x7fffff00u, 1e-3);
}

static void events_are_rate_limited_and_summed_up(void **state)
{
	struct fwbus_frame f;
	struct fwbus_scan s = {.counter = 0, .period_us = 1000000};

	(void)state;
	fwbus_encode_scan(&f, 1, &s);
	f.len = 3;
	for (int i = 0; i < 1000; i++)
		push(&f, i * 0.01); /* 1000 bad frames in 10 s */
	int n = 0;
	for (int i = 0; i < out->ne; i++)
		n += strstr(out->e[i].text, "bad SCAN") != NULL;
	assert_int_equal(n, 1);
	can_rx_flush(&rx, 10);
	assert_true(has_event(TC_EV_DROPOUT, "999 more bad frames since 0 s"));
	assert_true(has_event(TC_EV_DROPOUT, "bus: 1000 frames"));
	assert_int_equal(rx.st.bad_len, 1000);
}

/* A period no DM-YB1820 has would turn a small counter gap into millions of rows: refused. */
static void implausible_scan_periods_are_refused(void **state)
{
	struct fwbus_frame f;
	struct fwbus_scan s = {.counter = 0, .period_us = 1};

	(void)state;
	fwbus_encode_scan(&f, 1, &s);
	assert_int_equal(push(&f, 0), FWBUS_E_FIELD);
	s.period_us = 3600000001u;
	fwbus_encode_scan(&f, 1, &s);
	assert_int_equal(push(&f, 0), FWBUS_E_FIELD);
	assert_int_equal(rx.st.bad_field, 2);
	assert_true(has_event(TC_EV_DROPOUT, "SCAN 0 with a period of 1 µs (expected 1 ms .. 1 h)"));
	send_full(0, -1);
	/* and a gap of more rows than a session should hold is only an event */
	s.period_us = 1000;
	s.counter = 500000;
	fwbus_encode_scan(&f, 1, &s);
	assert_int_equal(push(&f, 1), 0);
	assert_int_equal(can_rx_ready(&rx), 0);
	assert_true(has_event(TC_EV_DROPOUT, "too long to record as rows"));
}

static void a_silent_bridge_is_reported_once_and_its_return_too(void **state)
{
	(void)state;
	can_rx_watch(&rx, 4.0, 0.0, 5.0);
	assert_int_equal(out->ne, 0);
	can_rx_watch(&rx, 5.0, 0.0, 5.0);
	assert_true(has_event(TC_EV_DROPOUT, "no frame from the bridge (node 1) in the 5 s since "
					     "the start"));
	can_rx_watch(&rx, 9.0, 0.0, 5.0);
	assert_int_equal(out->ne, 1);
	send_full(0, -1);
	assert_true(has_event(TC_EV_DROPOUT, "frames from the bridge again"));
	send_full(1, -1);
	can_rx_watch(&rx, 3.0, 0.0, 5.0);
	assert_int_equal(out->ne, 2);
	can_rx_watch(&rx, 6.5, 0.0, 5.0);
	assert_true(has_event(TC_EV_DROPOUT, "no frame from the bridge for 5 s"));
}

static void joining_mid_scan_waits_for_a_scan_frame(void **state)
{
	(void)state;
	assert_int_equal(send_chan(7, 0, 1, 0, 0, 0), CAN_RX_E_UNSYNCED);
	assert_int_equal(send_chan(7, 8, 1, 0, 1, 0), CAN_RX_E_UNSYNCED);
	assert_int_equal(out->ns, 0);
	send_full(8, -1);
	assert_int_equal(out->ns, 1);
	/* the first scan is dated when it arrived (8.01 s), on the period's grid */
	assert_near(out->s[0].t, 8, 1e-12);
	assert_int_equal(rx.st.before_sync, 2);
}

/* Random frames, mostly near the bridge's ids: nothing crashes, every scan is well formed, and
 * every frame is used or counted as rejected. */
static void a_flood_of_random_frames_is_accounted_for(void **state)
{
	static const uint32_t ids[] = {0x081, 0x181, 0x281, 0x701, 0x182, 0x000, 0x123};
	uint64_t rejected = 0, pushed = 0;
	double t = 0, last_t = -1;
	unsigned seed = 12345;

	(void)state;
	for (int i = 0; i < 200000; i++) {
		struct tc_frame f;
		int rc;

		seed = seed * 1103515245u + 12345u;
		f.id = (seed >> 8) % 8 ? ids[(seed >> 12) % 7] : (seed & 0x1fffffff) | TC_FRAME_EFF;
		if ((seed >> 20) % 50 == 0)
			f.id = TC_FRAME_ERR | ((seed >> 4) & 0x1ff);
		if ((seed >> 24) % 64 == 0)
			f.id |= TC_FRAME_RTR;
		f.len = (uint8_t)((seed >> 3) % 9);
		for (int k = 0; k < 8; k++) {
			seed = seed * 1103515245u + 12345u;
			f.data[k] = (uint8_t)(seed >> 16);
		}
		t += 0.001;
		f.t = t;
		while (can_rx_pop(&rx, &out->s[0])) {
			const struct tc_scan *s = &out->s[0];
			assert_int_equal(s->n, NCH);
			assert_true(s->t >= last_t);
			last_t = s->t;
			for (int c = 0; c < NCH; c++)
				assert_true(s->status[c] ? isnan(s->v[c]) : isfinite(s->v[c]));
		}
		rc = can_rx_push(&rx, &f);
		pushed++;
		if (rc < 0)
			rejected++;
	}
	assert_int_equal(rx.st.frames, pushed);
	assert_int_equal(can_rx_rejected(&rx), rejected);
	printf("flood: %llu frames, %llu rejected, %llu scans, %llu resets, %ld events\n",
	       (unsigned long long)pushed, (unsigned long long)rejected,
	       (unsigned long long)rx.st.scans, (unsigned long long)rx.st.resets, events_total);
	/* the rate limits hold: a flood does not flood /events (each unknown id and channel
	 * number is named once, the rest is summed up) */
	assert_true(events_total < 1000);
}

int main(void)
{
#define T(f) cmocka_unit_test_setup_teardown(f, setup, teardown)
	const struct CMUnitTest tests[] = {
		T(clean_scans_are_exact_and_dated_by_counter),
		T(a_lost_channel_frame_is_missing_for_that_scan_only),
		T(the_last_frame_lost_closes_at_the_next_scan),
		T(a_lost_scan_frame_still_gives_the_scan),
		T(a_gap_is_recorded_as_missing_rows),
		T(a_long_gap_keeps_the_time_but_adds_no_rows),
		T(a_bridge_reset_is_counted_and_time_goes_on),
		T(stray_late_and_duplicate_frames_are_dropped),
		T(status_bits_pass_through_and_bad_values_are_decode_errors),
		T(other_nodes_unknown_ids_and_bad_lengths_are_counted),
		T(heartbeats_and_emergencies_become_events),
		T(error_frames_are_reported),
		T(the_16_bit_counter_wraps_without_scan_frames),
		T(scan_times_never_go_back_over_the_32_bit_wrap),
		T(events_are_rate_limited_and_summed_up),
		T(implausible_scan_periods_are_refused),
		T(a_silent_bridge_is_reported_once_and_its_return_too),
		T(joining_mid_scan_waits_for_a_scan_frame),
		T(a_flood_of_random_frames_is_accounted_for),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
