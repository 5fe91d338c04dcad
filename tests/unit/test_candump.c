/*
 * test_candump.c - can-utils' candump log format (replay/candump.h): every line kind of the
 * header's examples, lines written as candump -l writes them and read back, and each malformed
 * line refused with its reason (truncated lines, wrong lengths, bad hex, bad timestamps).
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include <string.h>

#include "../../replay/candump.h"

static int parse(const char *s, struct candump_line *l)
{
	return candump_parse_line(s, strlen(s), l);
}

static void the_line_kinds(void **state)
{
	struct candump_line l;

	(void)state;
	assert_int_equal(parse("(1436509052.249713) can0 181#302A000040420F00\n", &l), 0);
	assert_int_equal(l.kind, CANDUMP_FRAME);
	assert_int_equal(l.sec, 1436509052);
	assert_int_equal(l.nsec, 249713000);
	assert_int_equal(l.frac_digits, 6);
	assert_string_equal(l.iface, "can0");
	assert_int_equal(l.f.id, 0x181);
	assert_int_equal(l.f.len, 8);
	assert_memory_equal(l.f.data, "\x30\x2A\x00\x00\x40\x42\x0F\x00", 8);

	assert_int_equal(parse("(1436509052.249713) can0 12345678#DEADBEEF", &l), 0);
	assert_int_equal(l.f.id, 0x12345678u | TC_FRAME_EFF);
	assert_int_equal(l.f.len, 4);
	assert_int_equal(parse("(1436509052.249713) can0 701#R", &l), 0);
	assert_int_equal(l.f.id, 0x701u | TC_FRAME_RTR);
	assert_int_equal(l.f.len, 0);
	assert_int_equal(parse("(1436509052.249713) can0 123#R5", &l), 0);
	assert_int_equal(l.f.len, 5);
	assert_int_equal(parse("(1436509052.249713) can0 12345678#r", &l), 0);
	assert_int_equal(l.f.id, 0x12345678u | TC_FRAME_EFF | TC_FRAME_RTR);
	assert_int_equal(parse("(1436509052.249713) can0 123#", &l), 0);
	assert_int_equal(l.f.len, 0);
	assert_int_equal(parse("(1436509052.249713) can0 123#11.22.33", &l), 0);
	assert_int_equal(l.f.len, 3);
	assert_int_equal(l.f.data[2], 0x33);
	assert_int_equal(parse("(1436509052.249713) can0 20000040#0000000000000000", &l), 0);
	assert_int_equal(l.f.id, TC_FRAME_ERR | 0x40u);
	assert_int_equal(parse("(1436509052.249713) can0 123##1112233", &l), 0);
	assert_int_equal(l.kind, CANDUMP_FD);
	assert_int_equal(parse("(1436509052.249713) can0 123###0012345678", &l), 0);
	assert_int_equal(l.kind, CANDUMP_FD);
	assert_int_equal(parse("(1436509052.249713123) vcan0 123#00\r\n", &l), 0);
	assert_int_equal(l.nsec, 249713123);
	assert_int_equal(l.frac_digits, 9);
	assert_int_equal(parse("(1436509052.249713) can0 123#11 R", &l), 0);
	assert_int_equal(l.kind, CANDUMP_FRAME);
	assert_int_equal(parse("(0000000001.000000)  can0   123#1122334455667788_9", &l), 0);
	assert_int_equal(l.f.len, 8);
	assert_int_equal(parse("DROPCOUNT: dropped 3 CAN frames on 'can0' socket (total drops 7)",
			       &l),
			 0);
	assert_int_equal(l.kind, CANDUMP_DROPCOUNT);
	assert_int_equal(l.dropped, 3);
	assert_int_equal(l.total_drops, 7);
	assert_string_equal(l.iface, "can0");
	assert_int_equal(parse("DROPCOUNT: dropped 1 CAN frame on 'vcan1' socket (total drops 1)",
			       &l),
			 0);
	assert_int_equal(l.dropped, 1);
	static const char *const ignored[] = {"", "\n", "# a comment", "can0  123  [2]  11 22",
					      " (1.000000) can0 123#00"};
	for (size_t i = 0; i < sizeof(ignored) / sizeof(ignored[0]); i++) {
		assert_int_equal(parse(ignored[i], &l), 0);
		assert_int_equal(l.kind, CANDUMP_IGNORED);
	}
}

static void malformed_lines_are_refused(void **state)
{
	static const struct {
		const char *line, *why;
	} bad[] = {
		{"(1436509052.24971) can0 123#00", "timestamp: expected 6 or 9 fractional digits"},
		{"(1436509052.2497130) can0 123#00",
		 "timestamp: expected 6 or 9 fractional digits"},
		{"(1436509052.2497131234) can0 123#00",
		 "timestamp: expected 6 or 9 fractional digits"},
		{"(1436509052) can0 123#00", "timestamp: expected (seconds.fraction)"},
		{"(.249713) can0 123#00", "timestamp: expected (seconds.fraction)"},
		{"(1436509052.249713 can0 123#00", "timestamp: expected ')'"},
		{"(1436509052.249713)can0 123#00",
		 "expected a space and the interface after the timestamp"},
		{"(1436509052.249713) can0", "missing frame after the interface"},
		{"(1436509052.249713) ", "missing or overlong interface name"},
		{"(1436509052.249713) can0 12#00", "the id must have 3 (standard) or 8 (extended) hex "
						   "digits"},
		{"(1436509052.249713) can0 1234#00", "the id must have 3 (standard) or 8 (extended) "
						     "hex digits"},
		{"(1436509052.249713) can0 800#00", "standard id above 7FF"},
		{"(1436509052.249713) can0 40000000#00", "extended id with bit 30 or 31 set"},
		{"(1436509052.249713) can0 12G#00", "bad hex digit in the id"},
		{"(1436509052.249713) can0 123#0", "odd number of data digits"},
		{"(1436509052.249713) can0 123#001", "odd number of data digits"},
		{"(1436509052.249713) can0 123#0G", "bad hex digit in the data"},
		{"(1436509052.249713) can0 123#112233445566778899", "more than 8 data bytes"},
		{"(1436509052.249713) can0 123", "no '#' in the frame"},
		{"(1436509052.249713) can0 123#R9", "garbage after a remote request"},
		{"(1436509052.249713) can0 20000040#R", "an error frame cannot be a remote request"},
		{"(1436509052.249713) can0 123#00 extra", "garbage after the frame"},
		{"(1436509052.249713) can0 123#11_9", "bad '_' length code"},
		{"(12345678901234567890.249713) can0 123#00", "timestamp seconds too long"},
		{"DROPCOUNT: something else", "not candump's \"DROPCOUNT: dropped N CAN frames on "
					      "'IF' socket (total drops M)\""},
	};
	struct candump_line l;

	(void)state;
	for (size_t i = 0; i < sizeof(bad) / sizeof(bad[0]); i++) {
		int rc = parse(bad[i].line, &l);
		if (rc != -EINVAL)
			fail_msg("accepted: %s", bad[i].line);
		assert_int_equal(l.kind, CANDUMP_BAD);
		assert_string_equal(l.why, bad[i].why);
	}
	/* a line cut anywhere is refused or ignored, never read beyond its length */
	const char *full = "(1436509052.249713) can0 181#302A000040420F00";
	for (size_t n = 1; n < strlen(full) - 1; n++) {
		char cut[64];
		memcpy(cut, full, n); /* no terminator within n: the parser must stay within n */
		memset(cut + n, '7', sizeof(cut) - n);
		int rc = candump_parse_line(cut, n, &l);
		if (rc == 0)
			assert_true(l.kind == CANDUMP_FRAME && l.f.len < 8);
		else
			assert_int_equal(l.kind, CANDUMP_BAD);
	}
}

static void written_as_candump_writes_and_read_back(void **state)
{
	static const struct {
		struct tc_frame f;
		const char *text;
	} cases[] = {
		{{.id = 0x181, .len = 8, .data = {0x30, 0x2a, 0, 0, 0x40, 0x42, 0x0f, 0}},
		 "(1436509052.249713) can0 181#302A000040420F00\n"},
		{{.id = 0x7, .len = 0}, "(1436509052.249713) can0 007#\n"},
		{{.id = 0x701 | TC_FRAME_RTR}, "(1436509052.249713) can0 701#R\n"},
		{{.id = 0x123 | TC_FRAME_RTR, .len = 5}, "(1436509052.249713) can0 123#R5\n"},
		{{.id = 0x12345678 | TC_FRAME_EFF, .len = 4, .data = {0xde, 0xad, 0xbe, 0xef}},
		 "(1436509052.249713) can0 12345678#DEADBEEF\n"},
		{{.id = 0x1 | TC_FRAME_EFF, .len = 1}, "(1436509052.249713) can0 00000001#00\n"},
		{{.id = TC_FRAME_ERR | 0x40, .len = 8},
		 "(1436509052.249713) can0 20000040#0000000000000000\n"},
	};
	char buf[CANDUMP_LINE_MAX];
	struct candump_line l;

	(void)state;
	for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
		int n = candump_format_line(buf, sizeof(buf), 1436509052, 249713, "can0",
					    &cases[i].f);
		assert_int_equal(n, (int)strlen(cases[i].text));
		assert_string_equal(buf, cases[i].text);
		assert_int_equal(candump_parse_line(buf, (size_t)n, &l), 0);
		assert_int_equal(l.kind, CANDUMP_FRAME);
		assert_int_equal(l.f.id, cases[i].f.id);
		assert_int_equal(l.f.len, cases[i].f.len);
		assert_memory_equal(l.f.data, cases[i].f.data, l.f.id & TC_FRAME_RTR ? 0 : 8);
	}
	/* seconds are zero-padded to 10 digits, as candump -l does */
	assert_true(candump_format_line(buf, sizeof(buf), 5, 7, "vcan0", &cases[1].f) > 0);
	assert_string_equal(buf, "(0000000005.000007) vcan0 007#\n");
	struct tc_frame big = {.id = 1, .len = 9};
	assert_int_equal(candump_format_line(buf, sizeof(buf), 0, 0, "can0", &big), -EINVAL);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(the_line_kinds),
		cmocka_unit_test(malformed_lines_are_refused),
		cmocka_unit_test(written_as_candump_writes_and_read_back),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
