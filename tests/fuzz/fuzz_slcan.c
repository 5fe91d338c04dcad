/*
 * fuzz_slcan.c - libFuzzer harness of the slcan line splitter and parser
 * (drivers/slcan/protocol.h). Properties: no crash, no read beyond the input, every line either
 * accepted or refused with a reason and counted, every accepted frame formatted and parsed back
 * to itself, all input consumed.
 */
#include "../../drivers/slcan/protocol.h"

#include <stdlib.h>
#include <string.h>

static unsigned long long inputs, lines, accepted, frames, rejected, overlong;

static void check_round_trip(const struct slcan_msg *m)
{
	char buf[SLCAN_LINE_MAX];
	struct slcan_msg back;
	int n = slcan_format_frame(buf, sizeof(buf), &m->f, m->has_ts ? (long)m->ts_ms : -1);

	if (n < 2 || slcan_parse_line(buf, (size_t)n - 1, 0, &back) != 0 ||
	    back.kind != SLCAN_FRAME || back.f.id != m->f.id || back.f.len != m->f.len ||
	    memcmp(back.f.data, m->f.data, 8) != 0 || back.has_ts != m->has_ts ||
	    (m->has_ts && back.ts_ms != m->ts_ms % 60000))
		abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	struct slcan_splitter sp;
	enum slcan_split r;
	size_t pos = 0;

	memset(&sp, 0, sizeof(sp));
	inputs++;
	while ((r = slcan_split(&sp, (const char *)data, size, &pos)) != SLCAN_SPLIT_NONE) {
		struct slcan_msg m;

		lines++;
		if (r == SLCAN_SPLIT_OVERLONG) {
			overlong++;
			rejected++;
			continue;
		}
		if (sp.len > SLCAN_LINE_MAX)
			abort();
		if (slcan_parse_line(sp.line, sp.len, r == SLCAN_SPLIT_BEL, &m) < 0) {
			if (m.kind != SLCAN_BAD || !m.why)
				abort();
			rejected++;
			continue;
		}
		accepted++;
		if (m.kind == SLCAN_FRAME) {
			frames++;
			check_round_trip(&m);
		}
	}
	if (pos != size)
		abort();
	return 0;
}

__attribute__((destructor)) static void report(void)
{
	fprintf(stderr,
		"fuzz_slcan: %llu inputs, %llu lines: %llu accepted (%llu frames), %llu rejected "
		"and counted (%llu overlong)\n",
		inputs, lines, accepted, frames, rejected, overlong);
}
