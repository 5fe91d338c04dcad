/*
 * chamber_modbus/api.c - a chamber run by a temperature controller on Modbus RTU (RS-485) or
 * Modbus TCP, through libmodbus. The register map is a preset of protocol.c (Watlow F4T and F4,
 * Eurotherm 3200, Omron E5CC) with any register overridden from rig.chamber.modbus. Every
 * transaction has a response timeout and is retried (a TCP link reconnected first); every set
 * point written is read back from the controller and compared.
 *
 * This driver only moves values. What set point may be written at all (limits, rate), what a
 * plausible reading is, and what to do when the controller is lost is the ramp controller's
 * business (app/app_ramp.c), in one place.
 *
 *   chamber = {
 *     driver = "modbus";
 *     modbus = {
 *       preset = "watlow-f4t";       # watlow-f4t | watlow-f4 | eurotherm-3000 | omron-e5cc
 *       transport = "tcp";           # tcp | rtu
 *       host = "192.168.10.20"; port = 502;          # tcp
 *       device = "/dev/ttyUSB0"; baud = 9600; parity = "N"; data_bits = 8; stop_bits = 1;
 *       unit = 1;                    # slave address
 *       timeout_s = 0.5; retries = 2;
 *       word_order = "CDAB";         # of floats: ABCD|CDAB|BADC|DCBA (high-low|low-high)
 *       decimals = 1;                # scaled presets: implied decimals of temperatures
 *       registers = { pv = { address = 2820; type = "float32"; scale = 1.0; input = false; }; };
 *     };
 *   };
 */
#include "../drivers.h"
#include "protocol.h"

#include <modbus/modbus.h>
#include <stdlib.h>
#include <string.h>

struct chmb {
	modbus_t *mb;
	struct tc_mb_map map;
	char where[384]; /* "modbus tcp 127.0.0.1:502 unit 1 (watlow-f4t)" */
	int tcp, retries;
	double timeout_s;
	double readback_t, readback_C; /* the readback that followed the last write */
	uint64_t transactions, failed, retried;
};

/* ---- configuration ------------------------------------------------------------------------ */

static const char *const reg_names[] = {"setpoint", "readback", "pv",	 "output",
					"output_cool", "sp_lo",	   "sp_hi",	 NULL};

static struct tc_mb_reg *map_reg(struct tc_mb_map *m, int i)
{
	struct tc_mb_reg *regs[] = {&m->setpoint, &m->readback, &m->pv,	   &m->output,
				    &m->output_cool, &m->sp_lo,	  &m->sp_hi};
	return regs[i];
}

static int parse_reg(const struct tc_cfg_ctx *cx, const config_setting_t *g, struct tc_mb_reg *r)
{
	static const char *const known[] = {"address", "type", "scale", "input", NULL};
	static const char *const types[] = {"int16", "uint16", "int32", "float32", NULL};
	const config_setting_t *in;
	char where[512];
	double addr;
	int type = (int)r->type;

	if (!config_setting_is_group(g))
		return tc_err(-EINVAL, "%s: expected a group { address = ...; type = ...; }",
			      tc_cfg_where(cx, g, where, sizeof(where)));
	int rc = tc_cfg_only(cx, g, known);
	if (rc < 0)
		return rc;
	if ((rc = tc_cfg_number(cx, g, "address", r->addr < 0, r->addr, -1, 65535,
				"(zero-based register address, -1: none)", &addr)) < 0)
		return rc;
	if (addr != (int)addr)
		return tc_err(-EINVAL, "%s: expected a whole register address",
			      tc_cfg_where(cx, config_setting_get_member(g, "address"), where,
					   sizeof(where)));
	r->addr = (int)addr;
	if ((rc = tc_cfg_choice(cx, g, "type", 0, tc_mb_type_name(r->type), types, &type)) < 0)
		return rc;
	r->type = (enum tc_mb_type)type;
	if ((rc = tc_cfg_number(cx, g, "scale", 0, r->type == TC_MB_FLOAT32 ? 1.0 : r->scale,
				-1e6, 1e6, "(engineering value = raw x scale)", &r->scale)) < 0)
		return rc;
	if (r->scale == 0)
		return tc_err(-EINVAL, "%s: expected a non-zero scale",
			      tc_cfg_where(cx, config_setting_get_member(g, "scale"), where,
					   sizeof(where)));
	in = config_setting_get_member(g, "input");
	if (in) {
		if (config_setting_type(in) != CONFIG_TYPE_BOOL)
			return tc_err(-EINVAL, "%s: expected true (input register, function 04) or "
					       "false (holding register, function 03)",
				      tc_cfg_where(cx, in, where, sizeof(where)));
		r->input = config_setting_get_bool(in);
	}
	return 0;
}

struct mb_opts {
	int tcp;
	char host[128], device[128];
	double port, baud, data_bits, stop_bits, unit;
	char parity;
};

static int parse_modbus(const struct tc_cfg_ctx *cx, const config_setting_t *g, struct chmb *d,
			struct mb_opts *o)
{
	static const char *const known[] = {
		"preset",    "transport", "host",	"port",	     "device",	"baud",
		"parity",    "data_bits", "stop_bits", "unit",	     "timeout_s", "retries",
		"word_order", "decimals", "registers", NULL};
	static const char *const transports[] = {"tcp", "rtu", NULL};
	static const char *const parities[] = {"N", "E", "O", NULL};
	static const char *const orders[] = {"ABCD",	 "CDAB",     "BADC", "DCBA",
					     "high-low", "low-high", NULL};
	const config_setting_t *regs, *s;
	char preset[32], where[512], list[256] = "";
	const struct tc_mb_map *p;
	double retries, decimals;
	int tr, par, ord, rc;
	size_t len = 0;

#define TRY(x)                                                                                     \
	do {                                                                                       \
		if ((rc = (x)) < 0)                                                                \
			return rc;                                                                 \
	} while (0)
	TRY(tc_cfg_only(cx, g, known));
	for (int i = 0; i < tc_mb_preset_count(); i++)
		len += (size_t)snprintf(list + len, sizeof(list) - len, "%s\"%s\"", i ? ", " : "",
					tc_mb_preset(i)->name);
	TRY(tc_cfg_string(cx, g, "preset", 1, "", preset, sizeof(preset)));
	p = tc_mb_preset_find(preset);
	if (!p)
		return tc_err(-EINVAL, "%s: unknown controller preset \"%s\" (expected one of %s)",
			      tc_cfg_where(cx, config_setting_get_member(g, "preset"), where,
					   sizeof(where)),
			      preset, list);
	d->map = *p;
	TRY(tc_cfg_choice(cx, g, "transport", 0, "tcp", transports, &tr));
	o->tcp = d->tcp = tr == 0;
	TRY(tc_cfg_string(cx, g, "host", 0, "127.0.0.1", o->host, sizeof(o->host)));
	TRY(tc_cfg_number(cx, g, "port", 0, 502, 1, 65535, "(TCP port)", &o->port));
	TRY(tc_cfg_string(cx, g, "device", !o->tcp, "", o->device, sizeof(o->device)));
	TRY(tc_cfg_number(cx, g, "baud", 0, 9600, 300, 4000000, "baud", &o->baud));
	TRY(tc_cfg_choice(cx, g, "parity", 0, "N", parities, &par));
	o->parity = parities[par][0];
	TRY(tc_cfg_number(cx, g, "data_bits", 0, 8, 5, 8, "bits", &o->data_bits));
	TRY(tc_cfg_number(cx, g, "stop_bits", 0, 1, 1, 2, "bits", &o->stop_bits));
	TRY(tc_cfg_number(cx, g, "unit", 0, 1, 0, 255, "(Modbus slave address)", &o->unit));
	TRY(tc_cfg_number(cx, g, "timeout_s", 0, 0.5, 0.005, 30, "s", &d->timeout_s));
	TRY(tc_cfg_number(cx, g, "retries", 0, 2, 0, 10, "(extra attempts per transaction)",
			  &retries));
	d->retries = (int)retries;
	TRY(tc_cfg_choice(cx, g, "word_order", 0, tc_mb_order_name(d->map.order), orders, &ord));
	d->map.order = ord == 4 ? TC_MB_ABCD : ord == 5 ? TC_MB_CDAB : (enum tc_mb_order)ord;
	s = config_setting_get_member(g, "decimals");
	if (s) {
		TRY(tc_cfg_number(cx, g, "decimals", 1, 1, 0, 4, "(implied decimals)", &decimals));
		if (decimals != (int)decimals)
			return tc_err(-EINVAL, "%s: expected a whole number of decimals",
				      tc_cfg_where(cx, s, where, sizeof(where)));
		/* the temperatures; outputs keep their own scale */
		struct tc_mb_reg *t[] = {&d->map.setpoint, &d->map.readback, &d->map.pv,
					 &d->map.sp_lo, &d->map.sp_hi};
		for (size_t i = 0; i < TC_ARRAY_SIZE(t); i++)
			if (t[i]->type != TC_MB_FLOAT32)
				t[i]->scale = pow(10.0, -decimals);
	}
	regs = config_setting_get_member(g, "registers");
	if (regs) {
		if (!config_setting_is_group(regs))
			return tc_err(-EINVAL, "%s: expected a group { pv = { address = ...; }; }",
				      tc_cfg_where(cx, regs, where, sizeof(where)));
		TRY(tc_cfg_only(cx, regs, reg_names));
		for (int i = 0; reg_names[i]; i++) {
			s = config_setting_get_member(regs, reg_names[i]);
			if (s)
				TRY(parse_reg(cx, s, map_reg(&d->map, i)));
		}
	}
	if (d->map.setpoint.addr < 0 || d->map.readback.addr < 0 || d->map.pv.addr < 0)
		return tc_err(-EINVAL, "%s: the register map needs a setpoint, a readback and a pv "
				       "register",
			      tc_cfg_where(cx, g, where, sizeof(where)));
#undef TRY
	return 0;
}

/* ---- transactions ------------------------------------------------------------------------- */

static void reconnect(struct chmb *d)
{
	if (d->tcp) {
		modbus_close(d->mb);
		modbus_connect(d->mb);
	} else {
		modbus_flush(d->mb);
	}
}

/* Reads one value, with retries. */
static int read_value(struct chmb *d, const struct tc_mb_reg *r, const char *what, double *out)
{
	uint16_t regs[2];
	int n = tc_mb_words(r->type), rc = -1, err = 0;

	for (int attempt = 0; attempt <= d->retries; attempt++) {
		if (attempt) {
			d->retried++;
			reconnect(d);
		}
		d->transactions++;
		rc = r->input ? modbus_read_input_registers(d->mb, r->addr, n, regs)
			      : modbus_read_registers(d->mb, r->addr, n, regs);
		if (rc == n)
			break;
		err = errno;
	}
	if (rc != n) {
		d->failed++;
		return tc_err(-EIO, "%s: no valid answer reading the %s (register %d) after %d "
				    "attempts: %s",
			      d->where, what, r->addr, d->retries + 1, modbus_strerror(err));
	}
	if (tc_mb_decode(r, d->map.order, regs, out) < 0)
		return tc_err(-ERANGE, "%s: the %s (register %d) is not a number (0x%04x 0x%04x)",
			      d->where, what, r->addr, regs[0], n > 1 ? regs[1] : 0);
	return 0;
}

static int write_words(struct chmb *d, int addr, int n, const uint16_t *regs, const char *what)
{
	int rc = -1, err = 0;

	for (int attempt = 0; attempt <= d->retries; attempt++) {
		if (attempt) {
			d->retried++;
			reconnect(d);
		}
		d->transactions++;
		rc = n == 1 ? modbus_write_register(d->mb, addr, regs[0])
			    : modbus_write_registers(d->mb, addr, n, regs);
		if (rc == (n == 1 ? 1 : n))
			return 0;
		err = errno;
	}
	d->failed++;
	return tc_err(-EIO, "%s: no valid answer writing the %s (register %d) after %d attempts: %s",
		      d->where, what, addr, d->retries + 1, modbus_strerror(err));
}

static int write_value(struct chmb *d, const struct tc_mb_reg *r, double v, const char *what)
{
	uint16_t regs[2];

	if (tc_mb_encode(r, d->map.order, v, regs) < 0)
		return tc_err(-ERANGE, "%s: %g does not fit the %s register %d (%s, scale %g)",
			      d->where, v, what, r->addr, tc_mb_type_name(r->type), r->scale);
	return write_words(d, r->addr, tc_mb_words(r->type), regs, what);
}

/* ---- the chamber -------------------------------------------------------------------------- */

static void chmb_close(struct tc_chamber *ch)
{
	struct chmb *d = ch->priv;

	if (!d)
		return;
	tc_debug("%s: %llu transactions, %llu retried, %llu failed", d->where,
		 (unsigned long long)d->transactions, (unsigned long long)d->retried,
		 (unsigned long long)d->failed);
	if (d->mb) {
		modbus_close(d->mb);
		modbus_free(d->mb);
	}
	free(d);
	ch->priv = NULL;
}

/* The controller's own set point limits must hold the whole program: otherwise it would clamp
 * the set points and every readback would disagree with what was written. */
static int check_controller_limits(struct chmb *d, const struct tc_config *cfg)
{
	double lo, hi, p_lo = cfg->program.final_C, p_hi = cfg->program.initial_C;
	int rc;

	if (d->map.sp_lo.addr < 0 || d->map.sp_hi.addr < 0)
		return 0;
	if ((rc = read_value(d, &d->map.sp_lo, "set point low limit", &lo)) < 0 ||
	    (rc = read_value(d, &d->map.sp_hi, "set point high limit", &hi)) < 0)
		return rc;
	if (p_lo < lo || p_hi > hi)
		return tc_err(-EINVAL,
			      "%s: the controller's own set point limits [%g, %g] °C (registers "
			      "%d, %d) do not hold the program's %g to %g °C; widen them on the "
			      "controller",
			      d->where, lo, hi, d->map.sp_lo.addr, d->map.sp_hi.addr, p_hi, p_lo);
	if (cfg->chamber.min_C < lo || cfg->chamber.max_C > hi)
		tc_warn("%s: rig.chamber limits [%g, %g] °C are wider than the controller's own "
			"[%g, %g] °C",
			d->where, cfg->chamber.min_C, cfg->chamber.max_C, lo, hi);
	return 0;
}

static int chmb_open(struct tc_chamber *ch, const struct tc_config *cfg)
{
	const config_setting_t *g = config_lookup(cfg->tree, "rig.chamber.modbus");
	struct tc_cfg_ctx cx = {.label = cfg->path};
	struct mb_opts o;
	struct chmb *d;
	double pv, sp;
	char port[16];
	int rc;

	if (!g) {
		const config_setting_t *c = config_lookup(cfg->tree, "rig.chamber");
		char where[512];
		return tc_err(-EINVAL, "%s: driver \"modbus\" needs a group modbus = { preset = "
				       "...; transport = ...; }",
			      tc_cfg_where(&cx, c, where, sizeof(where)));
	}
	d = calloc(1, sizeof(*d));
	if (!d)
		return tc_err(-ENOMEM, "chamber_modbus: out of memory");
	memset(&o, 0, sizeof(o));
	ch->priv = d;
	d->readback_t = NAN;
	rc = parse_modbus(&cx, g, d, &o);
	if (rc < 0)
		goto fail;
	if (o.tcp) {
		snprintf(port, sizeof(port), "%d", (int)o.port);
		snprintf(d->where, sizeof(d->where), "modbus tcp %s:%s unit %d (%s)", o.host, port,
			 (int)o.unit, d->map.name);
		d->mb = modbus_new_tcp_pi(o.host, port);
	} else {
		snprintf(d->where, sizeof(d->where), "modbus rtu %s %d %d%c%d unit %d (%s)",
			 o.device, (int)o.baud, (int)o.data_bits, o.parity, (int)o.stop_bits,
			 (int)o.unit, d->map.name);
		d->mb = modbus_new_rtu(o.device, (int)o.baud, o.parity, (int)o.data_bits,
				       (int)o.stop_bits);
	}
	if (!d->mb) {
		rc = tc_err(-EINVAL, "%s: %s", d->where, modbus_strerror(errno));
		goto fail;
	}
	modbus_set_slave(d->mb, (int)o.unit);
	modbus_set_response_timeout(d->mb, (uint32_t)d->timeout_s,
				    (uint32_t)((d->timeout_s - (uint32_t)d->timeout_s) * 1e6));
	if (modbus_connect(d->mb) < 0) {
		rc = tc_err(-EIO, "%s: cannot connect: %s", d->where, modbus_strerror(errno));
		goto fail;
	}
	for (int i = 0; i < d->map.ninit; i++) {
		uint16_t v = d->map.init[i].value;
		if ((rc = write_words(d, d->map.init[i].addr, 1, &v, d->map.init[i].why)) < 0)
			goto fail;
	}
	/* A controller that does not answer now is not there, and one without the registers of
	 * its map is not the controller configured: refuse to start the test. */
	if ((rc = read_value(d, &d->map.pv, "process value", &pv)) < 0 ||
	    (rc = read_value(d, &d->map.readback, "set point readback", &sp)) < 0 ||
	    (rc = check_controller_limits(d, cfg)) < 0)
		goto fail;
	tc_info("%s: connected, air %.2f °C, set point %.2f °C", d->where, pv, sp);
	return 0;
fail:
	chmb_close(ch);
	return rc;
}

static int chmb_write_setpoint(struct tc_chamber *ch, double t, double sp)
{
	struct chmb *d = ch->priv;
	double rb, tol;
	int rc;

	d->readback_t = NAN;
	if ((rc = write_value(d, &d->map.setpoint, sp, "set point")) < 0 ||
	    (rc = read_value(d, &d->map.readback, "set point readback", &rb)) < 0)
		return rc;
	d->readback_t = t;
	d->readback_C = rb;
	tol = tc_mb_resolution(&d->map.setpoint) / 2 + tc_mb_resolution(&d->map.readback) / 2 +
	      1e-4 + 1e-6 * fabs(sp);
	if (fabs(rb - sp) > tol)
		return tc_err(-EBADMSG, "%s: the controller reads back a set point of %g °C "
					"(register %d) after %g °C was written",
			      d->where, rb, d->map.readback.addr, sp);
	return 0;
}

static int chmb_read(struct tc_chamber *ch, double t, struct tc_chamber_reading *r)
{
	struct chmb *d = ch->priv;
	double out = NAN, cool = 0;
	int rc;

	r->t = t;
	r->air_C = r->setpoint_C = r->output = NAN;
	if ((rc = read_value(d, &d->map.pv, "process value", &r->air_C)) < 0)
		return rc;
	if (d->readback_t == t) {
		r->setpoint_C = d->readback_C;
	} else if ((rc = read_value(d, &d->map.readback, "set point readback", &r->setpoint_C)) <
		   0) {
		return rc;
	}
	if (d->map.output.addr >= 0) {
		if ((rc = read_value(d, &d->map.output, "output", &out)) < 0)
			return rc;
		if (d->map.output_cool.addr >= 0 &&
		    (rc = read_value(d, &d->map.output_cool, "cooling output", &cool)) < 0)
			return rc;
		out -= cool;
	}
	r->output = out;
	return 0;
}

const struct tc_chamber_ops tc_chamber_modbus = {
	.name = "modbus",
	.open = chmb_open,
	.write_setpoint = chmb_write_setpoint,
	.read = chmb_read,
	.true_air_C = NULL,
	.close = chmb_close,
};
