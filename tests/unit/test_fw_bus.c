/*
 * test_fw_bus.c - the bridge protocol's codec (firmware-io/fw_bus.h): every frame type encoded
 * and decoded back, with extreme values and every status bit; the worked examples of
 * PROTOCOL.md byte for byte; and each way a frame is refused.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include <stdio.h>
#include <string.h>

#include "../../firmware-io/fw_bus.h"

/* The frame as candump writes it ("181#0102"), for comparing with PROTOCOL.md. */
static const char *text(const struct fwbus_frame *f)
{
	static char buf[64];
	int k = snprintf(buf, sizeof(buf), "%03X#", (unsigned)(f->id & FWBUS_ID_MASK));

	if (f->id & FWBUS_RTR) {
		snprintf(buf + k, sizeof(buf) - (size_t)k, "R");
		return buf;
	}
	for (int i = 0; i < f->len; i++)
		k += snprintf(buf + k, sizeof(buf) - (size_t)k, "%02X", f->data[i]);
	return buf;
}

static void worked_examples_of_the_spec_byte_for_byte(void **state)
{
	struct fwbus_frame f;
	struct fwbus_heartbeat hb = {.state = FWBUS_STATE_OPERATIONAL, .version = 1, .nch = 9};
	struct fwbus_scan sc = {.counter = 10800, .period_us = 1000000};
	struct fwbus_chan c0 = {.counter = 0x2A30, .channel = 0, .value = -12345};
	struct fwbus_chan c8 = {.counter = 0x2A30, .channel = 8, .unit = FWBUS_UNIT_TEMP,
				.last = 1, .value = 9876};
	struct fwbus_chan c2 = {.counter = 0x2A30, .channel = 2, .status = FWBUS_ST_OVERRANGE,
				.value = 12345 /* ignored: a channel with status has no value */};
	struct fwbus_chan c3 = {.counter = 0x2A30, .channel = 3, .status = FWBUS_ST_OPEN};
	struct fwbus_emcy em = {.code = FWBUS_EMCY_LINK_LOST, .reg = 0x80, .channel = 0xff,
				.counter = 10800};

	(void)state;
	assert_int_equal(fwbus_encode_bootup(&f, 1), FWBUS_OK);
	assert_string_equal(text(&f), "701#00");
	assert_int_equal(fwbus_encode_heartbeat(&f, 1, &hb), FWBUS_OK);
	assert_string_equal(text(&f), "701#0501090000000000");
	assert_int_equal(fwbus_encode_scan(&f, 1, &sc), FWBUS_OK);
	assert_string_equal(text(&f), "181#302A000040420F00");
	assert_int_equal(fwbus_encode_chan(&f, 1, &c0), FWBUS_OK);
	assert_string_equal(text(&f), "281#302A0000C7CFFFFF");
	assert_int_equal(fwbus_encode_chan(&f, 1, &c8), FWBUS_OK);
	assert_string_equal(text(&f), "281#302A085094260000");
	assert_int_equal(fwbus_encode_chan(&f, 1, &c2), FWBUS_OK);
	assert_string_equal(text(&f), "281#302A020200000080");
	assert_int_equal(fwbus_encode_chan(&f, 1, &c3), FWBUS_OK);
	assert_string_equal(text(&f), "281#302A030400000080");
	assert_int_equal(fwbus_encode_emcy(&f, 1, &em), FWBUS_OK);
	assert_string_equal(text(&f), "081#10FF80FF302A0000");
	assert_int_equal(fwbus_encode_nmt(&f, FWBUS_NMT_START, 1), FWBUS_OK);
	assert_string_equal(text(&f), "000#0101");
	assert_int_equal(fwbus_encode_guard(&f, 1), FWBUS_OK);
	assert_string_equal(text(&f), "701#R");
	assert_true(f.id & FWBUS_RTR);
}

static void scan_round_trip_with_extremes(void **state)
{
	static const uint32_t counters[] = {0, 1, 0xffff, 0x10000, 0x7fffffff, 0xffffffff};
	static const uint32_t periods[] = {1, 10000, 1000000, 100000000, 0xffffffff};
	static const uint8_t nodes[] = {1, 2, 64, 127};
	struct fwbus_frame f;
	struct fwbus_msg m;

	(void)state;
	for (size_t n = 0; n < sizeof(nodes); n++)
		for (size_t i = 0; i < sizeof(counters) / sizeof(counters[0]); i++)
			for (size_t j = 0; j < sizeof(periods) / sizeof(periods[0]); j++) {
				struct fwbus_scan s = {.counter = counters[i], .period_us = periods[j]};

				assert_int_equal(fwbus_encode_scan(&f, nodes[n], &s), FWBUS_OK);
				assert_int_equal(f.id, 0x180u + nodes[n]);
				assert_int_equal(f.len, 8);
				assert_int_equal(fwbus_decode(&f, nodes[n], &m), FWBUS_OK);
				assert_int_equal(m.type, FWBUS_SCAN);
				assert_int_equal(m.node, nodes[n]);
				assert_int_equal(m.u.scan.counter, counters[i]);
				assert_int_equal(m.u.scan.period_us, periods[j]);
				/* node 0 decodes any node */
				assert_int_equal(fwbus_decode(&f, 0, &m), FWBUS_OK);
				assert_int_equal(m.node, nodes[n]);
			}
}

static void chan_round_trip_every_status_unit_and_extreme(void **state)
{
	static const int32_t values[] = {INT32_MIN + 1, -2000000000, -12345, -1, 0, 1, 9876,
					 2000000000, INT32_MAX};
	static const uint16_t counters[] = {0, 1, 0x7fff, 0x8000, 0xffff};
	static const uint8_t channels[] = {0, 1, 8, 31, 127, 128, 255};
	struct fwbus_frame f;
	struct fwbus_msg m;

	(void)state;
	for (unsigned st = 0; st <= FWBUS_ST_MASK; st++)
		for (unsigned unit = 0; unit <= FWBUS_UNIT_TEMP; unit++)
			for (unsigned last = 0; last <= 1; last++)
				for (size_t v = 0; v < sizeof(values) / sizeof(values[0]); v++)
					for (size_t c = 0; c < sizeof(counters) / sizeof(counters[0]); c++)
						for (size_t ch = 0; ch < sizeof(channels); ch++) {
							struct fwbus_chan in = {
								.counter = counters[c],
								.channel = channels[ch],
								.status = (uint8_t)st,
								.unit = (uint8_t)unit,
								.last = (uint8_t)last,
								.value = values[v]};

							assert_int_equal(fwbus_encode_chan(&f, 127, &in),
									 FWBUS_OK);
							assert_int_equal(fwbus_decode(&f, 127, &m), FWBUS_OK);
							assert_int_equal(m.type, FWBUS_CHAN);
							assert_int_equal(m.u.chan.counter, in.counter);
							assert_int_equal(m.u.chan.channel, in.channel);
							assert_int_equal(m.u.chan.status, st);
							assert_int_equal(m.u.chan.unit, unit);
							assert_int_equal(m.u.chan.last, last);
							/* with a status there is no value */
							assert_int_equal(m.u.chan.value,
									 st ? FWBUS_NO_VALUE : values[v]);
						}
}

static void chan_refuses_what_it_cannot_carry(void **state)
{
	struct fwbus_frame f;
	struct fwbus_chan c = {.value = FWBUS_NO_VALUE};

	(void)state;
	/* INT32_MIN is the "no value" marker: with no status it cannot be sent */
	assert_int_equal(fwbus_encode_chan(&f, 1, &c), FWBUS_E_FIELD);
	c.value = 0;
	c.status = 0x10;
	assert_int_equal(fwbus_encode_chan(&f, 1, &c), FWBUS_E_FIELD);
	c.status = 0;
	c.unit = 2;
	assert_int_equal(fwbus_encode_chan(&f, 1, &c), FWBUS_E_FIELD);
	c.unit = 0;
	assert_int_equal(fwbus_encode_chan(&f, 0, &c), FWBUS_E_FIELD);
	assert_int_equal(fwbus_encode_chan(&f, 128, &c), FWBUS_E_FIELD);
	assert_int_equal(fwbus_encode_chan(&f, 1, &c), FWBUS_OK);
}

static void heartbeat_emcy_nmt_guard_round_trip(void **state)
{
	static const uint8_t states[] = {FWBUS_STATE_STOPPED, FWBUS_STATE_OPERATIONAL,
					 FWBUS_STATE_PREOP};
	static const uint8_t cmds[] = {FWBUS_NMT_START, FWBUS_NMT_STOP, FWBUS_NMT_PREOP,
				       FWBUS_NMT_RESET_NODE, FWBUS_NMT_RESET_COMM};
	struct fwbus_frame f;
	struct fwbus_msg m;

	(void)state;
	for (size_t s = 0; s < sizeof(states); s++) {
		for (unsigned flags = 0; flags < 256; flags += 17) {
			struct fwbus_heartbeat h = {.state = states[s], .version = 1, .nch = 32,
						    .flags = (uint8_t)flags, .tec = 255, .rec = 128,
						    .dropped = (uint16_t)(0xffff - flags)};
			assert_int_equal(fwbus_encode_heartbeat(&f, 5, &h), FWBUS_OK);
			assert_int_equal(fwbus_decode(&f, 5, &m), FWBUS_OK);
			assert_int_equal(m.type, FWBUS_HEARTBEAT);
			assert_memory_equal(&m.u.hb, &h, sizeof(h));
		}
	}
	assert_int_equal(fwbus_encode_bootup(&f, 127), FWBUS_OK);
	assert_int_equal(fwbus_decode(&f, 127, &m), FWBUS_OK);
	assert_int_equal(m.type, FWBUS_BOOTUP);

	for (unsigned code = 0; code <= 0xffff; code += 0x1111) {
		struct fwbus_emcy e = {.code = (uint16_t)code, .reg = 0xff, .channel = 0xfe,
				       .counter = 0xfffffffe};
		assert_int_equal(fwbus_encode_emcy(&f, 3, &e), FWBUS_OK);
		assert_int_equal(fwbus_decode(&f, 3, &m), FWBUS_OK);
		assert_int_equal(m.type, FWBUS_EMCY);
		assert_memory_equal(&m.u.emcy, &e, sizeof(e));
	}
	for (size_t c = 0; c < sizeof(cmds); c++) {
		for (unsigned node = 0; node <= 127; node += 127) {
			assert_int_equal(fwbus_encode_nmt(&f, cmds[c], (uint8_t)node), FWBUS_OK);
			assert_int_equal(fwbus_decode(&f, 9, &m), node ? FWBUS_E_NODE : FWBUS_OK);
			assert_int_equal(m.type, FWBUS_NMT);
			assert_int_equal(m.u.nmt.cmd, cmds[c]);
			assert_int_equal(m.u.nmt.node, node);
		}
	}
	assert_int_equal(fwbus_encode_nmt(&f, 0x03, 1), FWBUS_E_FIELD);
	assert_int_equal(fwbus_encode_guard(&f, 42), FWBUS_OK);
	assert_int_equal(fwbus_decode(&f, 42, &m), FWBUS_OK);
	assert_int_equal(m.type, FWBUS_GUARD);
	/* CANopen node guarding requests are RTR with a length of 1 too */
	f.len = 1;
	assert_int_equal(fwbus_decode(&f, 42, &m), FWBUS_OK);
}

/* Every length but the right one is refused for each of the bridge's frame types. */
static void wrong_lengths_are_refused(void **state)
{
	struct fwbus_frame f;
	struct fwbus_msg m;
	struct fwbus_scan sc = {.counter = 1, .period_us = 1};
	struct fwbus_chan ch = {.value = 1};
	struct fwbus_emcy em = {0};
	struct fwbus_heartbeat hb = {.state = FWBUS_STATE_OPERATIONAL};

	(void)state;
	for (int type = 0; type < 4; type++) {
		for (uint8_t len = 0; len <= 8; len++) {
			switch (type) {
			case 0:
				fwbus_encode_scan(&f, 1, &sc);
				break;
			case 1:
				fwbus_encode_chan(&f, 1, &ch);
				break;
			case 2:
				fwbus_encode_emcy(&f, 1, &em);
				break;
			default:
				fwbus_encode_heartbeat(&f, 1, &hb);
			}
			f.len = len;
			if (len == 8 || (type == 3 && len == 1))
				continue;
			assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_LEN);
		}
	}
	fwbus_encode_nmt(&f, FWBUS_NMT_START, 1);
	f.len = 3;
	assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_LEN);
	fwbus_encode_guard(&f, 1);
	f.len = 2;
	assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_LEN);
	/* a length beyond 8 is never read */
	fwbus_encode_scan(&f, 1, &sc);
	f.len = 200;
	assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_LEN);
}

static void foreign_and_other_nodes_frames(void **state)
{
	struct fwbus_frame f = {.len = 8};
	struct fwbus_msg m;
	struct fwbus_scan sc = {.counter = 1, .period_us = 1};

	(void)state;
	/* ids this protocol does not use: SYNC, TIME, RPDOs, SDO, node id 0, > 0x7FF */
	static const uint32_t foreign[] = {0x080, 0x100, 0x101, 0x181 - 0x180 + 0x200, 0x301,
					   0x581, 0x601, 0x7e5, 0x180, 0x280, 0x700};
	for (size_t i = 0; i < sizeof(foreign) / sizeof(foreign[0]); i++) {
		f.id = foreign[i];
		assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_FOREIGN);
	}
	f.id = 0x181 | FWBUS_EFF; /* the same number as an extended id is not ours */
	assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_FOREIGN);
	f.id = 0x20000040u | FWBUS_ERR;
	assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_FOREIGN);
	f.id = 0x181 | FWBUS_RTR; /* remote requests only on the heartbeat id */
	assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_FOREIGN);
	/* another node's SCAN: refused, with the node named */
	fwbus_encode_scan(&f, 2, &sc);
	assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_NODE);
	assert_int_equal(m.node, 2);
	assert_int_equal(m.type, FWBUS_SCAN);
	/* bad fields */
	fwbus_encode_scan(&f, 1, &sc);
	memset(f.data + 4, 0, 4); /* period 0 */
	assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_FIELD);
	f.id = 0x701;
	f.len = 8;
	f.data[0] = 0x33; /* no such NMT state */
	assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_FIELD);
	f.len = 1;
	f.data[0] = 0x05; /* a one-byte heartbeat must be the boot-up */
	assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_FIELD);
	f.id = 0x281;
	f.len = 8;
	f.data[3] = 0x20; /* unit 2 is reserved; the frame is still named */
	f.data[2] = 7;
	assert_int_equal(fwbus_decode(&f, 1, &m), FWBUS_E_FIELD);
	assert_int_equal(m.type, FWBUS_CHAN);
	assert_int_equal(m.u.chan.channel, 7);
	assert_string_equal(fwbus_result_name(FWBUS_E_LEN), "wrong length");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(worked_examples_of_the_spec_byte_for_byte),
		cmocka_unit_test(scan_round_trip_with_extremes),
		cmocka_unit_test(chan_round_trip_every_status_unit_and_extreme),
		cmocka_unit_test(chan_refuses_what_it_cannot_carry),
		cmocka_unit_test(heartbeat_emcy_nmt_guard_round_trip),
		cmocka_unit_test(wrong_lengths_are_refused),
		cmocka_unit_test(foreign_and_other_nodes_frames),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
