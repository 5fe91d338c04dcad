/*
 * fuzz_candump.c - libFuzzer harness of the candump log line parser (replay/candump.h).
 * Properties: no crash, no read beyond a line, every line a frame, a DROPCOUNT, an FD frame, an
 * ignored line or a refusal with a reason (counted), every frame written back as candump writes
 * it and parsed back to itself.
 */
#include "../../replay/candump.h"

#include <stdlib.h>
#include <string.h>

static unsigned long long inputs, lines, frames, dropcounts, fd, ignored, rejected;

static void check_round_trip(const struct candump_line *l)
{
	char buf[CANDUMP_LINE_MAX];
	struct candump_line back;
	int n = candump_format_line(buf, sizeof(buf), l->sec, l->nsec / 1000, l->iface, &l->f);

	if (n <= 0 || candump_parse_line(buf, (size_t)n, &back) != 0 ||
	    back.kind != CANDUMP_FRAME || back.f.id != l->f.id || back.f.len != l->f.len ||
	    memcmp(back.f.data, l->f.data, (l->f.id & TC_FRAME_RTR) ? 0 : l->f.len) != 0 ||
	    back.sec != l->sec || back.nsec != l->nsec / 1000 * 1000 ||
	    strcmp(back.iface, l->iface) != 0)
		abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	const char *s = (const char *)data;
	size_t start = 0;

	inputs++;
	while (start < size) {
		const char *nl = memchr(s + start, '\n', size - start);
		size_t end = nl ? (size_t)(nl - s) + 1 : size;
		/* a copy of exactly the line, so that ASan catches any read beyond it */
		char *line = malloc(end - start ? end - start : 1);
		struct candump_line l;
		int rc;

		memcpy(line, s + start, end - start);
		rc = candump_parse_line(line, end - start, &l);
		free(line);
		lines++;
		start = end;
		if (rc < 0) {
			if (l.kind != CANDUMP_BAD || !l.why)
				abort();
			rejected++;
			continue;
		}
		switch (l.kind) {
		case CANDUMP_FRAME:
			frames++;
			if (l.f.len > 8)
				abort();
			check_round_trip(&l);
			break;
		case CANDUMP_DROPCOUNT:
			dropcounts++;
			break;
		case CANDUMP_FD:
			fd++;
			break;
		case CANDUMP_IGNORED:
			ignored++;
			break;
		default:
			abort();
		}
	}
	return 0;
}

__attribute__((destructor)) static void report(void)
{
	fprintf(stderr,
		"fuzz_candump: %llu inputs, %llu lines: %llu frames, %llu DROPCOUNT, %llu CAN FD "
		"skipped, %llu ignored, %llu rejected and counted\n",
		inputs, lines, frames, dropcounts, fd, ignored, rejected);
}
