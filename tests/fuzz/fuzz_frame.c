/*
 * fuzz_frame.c - libFuzzer harness of the host's frame decoder and scan reassembler
 * (drivers/can/can_rx.h) over the shared codec (firmware-io/fw_bus.h). The input is a sequence
 * of frames of 15 bytes: a selector (bits 0-2: SCAN, CHAN, heartbeat, EMCY, NMT, guarding, or
 * the raw id that follows; bit 3: node 2 instead of 1), 4 bytes id with flags, 1 length, 8 data,
 * 1 time step. Properties: no crash, every
 * scan well formed (the configured channels, a value exactly where the status is 0, NaN
 * elsewhere, times that never go back), every frame used or rejected and counted in exactly
 * one rejection counter.
 */
#include "../../drivers/can/can_rx.h"

#include <stdlib.h>
#include <string.h>

#define NCH 9
#define REC 15

static unsigned long long inputs, frames, rejected, scans, events;

static void on_event(void *user, const struct tc_event *ev)
{
	(void)user;
	if (strnlen(ev->text, sizeof(ev->text)) == sizeof(ev->text))
		abort();
	events++;
}

static void take(struct can_rx *rx, double *last_t)
{
	struct tc_scan s;

	while (can_rx_pop(rx, &s)) {
		if (s.n != NCH || s.t < *last_t)
			abort();
		*last_t = s.t;
		for (int i = 0; i < NCH; i++)
			if (s.status[i] ? !isnan(s.v[i]) : !isfinite(s.v[i]))
				abort();
		scans++;
	}
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	static struct can_rx rx;
	struct can_rx_map map = {.node = 1, .nch = NCH, .period_s = 1.0, .fill_max_s = 60};
	struct tc_source_stats st;
	unsigned long long here = 0;
	double t = 0, last_t = -INFINITY;

	inputs++;
	for (int i = 0; i < NCH; i++) {
		map.wire[i] = i;
		map.kind[i] = i < 5 ? TC_CH_STRAIN : TC_CH_TEMPERATURE;
		snprintf(map.name[i], sizeof(map.name[i]), "ch%d", i);
	}
	memset(&st, 0, sizeof(st));
	can_rx_init(&rx, &map, &st, on_event, NULL);
	for (size_t off = 0; off + REC <= size; off += REC) {
		struct tc_frame f;
		uint32_t id;

		static const uint32_t fns[] = {0x180, 0x280, 0x700, 0x080};
		uint8_t sel = data[off];

		memcpy(&id, data + off + 1, 4);
		if ((sel & 7) < 4)
			id = fns[sel & 7] + (sel & 8 ? 2u : 1u);
		else if ((sel & 7) == 4)
			id = 0x000;
		else if ((sel & 7) == 5)
			id = (0x700 + (sel & 8 ? 2u : 1u)) | TC_FRAME_RTR;
		f.id = id & (TC_FRAME_EFF | TC_FRAME_RTR | TC_FRAME_ERR | TC_FRAME_ID_MASK);
		f.len = (uint8_t)(data[off + 5] % 9);
		memcpy(f.data, data + off + 6, 8);
		t += data[off + 14] * 0.05;
		f.t = t;
		take(&rx, &last_t);
		if (can_rx_push(&rx, &f) < 0) {
			rejected++;
			here++;
		}
		frames++;
	}
	take(&rx, &last_t);
	can_rx_flush(&rx, t);
	take(&rx, &last_t);
	if (can_rx_rejected(&rx) != here || rx.st.frames != st.frames)
		abort();
	return 0;
}

__attribute__((destructor)) static void report(void)
{
	fprintf(stderr,
		"fuzz_frame: %llu inputs, %llu frames: %llu rejected and counted, %llu scans, %llu "
		"events\n",
		inputs, frames, rejected, scans, events);
}
