/*
 * replay_candump.c - can-utils' candump log format, byte by byte (candump.h): the line parser
 * and the writer. No allocation and no device logic (that is replay_candump_src.c).
 */
#include "candump.h"

#include <stdio.h>
#include <string.h>

/* ---- the line parser ---------------------------------------------------------------------- */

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

static int is_space(char c)
{
	return c == ' ' || c == '\t';
}

static int bad(struct candump_line *o, const char *why)
{
	o->kind = CANDUMP_BAD;
	o->why = why;
	return -EINVAL;
}

static int parse_dropcount(const char *s, size_t len, struct candump_line *o)
{
	char buf[256], iface[64];
	unsigned dropped, total;
	int n = 0;

	if (len >= sizeof(buf))
		return bad(o, "DROPCOUNT line too long");
	memcpy(buf, s, len);
	buf[len] = '\0';
	if (memchr(buf, '\0', len))
		return bad(o, "NUL in a DROPCOUNT line");
	if (sscanf(buf, "DROPCOUNT: dropped %u CAN frame%*[s] on '%63[^']' socket (total drops %u)%n",
		   &dropped, iface, &total, &n) != 3 &&
	    sscanf(buf, "DROPCOUNT: dropped %u CAN frame on '%63[^']' socket (total drops %u)%n",
		   &dropped, iface, &total, &n) != 3)
		return bad(o, "not candump's \"DROPCOUNT: dropped N CAN frames on 'IF' socket "
			      "(total drops M)\"");
	o->kind = CANDUMP_DROPCOUNT;
	o->dropped = dropped;
	o->total_drops = total;
	tc_strlcpy(o->iface, iface, sizeof(o->iface));
	return 0;
}

/* The frame token "ID#DATA" of length n. */
static int parse_frame(const char *s, size_t n, struct candump_line *o)
{
	size_t idlen = 0, p;
	uint32_t id = 0;
	int nbytes = 0;

	while (idlen < n && s[idlen] != '#')
		idlen++;
	if (idlen == n)
		return bad(o, "no '#' in the frame");
	if (idlen != 3 && idlen != 8)
		return bad(o, "the id must have 3 (standard) or 8 (extended) hex digits");
	for (size_t i = 0; i < idlen; i++) {
		int h = hexval(s[i]);
		if (h < 0)
			return bad(o, "bad hex digit in the id");
		id = id << 4 | (uint32_t)h;
	}
	p = idlen + 1;
	if (p < n && s[p] == '#') {
		o->kind = CANDUMP_FD;
		return 0;
	}
	memset(&o->f, 0, sizeof(o->f));
	if (idlen == 3) {
		if (id > 0x7ff)
			return bad(o, "standard id above 7FF");
		o->f.id = id;
	} else if (id & 0xc0000000u) {
		return bad(o, "extended id with bit 30 or 31 set");
	} else if (id & TC_FRAME_ERR) {
		o->f.id = TC_FRAME_ERR | (id & TC_FRAME_ID_MASK);
	} else {
		o->f.id = id | TC_FRAME_EFF;
	}
	if (p < n && (s[p] == 'R' || s[p] == 'r')) {
		if (o->f.id & TC_FRAME_ERR)
			return bad(o, "an error frame cannot be a remote request");
		o->f.id |= TC_FRAME_RTR;
		p++;
		if (p < n && s[p] >= '0' && s[p] <= '8')
			o->f.len = (uint8_t)(s[p++] - '0');
		if (p != n)
			return bad(o, "garbage after a remote request");
		o->kind = CANDUMP_FRAME;
		return 0;
	}
	while (p < n) {
		int hi, lo;

		if (s[p] == '.') {
			p++;
			continue;
		}
		if (s[p] == '_') { /* len8_dlc: "_9".."_F" after 8 bytes */
			if (nbytes == 8 && p + 2 == n && hexval(s[p + 1]) > 8)
				break;
			return bad(o, "bad '_' length code");
		}
		if (p + 1 >= n)
			return bad(o, "odd number of data digits");
		hi = hexval(s[p]);
		lo = hexval(s[p + 1]);
		if (hi < 0 || lo < 0)
			return bad(o, "bad hex digit in the data");
		if (nbytes == 8)
			return bad(o, "more than 8 data bytes");
		o->f.data[nbytes++] = (uint8_t)(hi << 4 | lo);
		p += 2;
	}
	o->f.len = (uint8_t)nbytes;
	o->kind = CANDUMP_FRAME;
	return 0;
}

int candump_parse_line(const char *s, size_t len, struct candump_line *o)
{
	size_t p = 1, q, digits;
	int64_t sec = 0;
	int32_t frac = 0;
	int rc;

	memset(o, 0, sizeof(*o));
	while (len && (s[len - 1] == '\n' || s[len - 1] == '\r'))
		len--;
	if (len == 0 || s[0] != '(') {
		if (len >= 10 && memcmp(s, "DROPCOUNT:", 10) == 0)
			return parse_dropcount(s, len, o);
		o->kind = CANDUMP_IGNORED;
		return 0;
	}
	for (digits = 0; p < len && s[p] >= '0' && s[p] <= '9'; p++, digits++) {
		if (digits == 18)
			return bad(o, "timestamp seconds too long");
		sec = sec * 10 + (s[p] - '0');
	}
	if (!digits || p >= len || s[p] != '.')
		return bad(o, "timestamp: expected (seconds.fraction)");
	p++;
	for (digits = 0; p < len && s[p] >= '0' && s[p] <= '9'; p++, digits++) {
		if (digits == 9)
			return bad(o, "timestamp: expected 6 or 9 fractional digits");
		frac = frac * 10 + (s[p] - '0');
	}
	if (digits != 6 && digits != 9)
		return bad(o, "timestamp: expected 6 or 9 fractional digits");
	if (p >= len || s[p] != ')')
		return bad(o, "timestamp: expected ')'");
	o->sec = sec;
	o->nsec = digits == 6 ? frac * 1000 : frac;
	o->frac_digits = (int)digits;
	p++;
	if (p >= len || !is_space(s[p]))
		return bad(o, "expected a space and the interface after the timestamp");
	while (p < len && is_space(s[p]))
		p++;
	for (q = p; q < len && !is_space(s[q]); q++)
		;
	if (q == p || q - p >= sizeof(o->iface))
		return bad(o, "missing or overlong interface name");
	memcpy(o->iface, s + p, q - p);
	o->iface[q - p] = '\0';
	if (memchr(o->iface, '#', q - p) || memchr(o->iface, '\0', q - p))
		return bad(o, "missing interface name");
	p = q;
	while (p < len && is_space(s[p]))
		p++;
	for (q = p; q < len && !is_space(s[q]); q++)
		;
	if (q == p)
		return bad(o, "missing frame after the interface");
	rc = parse_frame(s + p, q - p, o);
	if (rc < 0)
		return rc;
	/* optional direction flag of candump -x ("T" or "R"), nothing else */
	while (q < len && is_space(s[q]))
		q++;
	if (q < len && (s[q] == 'T' || s[q] == 'R') && (q + 1 == len || is_space(s[q + 1])))
		q++;
	while (q < len && is_space(s[q]))
		q++;
	if (q != len)
		return bad(o, "garbage after the frame");
	return 0;
}

int candump_format_line(char *buf, size_t n, int64_t sec, int32_t usec, const char *iface,
			const struct tc_frame *f)
{
	char frame[40];
	size_t k;
	int w;

	if (f->len > 8 || n < CANDUMP_LINE_MAX)
		return -EINVAL;
	if (f->id & TC_FRAME_ERR)
		w = snprintf(frame, sizeof(frame), "%08X#",
			     (unsigned)((f->id & TC_FRAME_ID_MASK) | TC_FRAME_ERR));
	else if (f->id & TC_FRAME_EFF)
		w = snprintf(frame, sizeof(frame), "%08X#", (unsigned)(f->id & TC_FRAME_ID_MASK));
	else
		w = snprintf(frame, sizeof(frame), "%03X#", (unsigned)(f->id & 0x7ff));
	k = (size_t)w;
	if (f->id & TC_FRAME_RTR) {
		frame[k++] = 'R';
		if (f->len)
			frame[k++] = (char)('0' + f->len);
		frame[k] = '\0';
	} else {
		for (int i = 0; i < f->len; i++, k += 2)
			snprintf(frame + k, sizeof(frame) - k, "%02X", f->data[i]);
	}
	w = snprintf(buf, n, "(%010lld.%06d) %s %s\n", (long long)sec, (int)usec, iface, frame);
	return w > 0 && (size_t)w < n ? w : -EINVAL;
}
