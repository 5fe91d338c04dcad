/*
 * slcan/protocol.c - slcan lines: splitting a stream, parsing a line, formatting a frame
 * (protocol.h). Table-free and allocation-free; every malformed line is refused with a reason.
 */
#include "protocol.h"

#include <string.h>

static int hexval(char c)
{
	if (c >= '0' && c <= '9')
		return c - '0';
	if (c >= 'A' && c <= 'F')
		return c - 'A' + 10;
	if (c >= 'a' && c <= 'f')
		return c - 'a' + 10;
	return -1;
}

/* Parses n hex digits at p into *v; -1 on a non-hex character. */
static int hexn(const char *p, int n, uint32_t *v)
{
	uint32_t x = 0;

	for (int i = 0; i < n; i++) {
		int h = hexval(p[i]);
		if (h < 0)
			return -1;
		x = x << 4 | (uint32_t)h;
	}
	*v = x;
	return 0;
}

static int bad(struct slcan_msg *m, const char *why)
{
	m->kind = SLCAN_BAD;
	m->why = why;
	return -EINVAL;
}

static int parse_frame(const char *line, size_t len, struct slcan_msg *m)
{
	int ext = line[0] == 'T' || line[0] == 'R';
	int rtr = line[0] == 'r' || line[0] == 'R';
	int idlen = ext ? 8 : 3;
	size_t base, dlen;
	uint32_t id, v;
	int dlc;

	if (len < (size_t)idlen + 2)
		return bad(m, "truncated frame (no id or length)");
	if (hexn(line + 1, idlen, &id) < 0)
		return bad(m, "bad hex digit in the id");
	if (ext ? id > TC_FRAME_ID_MASK : id > 0x7ff)
		return bad(m, ext ? "extended id above 29 bits" : "standard id above 0x7FF");
	dlc = hexval(line[1 + idlen]);
	if (dlc < 0 || dlc > 9)
		return bad(m, "length is not a digit 0-8");
	if (dlc > 8)
		return bad(m, "length above 8");
	base = (size_t)idlen + 2;
	dlen = rtr ? 0 : (size_t)dlc * 2;
	if (len != base + dlen && len != base + dlen + 4)
		return bad(m, len < base + dlen ? "truncated data"
						: "data longer than the length says");
	memset(&m->f, 0, sizeof(m->f));
	m->f.id = id | (ext ? TC_FRAME_EFF : 0) | (rtr ? TC_FRAME_RTR : 0);
	m->f.len = (uint8_t)dlc;
	for (int i = 0; !rtr && i < dlc; i++) {
		if (hexn(line + base + 2 * (size_t)i, 2, &v) < 0)
			return bad(m, "bad hex digit in the data");
		m->f.data[i] = (uint8_t)v;
	}
	if (len == base + dlen + 4) {
		if (hexn(line + base + dlen, 4, &v) < 0)
			return bad(m, "bad hex digit in the timestamp");
		m->has_ts = 1;
		m->ts_ms = v;
	}
	m->kind = SLCAN_FRAME;
	return 0;
}

static int all_hex(const char *p, size_t n)
{
	for (size_t i = 0; i < n; i++)
		if (hexval(p[i]) < 0)
			return 0;
	return 1;
}

static int parse_command(const char *line, size_t len, struct slcan_msg *m)
{
	char c = line[0];

	m->cmd = c;
	m->arg = -1;
	switch (c) {
	case 'O':
	case 'L':
	case 'C':
	case 'F':
	case 'V':
	case 'N':
	case 'v':
		if (len == 1) {
			m->kind = SLCAN_COMMAND;
			return 0;
		}
		/* replies: Vhhss, vhhss, Nxxxx, Fxx */
		if (((c == 'V' || c == 'v' || c == 'N') && len == 5 && all_hex(line + 1, 4)) ||
		    (c == 'F' && len == 3 && all_hex(line + 1, 2))) {
			m->kind = SLCAN_REPLY;
			return 0;
		}
		return bad(m, "unknown command or reply");
	case 'S':
		if (len == 2 && line[1] >= '0' && line[1] <= '9') {
			m->kind = SLCAN_COMMAND;
			m->arg = line[1] - '0';
			return 0;
		}
		return bad(m, "bad bit rate command (expected S0-S9)");
	case 's':
		if (len == 5 && all_hex(line + 1, 4)) {
			m->kind = SLCAN_COMMAND;
			return 0;
		}
		return bad(m, "bad bit timing command (expected sXXYY)");
	case 'Z':
		if (len == 1) {
			m->kind = SLCAN_TX_OK;
			return 0;
		}
		if (len == 2 && (line[1] == '0' || line[1] == '1')) {
			m->kind = SLCAN_COMMAND;
			m->arg = line[1] - '0';
			return 0;
		}
		return bad(m, "bad timestamp command (expected Z0 or Z1)");
	case 'z':
		if (len == 1) {
			m->kind = SLCAN_TX_OK;
			return 0;
		}
		return bad(m, "unknown command or reply");
	case 'M':
	case 'm':
	case 'P':
	case 'A':
	case 'X':
	case 'W':
	case 'Q':
	case 'U':
		/* acceptance filters and the rarer commands: a host's, not for us to act on */
		m->kind = SLCAN_COMMAND;
		return 0;
	}
	return bad(m, "not an slcan line");
}

int slcan_parse_line(const char *line, size_t len, int is_bel, struct slcan_msg *m)
{
	memset(m, 0, sizeof(*m));
	m->arg = -1;
	if (is_bel) {
		if (len == 0) {
			m->kind = SLCAN_ERROR;
			return 0;
		}
		return bad(m, "garbage before an error reply (BEL)");
	}
	if (len == 0) {
		m->kind = SLCAN_OK;
		return 0;
	}
	switch (line[0]) {
	case 't':
	case 'T':
	case 'r':
	case 'R':
		return parse_frame(line, len, m);
	case 'd':
	case 'D':
	case 'b':
	case 'B':
		m->kind = SLCAN_FD;
		return 0;
	default:
		return parse_command(line, len, m);
	}
}

int slcan_format_frame(char *buf, size_t n, const struct tc_frame *f, long ts)
{
	static const char hex[] = "0123456789ABCDEF";
	int ext = (f->id & TC_FRAME_EFF) != 0, rtr = (f->id & TC_FRAME_RTR) != 0;
	uint32_t id = f->id & TC_FRAME_ID_MASK;
	size_t k = 0;

	if ((f->id & TC_FRAME_ERR) || f->len > 8 || n < SLCAN_LINE_MAX ||
	    (!ext && id > 0x7ff))
		return -EINVAL;
	buf[k++] = ext ? (rtr ? 'R' : 'T') : (rtr ? 'r' : 't');
	for (int s = ext ? 28 : 8; s >= 0; s -= 4)
		buf[k++] = hex[(id >> s) & 0xf];
	buf[k++] = (char)('0' + f->len);
	for (int i = 0; !rtr && i < f->len; i++) {
		buf[k++] = hex[f->data[i] >> 4];
		buf[k++] = hex[f->data[i] & 0xf];
	}
	if (ts >= 0) {
		unsigned v = (unsigned)(ts % 60000);
		for (int s = 12; s >= 0; s -= 4)
			buf[k++] = hex[(v >> s) & 0xf];
	}
	buf[k++] = '\r';
	buf[k] = '\0';
	return (int)k;
}

int slcan_bitrate_code(long bitrate)
{
	static const long rates[] = {10000,  20000,  50000,  100000, 125000,
				     250000, 500000, 800000, 1000000, 83333};

	for (int i = 0; i < (int)TC_ARRAY_SIZE(rates); i++)
		if (rates[i] == bitrate || (i == 9 && bitrate == 83300))
			return i;
	return -EINVAL;
}

enum slcan_split slcan_split(struct slcan_splitter *s, const char *buf, size_t n, size_t *pos)
{
	if (s->handed) { /* the line handed out last time has been read */
		s->len = 0;
		s->handed = 0;
	}
	while (*pos < n) {
		char c = buf[(*pos)++];

		if (c == '\r' || c == '\n' || c == '\a') {
			if (s->overflow) {
				s->overflow = 0;
				s->len = 0;
				return SLCAN_SPLIT_OVERLONG;
			}
			s->line[s->len] = '\0';
			s->handed = 1;
			return c == '\a' ? SLCAN_SPLIT_BEL : SLCAN_SPLIT_LINE;
		}
		if (s->overflow)
			continue;
		if (s->len == SLCAN_LINE_MAX) {
			s->overflow = 1;
			continue;
		}
		s->line[s->len++] = c;
	}
	return SLCAN_SPLIT_NONE;
}
