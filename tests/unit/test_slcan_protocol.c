/*
 * test_slcan_protocol.c - slcan lines (drivers/slcan/protocol.h): the examples of the header,
 * frames formatted and parsed back for every kind and length, adapters' timestamps, replies and
 * commands, and the line splitter's resynchronisation after garbage; truncated lines, wrong
 * lengths and bad hex are refused with a reason.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include <string.h>

#include "../../drivers/slcan/protocol.h"

static int parse(const char *line, struct slcan_msg *m)
{
	return slcan_parse_line(line, strlen(line), 0, m);
}

static void the_header_examples(void **state)
{
	struct slcan_msg m;

	(void)state;
	assert_int_equal(parse("", &m), 0);
	assert_int_equal(m.kind, SLCAN_OK);
	assert_int_equal(parse("t123811223344AABBCCDD", &m), 0);
	assert_int_equal(m.kind, SLCAN_FRAME);
	assert_int_equal(m.f.id, 0x123);
	assert_int_equal(m.f.len, 8);
	assert_memory_equal(m.f.data, "\x11\x22\x33\x44\xAA\xBB\xCC\xDD", 8);
	assert_int_equal(parse("t1230", &m), 0);
	assert_int_equal(m.f.len, 0);
	assert_int_equal(parse("t18180000000000000000EA5F", &m), 0);
	assert_int_equal(m.f.id, 0x181);
	assert_true(m.has_ts);
	assert_int_equal(m.ts_ms, 59999);
	assert_int_equal(parse("T1234567820102", &m), 0);
	assert_int_equal(m.f.id, 0x12345678u | TC_FRAME_EFF);
	assert_int_equal(m.f.len, 2);
	assert_int_equal(m.f.data[1], 2);
	assert_int_equal(parse("r7011", &m), 0);
	assert_int_equal(m.f.id, 0x701u | TC_FRAME_RTR);
	assert_int_equal(m.f.len, 1);
	assert_int_equal(parse("R123456780", &m), 0);
	assert_int_equal(m.f.id, 0x12345678u | TC_FRAME_RTR | TC_FRAME_EFF);
	assert_int_equal(parse("z", &m), 0);
	assert_int_equal(m.kind, SLCAN_TX_OK);
	assert_int_equal(parse("Z", &m), 0);
	assert_int_equal(m.kind, SLCAN_TX_OK);
	assert_int_equal(parse("S8", &m), 0);
	assert_int_equal(m.kind, SLCAN_COMMAND);
	assert_int_equal(m.arg, 8);
	assert_int_equal(parse("Z1", &m), 0);
	assert_int_equal(m.kind, SLCAN_COMMAND);
	assert_int_equal(m.arg, 1);
	static const char *const cmds[] = {"O", "L", "C", "V", "N", "F", "s031C"};
	for (size_t i = 0; i < sizeof(cmds) / sizeof(cmds[0]); i++) {
		assert_int_equal(parse(cmds[i], &m), 0);
		assert_int_equal(m.kind, SLCAN_COMMAND);
	}
	static const char *const replies[] = {"V1013", "NA123", "F00"};
	for (size_t i = 0; i < 3; i++) {
		assert_int_equal(parse(replies[i], &m), 0);
		assert_int_equal(m.kind, SLCAN_REPLY);
	}
	assert_int_equal(parse("d1230", &m), 0);
	assert_int_equal(m.kind, SLCAN_FD);
	assert_int_equal(slcan_parse_line("", 0, 1, &m), 0);
	assert_int_equal(m.kind, SLCAN_ERROR);
	/* lower case hex, as some adapters send */
	assert_int_equal(parse("t7ff2abcd", &m), 0);
	assert_int_equal(m.f.id, 0x7ff);
	assert_int_equal(m.f.data[0], 0xab);
}

static void bad_lines_are_refused_with_a_reason(void **state)
{
	static const struct {
		const char *line, *why;
	} bad[] = {
		{"t12", "truncated frame (no id or length)"},
		{"t1239", "length above 8"},
		{"t123A", "length is not a digit 0-8"},
		{"t123211", "truncated data"},
		{"t12311122", "data longer than the length says"},
		{"tX230", "bad hex digit in the id"},
		{"t8000", "standard id above 0x7FF"},
		{"T2000000010", "extended id above 29 bits"},
		{"t1232G011", "bad hex digit in the data"},
		{"t12311G", "bad hex digit in the data"},
		{"t123111XYZW", "bad hex digit in the timestamp"},
		{"S", "bad bit rate command (expected S0-S9)"},
		{"Z7", "bad timestamp command (expected Z0 or Z1)"},
		{"hello", "not an slcan line"},
		{"\x01\x02\x03", "not an slcan line"},
		{"V12", "unknown command or reply"},
	};
	struct slcan_msg m;

	(void)state;
	for (size_t i = 0; i < sizeof(bad) / sizeof(bad[0]); i++) {
		assert_int_equal(parse(bad[i].line, &m), -EINVAL);
		assert_int_equal(m.kind, SLCAN_BAD);
		assert_string_equal(m.why, bad[i].why);
	}
	assert_int_equal(slcan_parse_line("xx", 2, 1, &m), -EINVAL);
}

static void every_frame_kind_and_length_round_trips(void **state)
{
	static const uint32_t ids[] = {0x000, 0x001, 0x181, 0x7ff, 0x0 | TC_FRAME_EFF,
				       0x1fffffff | TC_FRAME_EFF, 0x701 | TC_FRAME_RTR,
				       0x12345678 | TC_FRAME_EFF | TC_FRAME_RTR};
	char line[SLCAN_LINE_MAX];
	struct slcan_msg m;

	(void)state;
	for (size_t i = 0; i < sizeof(ids) / sizeof(ids[0]); i++)
		for (uint8_t len = 0; len <= 8; len++)
			for (long ts = -1; ts <= 59999; ts += 60000) {
				struct tc_frame f = {.id = ids[i], .len = len};
				int n;

				for (int k = 0; k < len; k++)
					f.data[k] = (uint8_t)(0x11 * k + i);
				if (f.id & TC_FRAME_RTR)
					memset(f.data, 0, 8);
				n = slcan_format_frame(line, sizeof(line), &f, ts);
				assert_true(n > 0);
				assert_int_equal(line[n - 1], '\r');
				assert_int_equal(slcan_parse_line(line, (size_t)n - 1, 0, &m), 0);
				assert_int_equal(m.kind, SLCAN_FRAME);
				assert_int_equal(m.f.id, f.id);
				assert_int_equal(m.f.len, f.len);
				assert_memory_equal(m.f.data, f.data, 8);
				assert_int_equal(m.has_ts, ts >= 0);
				if (ts >= 0)
					assert_int_equal(m.ts_ms, (unsigned)(ts % 60000));
			}
	struct tc_frame f = {.id = 0x123, .len = 2, .data = {0xde, 0xad}};
	assert_int_equal(slcan_format_frame(line, sizeof(line), &f, -1), 10);
	assert_string_equal(line, "t1232DEAD\r");
	f.id = TC_FRAME_ERR | 0x40;
	assert_int_equal(slcan_format_frame(line, sizeof(line), &f, -1), -EINVAL);
	f.id = 0x123;
	f.len = 9;
	assert_int_equal(slcan_format_frame(line, sizeof(line), &f, -1), -EINVAL);
}

static void bitrate_codes(void **state)
{
	(void)state;
	assert_int_equal(slcan_bitrate_code(1000000), 8);
	assert_int_equal(slcan_bitrate_code(500000), 6);
	assert_int_equal(slcan_bitrate_code(125000), 4);
	assert_int_equal(slcan_bitrate_code(10000), 0);
	assert_int_equal(slcan_bitrate_code(83333), 9);
	assert_int_equal(slcan_bitrate_code(123456), -EINVAL);
}

/* Feeds text in pieces of `chunk` bytes; returns the lines (kind letter + text) joined by '|'. */
static const char *split_all(const char *text, size_t n, size_t chunk)
{
	static char out[4096];
	struct slcan_splitter sp;
	size_t k = 0;

	memset(&sp, 0, sizeof(sp));
	out[0] = '\0';
	for (size_t off = 0; off < n; off += chunk) {
		size_t len = n - off < chunk ? n - off : chunk, pos = 0;
		enum slcan_split r;

		while ((r = slcan_split(&sp, text + off, len, &pos)) != SLCAN_SPLIT_NONE)
			k += (size_t)snprintf(out + k, sizeof(out) - k, "%c%s|",
					      r == SLCAN_SPLIT_LINE  ? 'L'
					      : r == SLCAN_SPLIT_BEL ? 'B'
								     : 'G',
					      r == SLCAN_SPLIT_OVERLONG ? "" : sp.line);
	}
	return out;
}

static void the_splitter_resynchronises_after_garbage(void **state)
{
	char flood[600];
	char text[800];
	size_t n;

	(void)state;
	/* CR, LF, CR LF, BEL, and lines split across reads */
	const char *s = "t1230\rt1231AA\n\r\aV1013\r";
	for (size_t chunk = 1; chunk <= strlen(s); chunk++)
		assert_string_equal(split_all(s, strlen(s), chunk), "Lt1230|Lt1231AA|L|B|LV1013|");
	/* a flood of noise without a terminator, then a good frame */
	memset(flood, 'x', sizeof(flood));
	n = 0;
	memcpy(text + n, flood, sizeof(flood));
	n += sizeof(flood);
	memcpy(text + n, "\rt1230\r", 7);
	n += 7;
	for (size_t chunk = 1; chunk <= 64; chunk *= 4)
		assert_string_equal(split_all(text, n, chunk), "G|Lt1230|");
	/* binary garbage inside a line is in the line, for the parser to refuse */
	assert_string_equal(split_all("t1\x01" "30\rt1230\r", 12, 3), "Lt1\x01" "30|Lt1230|");
	/* a line of exactly the limit passes; one more character is garbage */
	memset(text, 'a', SLCAN_LINE_MAX);
	text[SLCAN_LINE_MAX] = '\r';
	assert_int_equal(split_all(text, SLCAN_LINE_MAX + 1, 7)[0], 'L');
	memset(text, 'a', SLCAN_LINE_MAX + 1);
	text[SLCAN_LINE_MAX + 1] = '\r';
	assert_string_equal(split_all(text, SLCAN_LINE_MAX + 2, 7), "G|");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(the_header_examples),
		cmocka_unit_test(bad_lines_are_refused_with_a_reason),
		cmocka_unit_test(every_frame_kind_and_length_round_trips),
		cmocka_unit_test(bitrate_codes),
		cmocka_unit_test(the_splitter_resynchronises_after_garbage),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
