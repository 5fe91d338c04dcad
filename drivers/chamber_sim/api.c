/*
 * chamber_sim/api.c - a simulated cooling chamber, the plant the simulated specimens sit in.
 *
 * Two plants (rig.chamber.plant.model):
 *  - "lag" (the default): the air follows the set point with a first-order lag tau_s, its rate
 *    limited by the cooling and heating power; the controller's air reading carries small noise.
 *  - "pid": a chamber as it is built: the air's heat balance with heat leaking in from the room,
 *    a cooling capacity that falls as the air gets colder, and the chamber's own PI controller
 *    (without anti-windup, so it overshoots when a ramp ends) reading the air through a sensor
 *    with its own lag.
 *
 * Faults on demand (rig.chamber.faults), each from a session time to another:
 *   faults = {
 *     silent = [5400.0, 6300.0];    # the controller answers nothing
 *     garbage = [7000.0, 7060.0];   # it answers, with nonsense (sensor-break codes)
 *     drift_C_per_h = 3.0;          # its air reading drifts away from the true air ...
 *     drift_from_s = 12000.0;       # ... from this time on
 *   };
 * The plant goes on as a real one would: a silent controller still holds its last set point.
 */
#include "../drivers.h"

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <stdlib.h>

#define PLANT_STEP_S 1.0 /* integration step of the plant */

enum plant_model { PLANT_LAG, PLANT_PID };

struct pid_plant {
	double kp, ti_s, sensor_tau_s, ambient_C, leak_per_h, cool_fraction_at_min;
	double integ;	/* the controller's integral term, as an output fraction */
	double sensor;	/* what its sensor reads */
	double u;	/* its output, -1 (full cooling) .. 1 (full heating) */
};

struct faults {
	double silent[2], garbage[2];
	double drift_C_per_h, drift_from_s;
};

struct chsim {
	struct tc_chamber_cfg c;
	enum plant_model model;
	struct pid_plant pid;
	struct faults f;
	double t;	 /* time the plant state is at */
	double air;	 /* true air temperature */
	double sp;	 /* setpoint the controller holds */
	double rate;	 /* last dT/dt, °C/s */
	gsl_rng *rng;
};

/* dT/dt of the air for a setpoint, limited by the cooling and heating power. */
static double plant_rate(const struct chsim *s)
{
	double r = (s->sp - s->air) / s->c.tau_s;
	double cool = s->c.max_cool_C_per_h / 3600.0, heat = s->c.max_heat_C_per_h / 3600.0;

	if (r < -cool)
		r = -cool;
	if (r > heat)
		r = heat;
	return r;
}

/* The pid plant's cooling capacity at air temperature T, °C/h: the full capacity down to
 * +20 °C, falling linearly to cool_fraction_at_min of it at the chamber's min_C. */
static double pid_cool_capacity(const struct chsim *s, double T)
{
	double x = (T - s->c.min_C) / (20.0 - s->c.min_C), f = s->pid.cool_fraction_at_min;

	x = x < 0 ? 0 : x > 1 ? 1 : x;
	return s->c.max_cool_C_per_h * (f + (1 - f) * x);
}

static void pid_step(struct chsim *s, double dt)
{
	struct pid_plant *p = &s->pid;
	double e = s->sp - p->sensor, u, dT;

	p->integ += p->kp * e * dt / p->ti_s;
	p->integ = p->integ < -1.5 ? -1.5 : p->integ > 1.5 ? 1.5 : p->integ;
	u = p->kp * e + p->integ;
	u = u < -1 ? -1 : u > 1 ? 1 : u;
	p->u = u;
	dT = (u > 0 ? u * s->c.max_heat_C_per_h : u * pid_cool_capacity(s, s->air)) +
	     p->leak_per_h * (p->ambient_C - s->air);
	s->rate = dT / 3600.0;
	s->air += s->rate * dt;
	p->sensor += (s->air - p->sensor) * (1 - exp(-dt / p->sensor_tau_s));
}

static void plant_advance(struct chsim *s, double t)
{
	if (s->model == PLANT_PID) {
		while (s->t < t) {
			double dt = t - s->t < PLANT_STEP_S ? t - s->t : PLANT_STEP_S;
			pid_step(s, dt);
			s->t += dt;
		}
		return;
	}
	while (s->t < t) {
		double dt = t - s->t < PLANT_STEP_S ? t - s->t : PLANT_STEP_S;
		/* exact for the unlimited first-order lag, clamped to the power limit */
		double target = s->sp + (s->air - s->sp) * exp(-dt / s->c.tau_s);
		double r = (target - s->air) / dt, cool = s->c.max_cool_C_per_h / 3600.0,
		       heat = s->c.max_heat_C_per_h / 3600.0;

		if (r < -cool)
			r = -cool;
		if (r > heat)
			r = heat;
		s->air += r * dt;
		s->rate = r;
		s->t += dt;
	}
}

static int in_window(const double *w, double t)
{
	return t >= w[0] && t < w[1];
}

static int parse_window(const struct tc_cfg_ctx *cx, const config_setting_t *g, const char *key,
			double *w)
{
	char where[512];
	int rc = tc_cfg_number_list(cx, g, key, 0, 2, 0, 1e7, w);

	if (rc < 0)
		return rc;
	if (isnan(w[0])) {
		w[0] = w[1] = -1;
		return 0;
	}
	if (w[1] <= w[0])
		return tc_err(-EINVAL, "%s: expected [from_s, to_s] with to_s after from_s",
			      tc_cfg_where(cx, config_setting_get_member(g, key), where,
					   sizeof(where)));
	return 0;
}

static int parse_faults(const struct tc_cfg_ctx *cx, const config_setting_t *g, struct faults *f)
{
	static const char *const known[] = {"silent", "garbage", "drift_C_per_h", "drift_from_s",
					    NULL};
	int rc;

	f->silent[0] = f->silent[1] = f->garbage[0] = f->garbage[1] = -1;
	f->drift_C_per_h = 0;
	f->drift_from_s = 0;
	if (!g)
		return 0;
	if ((rc = tc_cfg_only(cx, g, known)) < 0 || (rc = parse_window(cx, g, "silent", f->silent)) < 0 ||
	    (rc = parse_window(cx, g, "garbage", f->garbage)) < 0 ||
	    (rc = tc_cfg_number(cx, g, "drift_C_per_h", 0, 0, -100, 100, "°C/h",
				&f->drift_C_per_h)) < 0 ||
	    (rc = tc_cfg_number(cx, g, "drift_from_s", 0, 0, 0, 1e7, "s", &f->drift_from_s)) < 0)
		return rc;
	return 0;
}

static int parse_plant(const struct tc_cfg_ctx *cx, const config_setting_t *g, struct chsim *s)
{
	static const char *const known[] = {"model",	 "kp",	      "ti_s",
					    "sensor_tau_s", "ambient_C", "leak_per_h",
					    "cool_fraction_at_min", NULL};
	static const char *const models[] = {"lag", "pid", NULL};
	struct pid_plant *p = &s->pid;
	int model = PLANT_LAG, rc;

	if (!g)
		return 0;
	if ((rc = tc_cfg_only(cx, g, known)) < 0 ||
	    (rc = tc_cfg_choice(cx, g, "model", 0, "lag", models, &model)) < 0 ||
	    (rc = tc_cfg_number(cx, g, "kp", 0, 0.3, 0.001, 100,
				"(output fraction per °C of error)", &p->kp)) < 0 ||
	    (rc = tc_cfg_number(cx, g, "ti_s", 0, 600, 1, 1e5, "s", &p->ti_s)) < 0 ||
	    (rc = tc_cfg_number(cx, g, "sensor_tau_s", 0, 20, 0.1, 3600, "s",
				&p->sensor_tau_s)) < 0 ||
	    (rc = tc_cfg_number(cx, g, "ambient_C", 0, 22, -40, 60, "°C", &p->ambient_C)) < 0 ||
	    (rc = tc_cfg_number(cx, g, "leak_per_h", 0, 0.3, 0, 100, "1/h", &p->leak_per_h)) <
		    0 ||
	    (rc = tc_cfg_number(cx, g, "cool_fraction_at_min", 0, 0.5, 0, 1, "",
				&p->cool_fraction_at_min)) < 0)
		return rc;
	s->model = (enum plant_model)model;
	return 0;
}

/* The pid plant starts settled at T: its integral term holds the room's leak. */
static void pid_settle(struct chsim *s, double T)
{
	struct pid_plant *p = &s->pid;
	double need = -p->leak_per_h * (p->ambient_C - T); /* °C/h the output must supply */

	p->sensor = T;
	p->u = need > 0 ? need / s->c.max_heat_C_per_h : need / pid_cool_capacity(s, T);
	p->u = p->u < -1 ? -1 : p->u > 1 ? 1 : p->u;
	p->integ = p->u;
}

static int chsim_open(struct tc_chamber *ch, const struct tc_config *cfg)
{
	struct chsim *s = calloc(1, sizeof(*s));
	struct tc_cfg_ctx cx = {.label = cfg->path};
	int rc;

	if (!s)
		return tc_err(-ENOMEM, "chamber_sim: out of memory");
	s->c = cfg->chamber;
	if ((rc = parse_plant(&cx, config_lookup(cfg->tree, "rig.chamber.plant"), s)) < 0 ||
	    (rc = parse_faults(&cx, config_lookup(cfg->tree, "rig.chamber.faults"), &s->f)) < 0) {
		free(s);
		return rc;
	}
	s->air = s->sp = cfg->program.initial_C; /* the chamber is conditioned before the test */
	if (s->model == PLANT_PID)
		pid_settle(s, s->air);
	s->rng = gsl_rng_alloc(gsl_rng_mt19937);
	if (!s->rng) {
		free(s);
		return tc_err(-ENOMEM, "chamber_sim: out of memory");
	}
	gsl_rng_set(s->rng, (unsigned long)s->c.seed);
	ch->priv = s;
	return 0;
}

static int chsim_write_setpoint(struct tc_chamber *ch, double t, double sp)
{
	struct chsim *s = ch->priv;

	plant_advance(s, t);
	if (in_window(s->f.silent, t))
		return tc_err(-ETIMEDOUT, "chamber_sim: no answer writing the set point (fault: "
					  "silent)");
	s->sp = sp;
	return 0;
}

static int chsim_read(struct tc_chamber *ch, double t, struct tc_chamber_reading *r)
{
	struct chsim *s = ch->priv;
	double out;

	plant_advance(s, t);
	if (in_window(s->f.silent, t))
		return tc_err(-ETIMEDOUT, "chamber_sim: no answer reading the air (fault: silent)");
	if (s->model == PLANT_PID) {
		out = 100.0 * s->pid.u;
	} else {
		out = plant_rate(s);
		out = out < 0 ? 100.0 * out / (s->c.max_cool_C_per_h / 3600.0)
			      : 100.0 * out / (s->c.max_heat_C_per_h / 3600.0);
	}
	r->t = t;
	r->setpoint_C = s->sp;
	r->air_C = (s->model == PLANT_PID ? s->pid.sensor : s->air) +
		   (s->c.noise_C > 0 ? gsl_ran_gaussian(s->rng, s->c.noise_C) : 0.0);
	if (s->f.drift_C_per_h != 0 && t > s->f.drift_from_s)
		r->air_C += s->f.drift_C_per_h * (t - s->f.drift_from_s) / 3600.0;
	r->output = out;
	if (in_window(s->f.garbage, t)) {
		/* the codes a scaled-integer controller sends for a broken sensor, or worse */
		static const double junk[] = {3276.7, -3276.8, 6553.5, NAN, -999.9};
		r->air_C = junk[gsl_rng_uniform_int(s->rng, TC_ARRAY_SIZE(junk))];
		r->setpoint_C = junk[gsl_rng_uniform_int(s->rng, TC_ARRAY_SIZE(junk))];
		r->output = 1e4;
	}
	return 0;
}

static double chsim_true_air(struct tc_chamber *ch, double t)
{
	struct chsim *s = ch->priv;

	plant_advance(s, t);
	return s->air;
}

static void chsim_close(struct tc_chamber *ch)
{
	struct chsim *s = ch->priv;

	if (!s)
		return;
	gsl_rng_free(s->rng);
	free(s);
}

const struct tc_chamber_ops tc_chamber_sim = {
	.name = "sim",
	.open = chsim_open,
	.write_setpoint = chsim_write_setpoint,
	.read = chsim_read,
	.true_air_C = chsim_true_air,
	.close = chsim_close,
};
