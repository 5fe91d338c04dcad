/*
 * twin_config.c - config/twin.conf: the twin's resolution, thermal boundary conditions, gravel
 * model, interlayer, effects and calibrated parameters, validated with file:line messages as
 * the rig's own configuration is; plus the effect parameters a mixture carries in its
 * material.twin group.
 */
#include "twin_internal.h"

#include <stdlib.h>
#include <string.h>

#define TRY(x)                                                                                     \
	do {                                                                                       \
		int rc_ = (x);                                                                     \
		if (rc_ < 0)                                                                       \
			return rc_;                                                                \
	} while (0)

static const char *const gravel_names[] = {"dem", "linear", "mc", "none", NULL};
/* mould.dem_walls, in enum tw_dem_walls' order */
static const char *const walls_names[] = {"friction", "floor", "held", NULL};

const char *tc_gravel_name(enum tc_gravel_model g)
{
	return g <= TC_GRAVEL_NONE ? gravel_names[g] : "?";
}

int tc_gravel_parse(const char *s, enum tc_gravel_model *g)
{
	for (int i = 0; gravel_names[i]; i++)
		if (strcmp(s, gravel_names[i]) == 0) {
			*g = (enum tc_gravel_model)i;
			return 0;
		}
	return tc_err(-EINVAL, "--gravel %s: expected dem, linear, mc or none (heat only)", s);
}

void tc_twin_opts_init(struct tc_twin_opts *o)
{
	memset(o, 0, sizeof(*o));
	o->zone_mm = NAN;
	o->size_cut_mm = NAN;
}

static const config_setting_t *group(const struct tc_cfg_ctx *cx, const config_setting_t *parent,
				     const char *key, int *rc)
{
	const config_setting_t *g = config_setting_get_member(parent, key);
	char where[512];

	*rc = 0;
	if (g && !config_setting_is_group(g))
		*rc = tc_err(-EINVAL, "%s: expected a group { ... }",
			     tc_cfg_where(cx, g, where, sizeof(where)));
	return g;
}

/* An optional group: absent, it reads as an empty one (every value its default); present, every
 * key in it must be one of known. */
static int known_or_empty(const struct tc_cfg_ctx *cx, const config_setting_t **g,
			  config_setting_t *empty, const char *const *known)
{
	if (*g)
		return tc_cfg_only(cx, *g, known);
	memset(empty, 0, sizeof(*empty));
	empty->type = CONFIG_TYPE_GROUP;
	*g = empty;
	return 0;
}

/* "air" or a number >= 0 (W/(m²·K)). */
static int parse_h(const struct tc_cfg_ctx *cx, const config_setting_t *g, const char *key,
		   double def, double *out)
{
	const config_setting_t *s = config_setting_get_member(g, key);
	char where[512];

	if (s && config_setting_type(s) == CONFIG_TYPE_STRING) {
		if (strcmp(config_setting_get_string(s), "air") == 0) {
			*out = INFINITY;
			return 0;
		}
		return tc_err(-EINVAL, "%s: expected \"air\" or a number >= 0 W/(m²·K), got \"%s\"",
			      tc_cfg_where(cx, s, where, sizeof(where)),
			      config_setting_get_string(s));
	}
	return tc_cfg_number(cx, g, key, 0, def, 0, 1e7, "W/(m²·K) (or \"air\")", out);
}

static int parse_vec3(const struct tc_cfg_ctx *cx, const config_setting_t *g, const char *key,
		      const double *def, double *out)
{
	if (!config_setting_get_member(g, key)) {
		for (int i = 0; i < 3; i++)
			out[i] = def[i] / 1000;
		return 0;
	}
	TRY(tc_cfg_number_list(cx, g, key, 1, 3, 1, 5000, out));
	for (int i = 0; i < 3; i++)
		out[i] /= 1000;
	return 0;
}

static int parse_thermal(const struct tc_cfg_ctx *cx, const config_setting_t *g, struct tw_cfg *c)
{
	static const char *const known[] = {"exposed", "base", "mould_h_W_m2K", NULL};

	c->bc.h_W_m2K[TC_FACE_EXPOSED] = INFINITY;
	c->bc.h_W_m2K[TC_FACE_BASE] = INFINITY;
	c->bc.h_W_m2K[TC_FACE_MOULD] = 50.0;
	if (!g)
		return 0;
	TRY(tc_cfg_only(cx, g, known));
	TRY(parse_h(cx, g, "exposed", INFINITY, &c->bc.h_W_m2K[TC_FACE_EXPOSED]));
	TRY(parse_h(cx, g, "base", INFINITY, &c->bc.h_W_m2K[TC_FACE_BASE]));
	TRY(parse_h(cx, g, "mould_h_W_m2K", 50.0, &c->bc.h_W_m2K[TC_FACE_MOULD]));
	return 0;
}

static int parse_dem(const struct tc_cfg_ctx *cx, const config_setting_t *g, struct tw_cfg *c)
{
	static const char *const known[] = {"size_cut_mm", "sieve_mm", "passing_pct",
					    "density_kg_m3", "kn_ks", "friction", "damping",
					    "compaction_kPa", "seed", "contact_modulus_MPa",
					    "rolling_friction", "bond_tensile_kPa", "bond_shear_kPa",
					    "fines_mm", NULL};
	static const double sieve[] = {26.5, 19.0, 13.2, 9.5, 4.75, 2.36, 1.18, 0.6, 0.075};
	static const double pass[] = {100, 86, 73, 62, 45, 31, 22, 15, 5};
	config_setting_t empty;
	double v;
	char where[512];

	TRY(known_or_empty(cx, &g, &empty, known));
	TRY(tc_cfg_number(cx, g, "size_cut_mm", 0, 4.75, 0.5, 26.5, "mm", &v));
	c->size_cut = v / 1000;
	/* the fines phase: below it (or below the cut, if that is finer) no spheres */
	TRY(tc_cfg_number(cx, g, "fines_mm", 0, 0.425, 0, 26.5, "mm", &v));
	c->fines = v / 1000;
	c->nsieve = (int)TC_ARRAY_SIZE(sieve);
	for (int i = 0; i < c->nsieve; i++) {
		c->sieve[i] = sieve[i] / 1000;
		c->passing[i] = pass[i] / 100;
	}
	if (config_setting_get_member(g, "sieve_mm")) {
		const config_setting_t *s = config_setting_get_member(g, "sieve_mm");
		int n = config_setting_length(s);
		double sv[TW_MAX_SIEVES], pv[TW_MAX_SIEVES];

		if (n < 2 || n > TW_MAX_SIEVES)
			return tc_err(-EINVAL, "%s: expected 2 to %d sieves",
				      tc_cfg_where(cx, s, where, sizeof(where)), TW_MAX_SIEVES);
		TRY(tc_cfg_number_list(cx, g, "sieve_mm", 1, n, 0.001, 1000, sv));
		TRY(tc_cfg_number_list(cx, g, "passing_pct", 1, n, 0, 100, pv));
		for (int i = 1; i < n; i++)
			if (!(sv[i] < sv[i - 1]) || pv[i] > pv[i - 1])
				return tc_err(-EINVAL,
					      "%s: sieves must fall and the passing with them",
					      tc_cfg_where(cx, s, where, sizeof(where)));
		if (pv[0] != 100)
			return tc_err(-EINVAL, "%s: the largest sieve must pass 100 %%",
				      tc_cfg_where(cx, s, where, sizeof(where)));
		c->nsieve = n;
		for (int i = 0; i < n; i++) {
			c->sieve[i] = sv[i] / 1000;
			c->passing[i] = pv[i] / 100;
		}
	}
	c->dmax = c->sieve[0];
	TRY(tc_cfg_number(cx, g, "density_kg_m3", 0, 2600, 500, 10000, "kg/m³", &c->dem_density));
	TRY(tc_cfg_number(cx, g, "kn_ks", 0, 1.4, 0.1, 10, "", &c->kn_ks));
	TRY(tc_cfg_number(cx, g, "friction", 0, 0.45, 0, 5, "", &c->friction));
	TRY(tc_cfg_number(cx, g, "damping", 0, 0.7, 0, 0.99, "", &c->damping));
	TRY(tc_cfg_number(cx, g, "compaction_kPa", 0, 100, 0, 1e5, "kPa", &v));
	c->compaction = v * 1e3;
	TRY(tc_cfg_number(cx, g, "seed", 0, 1, 0, 4294967295.0, "", &v));
	c->seed = (uint64_t)v;
	TRY(tc_cfg_number(cx, g, "contact_modulus_MPa", 0, 300, 0.1, 1e6, "MPa", &v));
	c->contact_modulus = v * 1e6;
	TRY(tc_cfg_number(cx, g, "rolling_friction", 0, 0, 0, 1, "", &c->roll_mu));
	TRY(tc_cfg_number(cx, g, "bond_tensile_kPa", 0, 0, 0, 1e5, "kPa", &v));
	c->bond_sn = v * 1e3;
	TRY(tc_cfg_number(cx, g, "bond_shear_kPa", 0, 0, 0, 1e5, "kPa", &v));
	c->bond_ss = v * 1e3;
	return 0;
}

static int parse_interlayer(const struct tc_cfg_ctx *cx, const config_setting_t *g,
			    struct tw_cfg *c)
{
	static const char *const known[] = {"modulus_MPa", "pb_modulus_MPa", "pb_kn_ks",
					    "pb_tensile_MPa", "pb_shear_MPa", "friction",
					    "density_kg_m3", "porosity", "thickness_mm", "coverage",
					    "penetration_mm", "crust_modulus_MPa", "crust_nu", NULL};
	config_setting_t empty;
	double v;

	TRY(known_or_empty(cx, &g, &empty, known));
	TRY(tc_cfg_number(cx, g, "modulus_MPa", 0, 100, 0.01, 1e6, "MPa", &v));
	c->il_modulus = v * 1e6;
	TRY(tc_cfg_number(cx, g, "pb_modulus_MPa", 0, 450, 0.01, 1e6, "MPa", &v));
	c->pb_modulus = v * 1e6;
	TRY(tc_cfg_number(cx, g, "pb_kn_ks", 0, 1.0, 0.1, 10, "", &c->pb_kn_ks));
	TRY(tc_cfg_number(cx, g, "pb_tensile_MPa", 0, 100, 0, 1e6, "MPa", &v));
	c->pb_sn = v * 1e6;
	TRY(tc_cfg_number(cx, g, "pb_shear_MPa", 0, 100, 0, 1e6, "MPa", &v));
	c->pb_ss = v * 1e6;
	TRY(tc_cfg_number(cx, g, "friction", 0, 0.35, 0, 5, "", &c->il_friction));
	TRY(tc_cfg_number(cx, g, "density_kg_m3", 0, 2200, 100, 10000, "kg/m³", &v));
	TRY(tc_cfg_number(cx, g, "porosity", 0, 0.01, 0, 0.9, "", &v));
	TRY(tc_cfg_number(cx, g, "thickness_mm", 0, 1.0, 0.01, 20, "mm", &v));
	c->il_thickness = v / 1000;
	TRY(tc_cfg_number(cx, g, "coverage", 0, 1.0, 0.01, 1, "", &c->il_coverage));
	TRY(tc_cfg_number(cx, g, "penetration_mm", 0, 0, 0, 10, "mm", &v));
	c->crust_h = v / 1000;
	/* the crust is gravel cemented by the coat's residue: by default the coat's own moduli
	 * (contact and parallel bond) in parallel, as in the interlayer's springs */
	TRY(tc_cfg_number(cx, g, "crust_modulus_MPa", 0, (c->il_modulus + c->pb_modulus) / 1e6,
			  280, 2000, "MPa", &v));
	c->crust_E = v * 1e6;
	TRY(tc_cfg_number(cx, g, "crust_nu", 0, 0.35, 0, 0.49, "", &c->crust_nu));
	return 0;
}

/* Calibration parameters by name: config name, address, SI factor, bounds (config units);
 * own_model: a calibrated value of this one holds only for the gravel model the calibration
 * ran (twin.calibration.gravel), the other models keep the material's. */
struct tw_param_entry {
	const char *name;
	size_t off; /* of the double in struct tw_cfg */
	double scale, lo, hi;
	int own_model;
	int also_shear; /* dem.bond_strength_kPa: sets the bonds' shear strength to the same */
};

static const struct tw_param_entry tw_params[] = {
	{"dem.contact_modulus_MPa", offsetof(struct tw_cfg, contact_modulus), 1e6, 1, 1e5, 0, 0},
	{"interlayer.thickness_mm", offsetof(struct tw_cfg, il_thickness), 1e-3, 0.05, 10, 0, 0},
	{"interlayer.pb_modulus_MPa", offsetof(struct tw_cfg, pb_modulus), 1e6, 1, 1e5, 0, 0},
	{"interlayer.coverage", offsetof(struct tw_cfg, il_coverage), 1, 0.02, 1, 0, 0},
	/* RIG.md: the coat is sprayed ±1 cm over the contact area */
	{"interlayer.penetration_mm", offsetof(struct tw_cfg, crust_h), 1e-3, 0, 10, 0, 0},
	/* from unbound (the gravel's 280 MPa) to a lean bitumen-bound macadam at low
	 * temperature (docs/twin.md: the bound crust) */
	{"interlayer.crust_modulus_MPa", offsetof(struct tw_cfg, crust_E), 1e6, 280, 2000, 0, 0},
	/* the continuum gravel's modulus under the bonded beam: from RIG.md's triaxial-level
	 * 280 MPa to ten times it (a compacted crushed stone's small-strain, interlocked
	 * stiffness; docs/twin.md: the calibration) */
	{"gravel.E_MPa", offsetof(struct tw_cfg, g_E), 1e6, 280, 2800, 1, 0},
	/* granular layers' resilient Poisson ratios */
	{"gravel.nu", offsetof(struct tw_cfg, g_nu), 1, 0.15, 0.45, 1, 0},
	/* the compacted layer's cross-anisotropy, E_v/E_h, from 1 (isotropic) to 10: compacted
	 * unbound aggregate bases are stiffer vertically than horizontally and in shear
	 * (Tutumluer and Thompson, TRR 1577, 1997; docs/twin.md: the calibration) */
	{"gravel.Ev_ratio", offsetof(struct tw_cfg, g_Ev_ratio), 1, 1, 10, 1, 0},
	{"mould.wall_friction", offsetof(struct tw_cfg, wall_friction), 1, 0, 2, 0, 0},
	{"dem.friction", offsetof(struct tw_cfg, friction), 1, 0.01, 2, 0, 0},
	/* the interlock of angular crushed stone (PFC's rolling resistance coefficient) */
	{"dem.rolling_friction", offsetof(struct tw_cfg, roll_mu), 1, 0, 1, 0, 0},
	/* the fines' and the suction's apparent cohesion: weak contact bonds */
	{"dem.bond_tensile_kPa", offsetof(struct tw_cfg, bond_sn), 1e3, 0, 1e5, 0, 0},
	{"dem.bond_shear_kPa", offsetof(struct tw_cfg, bond_ss), 1e3, 0, 1e5, 0, 0},
	/* both at once, equal (as a calibration with one bond parameter fits them) */
	{"dem.bond_strength_kPa", offsetof(struct tw_cfg, bond_sn), 1e3, 0, 1e5, 0, 1},
};

/* An effect's parameter, EFFECT.PARAM (its value in tw_cfg.p, in its own unit and within its
 * own bounds, `tcrig twin --effects-list`): 1 and its entry in *out, 0 if name is not one. */
static int effect_param_entry(const char *name, struct tw_param_entry *out)
{
	const char *dot = strchr(name, '.');
	char eff[64];
	int e;

	if (!dot || (size_t)(dot - name) >= sizeof(eff))
		return 0;
	memcpy(eff, name, (size_t)(dot - name));
	eff[dot - name] = 0;
	e = tc_effect_index(eff);
	if (e < 0)
		return 0;
	for (int i = 0; i < tc_effect_at(e)->nparam && i < TC_EFFECT_MAX_PARAMS; i++) {
		const struct tc_effect_param *q = &tc_effect_at(e)->param[i];

		if (strcmp(q->name, dot + 1) == 0) {
			*out = (struct tw_param_entry){
				.name = name,
				.off = offsetof(struct tw_cfg, p) +
				       ((size_t)e * TC_EFFECT_MAX_PARAMS + (size_t)i) * sizeof(double),
				.scale = 1,
				.lo = q->lo,
				.hi = q->hi,
			};
			return 1;
		}
	}
	return 0;
}

/* A parameter's entry, silently: 1 for one of tw_params or an effect's EFFECT.PARAM, else 0. */
static int find_entry(const char *name, struct tw_param_entry *out)
{
	for (size_t i = 0; i < TC_ARRAY_SIZE(tw_params); i++)
		if (strcmp(tw_params[i].name, name) == 0) {
			*out = tw_params[i];
			return 1;
		}
	return effect_param_entry(name, out);
}

/* A parameter's entry: one of tw_params, or an effect's EFFECT.PARAM; else an error that
 * lists the known names. */
static int param_entry(const char *name, struct tw_param_entry *out)
{
	char known[512];
	size_t len = 0;

	if (find_entry(name, out))
		return 0;
	for (size_t i = 0; i < TC_ARRAY_SIZE(tw_params); i++)
		len += (size_t)snprintf(known + len, len < sizeof(known) ? sizeof(known) - len : 0,
					"%s%s", i ? ", " : "", tw_params[i].name);
	return tc_err(-EINVAL,
		      "no calibration parameter \"%s\" (known: %s, or an effect's EFFECT.PARAM: "
		      "tcrig twin --effects-list)",
		      name, known);
}

int tw_cfg_param(struct tw_cfg *c, const char *name, double **addr, double *scale, double *lo,
		 double *hi)
{
	struct tw_param_entry e;
	int rc = param_entry(name, &e);

	if (rc < 0)
		return rc;
	*addr = (double *)((char *)c + e.off);
	*scale = e.scale;
	*lo = e.lo;
	*hi = e.hi;
	return 0;
}

/* The parameter's value v (in its config unit) into c, and into what it also sets. */
static void entry_set(const struct tw_param_entry *e, struct tw_cfg *c, double v)
{
	*(double *)((char *)c + e->off) = v * e->scale;
	if (e->also_shear)
		c->bond_ss = v * e->scale;
}

int tw_cfg_param_enabled(const struct tw_cfg *c, const char *name, const char *what)
{
	struct tw_param_entry e;
	const char *dot = strchr(name, '.');
	char eff[64];

	if (!effect_param_entry(name, &e))
		return 0;
	snprintf(eff, sizeof(eff), "%.*s", (int)(dot - name), name);
	if (c->enabled[tc_effect_index(eff)])
		return 0;
	return tc_err(-EINVAL, "%s: %s: the effect %s is not enabled (twin.effects.enabled, or "
			       "--effects)",
		      what, name, eff);
}

int tw_cfg_param_set(struct tw_cfg *c, const char *name, double v)
{
	struct tw_param_entry e;
	int rc = param_entry(name, &e);

	if (rc < 0)
		return rc;
	entry_set(&e, c, v);
	return 0;
}

/* A calibrated block's name (the parameter's with its dot as an underscore: gravel_E_MPa,
 * relaxation_log10_tau_s, pore_freeze_water) and its entry: the first underscore that makes a
 * known name. */
static int calibrated_entry(const char *nm, struct tw_param_entry *out)
{
	char name[96];

	tc_strlcpy(name, nm, sizeof(name));
	for (char *u = strchr(name, '_'); u; u = strchr(u + 1, '_')) {
		*u = '.';
		if (find_entry(name, out))
			return 0;
		*u = '_';
	}
	return param_entry(nm, out);
}

/* A calibrated block's values (names with the dot as an underscore) into c: "calibrated"
 * (--calibrate's) or "dem_calibrated" (--calibrate-dem's). */
static int apply_calibrated(const struct tc_cfg_ctx *cx, const config_setting_t *tw,
			    const char *block, struct tw_cfg *c)
{
	const config_setting_t *cal;
	char where[512];
	int rc;

	cal = group(cx, tw, block, &rc);
	TRY(rc);
	if (!cal)
		return 0;
	for (int i = 0; i < config_setting_length(cal); i++) {
		const config_setting_t *s = config_setting_get_elem(cal, (unsigned)i);
		const char *nm = config_setting_name(s);
		struct tw_param_entry e;
		double *a, v;

		if (calibrated_entry(nm, &e) < 0)
			return tc_err_prefix(-EINVAL, "%s",
					     tc_cfg_where(cx, s, where, sizeof(where)));
		TRY(tc_cfg_number(cx, cal, nm, 1, 0, e.lo, e.hi, "", &v));
		a = (double *)((char *)c + e.off);
		if (e.own_model && c->ncal_own < (int)TC_ARRAY_SIZE(c->cal_own_off)) {
			c->cal_own_off[c->ncal_own] = e.off;
			c->cal_own_was[c->ncal_own++] = *a;
		}
		/* an effect's: kept over the mixture's material.twin, read after this */
		if (e.off >= offsetof(struct tw_cfg, p) &&
		    e.off < offsetof(struct tw_cfg, p) + sizeof(c->p)) {
			if (c->ncal_eff >= (int)TC_ARRAY_SIZE(c->cal_eff_off))
				return tc_err(-EINVAL, "%s: more than %d effect parameters calibrated",
					      tc_cfg_where(cx, s, where, sizeof(where)),
					      (int)TC_ARRAY_SIZE(c->cal_eff_off));
			c->cal_eff_off[c->ncal_eff] = e.off;
			c->cal_eff_val[c->ncal_eff++] = v;
		}
		entry_set(&e, c, v);
	}
	return 0;
}

/* A calibration block's `params`: at most three names of tw_params into names (*n of them). */
static int param_names(const struct tc_cfg_ctx *cx, const config_setting_t *g, struct tw_cfg *c,
		       char names[3][48], int *count)
{
	const config_setting_t *l = config_setting_get_member(g, "params");
	char where[512];
	int n;

	if (!l)
		return 0;
	n = config_setting_length(l);
	if (!config_setting_is_array(l) || n > 3)
		return tc_err(-EINVAL, "%s: expected at most three parameter names",
			      tc_cfg_where(cx, l, where, sizeof(where)));
	for (int i = 0; i < n; i++) {
		const char *s = config_setting_get_string_elem(l, i);
		double *a, sc, lo, hi;

		if (!s || tw_cfg_param(c, s, &a, &sc, &lo, &hi) < 0)
			return tc_err_prefix(-EINVAL, "%s",
					     tc_cfg_where(cx, l, where, sizeof(where)));
		tc_strlcpy(names[(*count)++], s, sizeof(names[0]));
	}
	return 0;
}

static int parse_calibration(const struct tc_cfg_ctx *cx, const config_setting_t *tw,
			     struct tw_cfg *c)
{
	static const char *const known[] = {"params", "gravel", NULL};
	int rc;
	const config_setting_t *g = group(cx, tw, "calibration", &rc);

	TRY(rc);
	c->ncal = 0;
	c->cal_gravel = -1;
	if (g) {
		TRY(tc_cfg_only(cx, g, known));
		if (config_setting_get_member(g, "gravel"))
			TRY(tc_cfg_choice(cx, g, "gravel", 1, "dem", gravel_names, &c->cal_gravel));
		TRY(param_names(cx, g, c, c->cal, &c->ncal));
	}
	return apply_calibrated(cx, tw, "calibrated", c);
}

/* twin.dem_calibration: the DEM's parameters `tcrig twin --calibrate-dem` fits (at most three,
 * tw_params' names), the material's figures it fits them to (targets: "E_MPa",
 * "friction_deg", "cohesion_kPa"; default all three) and their tolerances, how many
 * triaxial runs it may take and how close to the targets an evaluation stops it. */
static int parse_dem_calibration(const struct tc_cfg_ctx *cx, const config_setting_t *tw,
				 struct tw_cfg *c)
{
	static const char *const known[] = {"params", "targets", "E_tolerance_pct",
					    "friction_tolerance_deg", "cohesion_tolerance_pct",
					    "max_evaluations", "stop_within", NULL};
	static const char *const targets[] = {"E_MPa", "friction_deg", "cohesion_kPa"};
	const config_setting_t *g, *l;
	char where[512];
	double v;
	int rc;

	c->ndcal = 0;
	for (int k = 0; k < 3; k++)
		c->dcal_target[k] = 1;
	c->dcal_tol[0] = 0.10;
	c->dcal_tol[1] = 1.5;
	c->dcal_tol[2] = 0.15;
	c->dcal_max_evals = 40;
	c->dcal_stop_within = 1;
	g = group(cx, tw, "dem_calibration", &rc);
	TRY(rc);
	if (!g)
		return 0;
	TRY(tc_cfg_only(cx, g, known));
	TRY(param_names(cx, g, c, c->dcal, &c->ndcal));
	l = config_setting_get_member(g, "targets");
	if (l) {
		int n = config_setting_length(l);

		if (!config_setting_is_array(l) || n < 1 || n > 3)
			return tc_err(-EINVAL, "%s: expected one to three of \"E_MPa\", "
					       "\"friction_deg\", \"cohesion_kPa\"",
				      tc_cfg_where(cx, l, where, sizeof(where)));
		for (int k = 0; k < 3; k++)
			c->dcal_target[k] = 0;
		for (int i = 0; i < n; i++) {
			const char *s = config_setting_get_string_elem(l, i);
			int k = 0;

			while (k < 3 && (!s || strcmp(s, targets[k]) != 0))
				k++;
			if (k == 3)
				return tc_err(-EINVAL,
					      "%s: no target \"%s\" (known: E_MPa, friction_deg, "
					      "cohesion_kPa)",
					      tc_cfg_where(cx, l, where, sizeof(where)), s ? s : "");
			c->dcal_target[k] = 1;
		}
	}
	TRY(tc_cfg_number(cx, g, "E_tolerance_pct", 0, 10, 0.01, 100, "%", &v));
	c->dcal_tol[0] = v / 100;
	TRY(tc_cfg_number(cx, g, "friction_tolerance_deg", 0, 1.5, 0.01, 20, "°",
			  &c->dcal_tol[1]));
	TRY(tc_cfg_number(cx, g, "cohesion_tolerance_pct", 0, 15, 0.01, 100, "%", &v));
	c->dcal_tol[2] = v / 100;
	TRY(tc_cfg_number(cx, g, "max_evaluations", 0, 40, 2, 200, "", &v));
	c->dcal_max_evals = (int)v;
	/* below ~0.3 the fit's own resolution (a point within 10⁻³ of an evaluated one is
	 * reused) ends it first */
	TRY(tc_cfg_number(cx, g, "stop_within", 0, 1, 0.3, 1, "", &c->dcal_stop_within));
	return 0;
}

/* Effect parameters from a group { name = value; ... } (twin.effects.NAME or
 * material.twin.NAME). */
static int parse_effect_params(const struct tc_cfg_ctx *cx, const config_setting_t *g, int e,
			       struct tw_cfg *c)
{
	const struct tc_effect_ops *ops = tc_effect_at(e);
	const char *known[TC_EFFECT_MAX_PARAMS + 1];

	for (int i = 0; i < ops->nparam; i++)
		known[i] = ops->param[i].name;
	known[ops->nparam] = NULL;
	TRY(tc_cfg_only(cx, g, known));
	for (int i = 0; i < ops->nparam; i++) {
		const struct tc_effect_param *p = &ops->param[i];

		TRY(tc_cfg_number(cx, g, p->name, 0, c->p[e][i], p->lo, p->hi, p->unit,
				  &c->p[e][i]));
	}
	return 0;
}

static int set_enabled_list(struct tw_cfg *c, const char *list, const char *what)
{
	char buf[512], *save = NULL;

	for (int e = 0; e < TC_EFFECT_MAX; e++)
		c->enabled[e] = 0;
	if (tc_strlcpy(buf, list, sizeof(buf)) < 0)
		return tc_err(-EINVAL, "%s: too long", what);
	for (char *tok = strtok_r(buf, ", ", &save); tok; tok = strtok_r(NULL, ", ", &save)) {
		int e = tc_effect_index(tok);

		if (e < 0) {
			tc_effect_find(tok);
			return tc_err_prefix(-EINVAL, "%s", what);
		}
		c->enabled[e] = 1;
	}
	return 0;
}

/* A list of effect names: sets flag[e] for each. */
static int parse_effect_list(const struct tc_cfg_ctx *cx, const config_setting_t *s, int *flag)
{
	char where[512];

	if (!config_setting_is_array(s) && !config_setting_is_list(s))
		return tc_err(-EINVAL, "%s: expected a list of effect names",
			      tc_cfg_where(cx, s, where, sizeof(where)));
	for (int k = 0; k < config_setting_length(s); k++) {
		const char *en = config_setting_get_string_elem(s, k);
		int e = en ? tc_effect_index(en) : -1;

		if (e < 0) {
			if (en)
				tc_effect_find(en);
			return tc_err_prefix(-EINVAL, "%s", tc_cfg_where(cx, s, where, sizeof(where)));
		}
		flag[e] = 1;
	}
	return 0;
}

static int parse_effects(const struct tc_cfg_ctx *cx, const config_setting_t *tw,
			 struct tw_cfg *c)
{
	int rc, ne = tc_effect_count();
	const config_setting_t *g = group(cx, tw, "effects", &rc);
	char where[512];

	TRY(rc);
	for (int e = 0; e < ne; e++) {
		const struct tc_effect_ops *ops = tc_effect_at(e);

		for (int i = 0; i < ops->nparam; i++)
			c->p[e][i] = ops->param[i].def;
	}
	if (!g)
		return 0;
	for (int i = 0; i < config_setting_length(g); i++) {
		const config_setting_t *s = config_setting_get_elem(g, (unsigned)i);
		const char *nm = config_setting_name(s);
		int e;

		/* enabled: the twin's effects; calibrate: those `tcrig diagnose` fits to the session
		 * it diagnoses (besides its --effects) */
		if (strcmp(nm, "enabled") == 0 || strcmp(nm, "calibrate") == 0) {
			TRY(parse_effect_list(cx, s, nm[0] == 'e' ? c->enabled : c->calibrate));
			continue;
		}
		e = tc_effect_index(nm);
		if (e < 0) {
			tc_effect_find(nm);
			return tc_err_prefix(-EINVAL, "%s", tc_cfg_where(cx, s, where, sizeof(where)));
		}
		if (!config_setting_is_group(s))
			return tc_err(-EINVAL, "%s: expected a group of %s's parameters",
				      tc_cfg_where(cx, s, where, sizeof(where)), nm);
		TRY(parse_effect_params(cx, s, e, c));
	}
	return 0;
}

/* material.twin = { alpha_ue_C = ...; alpha_T = { ... }; }: the mixture's own values. */
static int parse_material_twin(const struct tc_config *rig, struct tw_cfg *c)
{
	const config_setting_t *g = config_lookup(rig->tree, "rig.mixture.twin");
	struct tc_cfg_ctx cx = {.label = rig->path};
	char where[512];

	if (!g)
		return 0;
	if (!config_setting_is_group(g))
		return tc_err(-EINVAL, "%s: expected a group { alpha_T = { ... }; }",
			      tc_cfg_where(&cx, g, where, sizeof(where)));
	for (int i = 0; i < config_setting_length(g); i++) {
		const config_setting_t *s = config_setting_get_elem(g, (unsigned)i);
		const char *nm = config_setting_name(s);
		int e;

		if (strcmp(nm, "alpha_ue_C") == 0) {
			TRY(tc_cfg_number(&cx, g, nm, 1, 0, 0, 1000, "10⁻⁶/°C", &c->alpha0));
			continue;
		}
		e = tc_effect_index(nm);
		if (e < 0 || !config_setting_is_group(s))
			return tc_err(-EINVAL, "%s: expected alpha_ue_C or an effect's group "
					       "(alpha_T = { ... })",
				      tc_cfg_where(&cx, s, where, sizeof(where)));
		TRY(parse_effect_params(&cx, s, e, c));
	}
	return 0;
}

static int default_cache_dir(char *out, size_t n)
{
	const char *e = getenv("TCRIG_CACHE"), *x = getenv("XDG_CACHE_HOME"), *h = getenv("HOME");

	if (e && e[0])
		return tc_strlcpy(out, e, n);
	if (x && x[0])
		return snprintf(out, n, "%s/tcrig", x) < (int)n ? 0 : -ENAMETOOLONG;
	if (h && h[0])
		return snprintf(out, n, "%s/.cache/tcrig", h) < (int)n ? 0 : -ENAMETOOLONG;
	return tc_strlcpy(out, "/tmp/tcrig-cache", n);
}

static double mean_free_rows(const struct tc_material_cfg *m)
{
	double s = 0;
	int n = 0;

	for (int i = 0; i < TC_N_INTERVALS; i++) {
		if (isfinite(m->ref.free_1_5[i]))
			s += m->ref.free_1_5[i], n++;
		if (isfinite(m->ref.free_3_5[i]))
			s += m->ref.free_3_5[i], n++;
	}
	return n ? s / n : 30.0;
}

int tw_cfg_load(struct tw_cfg *c, const struct tc_config *rig, const struct tc_twin_opts *o)
{
	static const char *const known[] = {
		"beam_mm",	"gravel_mm",	"reference_mm", "gauge_length_mm",
		"reference_gauge_length_mm", "zone_mm", "thermal_dt_s", "step_s",
		"max_dT_C",	"tolerance",	"max_iterations", "threads",
		"thermal",	"gravel_model", "mould",	"dem",
		"interlayer",	"effects",	"calibration",	"calibrated",
		"composite_zone_mm", "dem_tolerance", "dem_max_iterations", "dem_tangent",
		"step_tolerance_ue", "mc_max_halvings", "dem_calibration", "dem_calibrated", NULL};
	static const double beam[] = {260, 100, 50}, ref[] = {200, 20, 20};
	struct tc_cfg_ctx cx;
	config_t t;
	const char *text = NULL;
	const config_setting_t *tw, *g;
	double v;
	int gm, rc;

	memset(c, 0, sizeof(*c));
	/* -c, else the twin.conf the rig's configuration carries (config.h), else beside it */
	if (o && o->config) {
		if (tc_strlcpy(c->path, o->config, sizeof(c->path)) < 0)
			return tc_err(-ENAMETOOLONG, "twin config path too long");
	} else if ((rc = tc_config_twin_source(rig, c->path, sizeof(c->path), &text)) < 0) {
		return rc;
	}
	cx.label = c->path;
	rc = text ? tc_cfg_read_text(&t, text, c->path)
		  : tc_cfg_read_file(&t, c->path, "the twin's configuration", NULL);
	if (rc < 0)
		return rc;
	tw = config_lookup(&t, "twin");
	rc = 0;
	if (!tw || !config_setting_is_group(tw)) {
		rc = tc_err(-EINVAL, "%s: missing the group \"twin = { ... };\"", c->path);
		goto out;
	}
#define CHK(x)                                                                                     \
	do {                                                                                       \
		rc = (x);                                                                          \
		if (rc < 0)                                                                        \
			goto out;                                                                  \
	} while (0)
	CHK(tc_cfg_only(&cx, tw, known));
	CHK(parse_vec3(&cx, tw, "beam_mm", beam, c->beam));
	CHK(tc_cfg_number(&cx, tw, "gravel_mm", 0, 50, 1, 5000, "mm", &v));
	c->gravel_h = v / 1000;
	CHK(parse_vec3(&cx, tw, "reference_mm", ref, c->ref));
	CHK(tc_cfg_number(&cx, tw, "gauge_length_mm", 0, 80, 1, 1000, "mm", &v));
	c->gauge_len = v / 1000;
	CHK(tc_cfg_number(&cx, tw, "reference_gauge_length_mm", 0, 50, 1, 1000, "mm", &v));
	c->ref_gauge_len = v / 1000;
	CHK(tc_cfg_number(&cx, tw, "zone_mm", 0, 5, 0.5, 50, "mm", &v));
	c->zone = v / 1000;
	CHK(tc_cfg_number(&cx, tw, "composite_zone_mm", 0, 10, 0.5, 50, "mm", &v));
	c->composite_xy = v / 1000;
	CHK(tc_cfg_number(&cx, tw, "thermal_dt_s", 0, 30, 0.1, 3600, "s", &c->thermal_dt));
	CHK(tc_cfg_number(&cx, tw, "step_s", 0, 60, 1, 36000, "s", &c->step_s));
	CHK(tc_cfg_number(&cx, tw, "max_dT_C", 0, 0.25, 0.001, 50, "°C", &c->max_dT));
	CHK(tc_cfg_number(&cx, tw, "step_tolerance_ue", 0, 0.25, 0, 100, "µε", &c->step_tol));
	CHK(tc_cfg_number(&cx, tw, "tolerance", 0, 1e-5, 1e-12, 0.1, "", &c->tol));
	CHK(tc_cfg_number(&cx, tw, "max_iterations", 0, 400, 1, 1e6, "", &v));
	c->max_iter = (int)v;
	CHK(tc_cfg_number(&cx, tw, "dem_tolerance", 0, 2e-3, 1e-9, 0.5, "", &c->dem_tol));
	CHK(tc_cfg_number(&cx, tw, "dem_max_iterations", 0, 40, 1, 1e6, "", &v));
	c->dem_max_iter = (int)v;
	CHK(tc_cfg_number(&cx, tw, "dem_tangent", 0, 1, 0, 1, "", &v));
	c->dem_tangent = v != 0;
	CHK(tc_cfg_number(&cx, tw, "mc_max_halvings", 0, TW_MC_HALVINGS_DEFAULT, 0, 10, "", &v));
	c->mc_max_halvings = (int)v;
	CHK(tc_cfg_number(&cx, tw, "threads", 0, 2, 1, 2, "", &v));
	c->threads = (int)v;
	g = group(&cx, tw, "thermal", &rc);
	CHK(rc);
	CHK(parse_thermal(&cx, g, c));
	CHK(tc_cfg_choice(&cx, tw, "gravel_model", 0, "dem", gravel_names, &gm));
	c->gravel = (enum tc_gravel_model)gm;
	g = group(&cx, tw, "mould", &rc);
	CHK(rc);
	c->wall_friction = 0.45;
	c->dem_walls = TW_WALLS_FRICTION;
	if (g) {
		static const char *const mk[] = {"wall_friction", "dem_walls", NULL};
		int wm;

		CHK(tc_cfg_only(&cx, g, mk));
		CHK(tc_cfg_number(&cx, g, "wall_friction", 0, 0.45, 0, 5, "", &c->wall_friction));
		CHK(tc_cfg_choice(&cx, g, "dem_walls", 0, "friction", walls_names, &wm));
		c->dem_walls = wm;
	}
	g = group(&cx, tw, "dem", &rc);
	CHK(rc);
	CHK(parse_dem(&cx, g, c));
	g = group(&cx, tw, "interlayer", &rc);
	CHK(rc);
	CHK(parse_interlayer(&cx, g, c));
	CHK(parse_effects(&cx, tw, c));
	/* continuum gravel: the rig's gravel material (the calibrated block may set its E, ν) */
	c->g_E = rig->gravel.E_MPa * 1e6;
	c->g_nu = rig->gravel.nu;
	c->g_phi = rig->gravel.friction_deg * M_PI / 180;
	c->g_c = rig->gravel.cohesion_kPa * 1e3;
	c->g_t = rig->gravel.tension_cutoff_kPa * 1e3;
	c->g_Ev_ratio = 1;
	CHK(parse_calibration(&cx, tw, c));
	CHK(parse_dem_calibration(&cx, tw, c));
	CHK(apply_calibrated(&cx, tw, "dem_calibrated", c));
#undef CHK
out:
	config_destroy(&t);
	if (rc < 0)
		return rc;

	c->alpha0 = mean_free_rows(&rig->mixture);
	c->lid_stress = rig->mixture.density_kg_m3 * TW_G * c->beam[2];
	TRY(parse_material_twin(rig, c));
	/* a calibrated block's effect parameters over the mixture's own */
	for (int i = 0; i < c->ncal_eff; i++)
		*(double *)((char *)c + c->cal_eff_off[i]) = c->cal_eff_val[i];

	/* command-line overrides */
	if (o && o->gravel)
		TRY(tc_gravel_parse(o->gravel, &c->gravel));
	/* the calibrated continuum-gravel values are those of the model the calibration ran: mc
	 * keeps the material's when it was the linear gravel's (docs/twin.md: the calibration) */
	if (c->cal_gravel >= 0 && (int)c->gravel != c->cal_gravel)
		for (int i = c->ncal_own - 1; i >= 0; i--)
			*(double *)((char *)c + c->cal_own_off[i]) = c->cal_own_was[i];
	if (o) {
		if (o->effects)
			TRY(set_enabled_list(c, o->effects, "--effects"));
		if (isfinite(o->zone_mm)) {
			if (!(o->zone_mm >= 0.5 && o->zone_mm <= 50))
				return tc_err(-EINVAL, "zone size %g mm: expected 0.5 to 50 mm",
					      o->zone_mm);
			c->zone = o->zone_mm / 1000;
		}
		if (isfinite(o->size_cut_mm)) {
			if (!(o->size_cut_mm >= 0.5 && o->size_cut_mm <= c->dmax * 1000))
				return tc_err(-EINVAL, "size cut %g mm: expected 0.5 to %g mm",
					      o->size_cut_mm, c->dmax * 1000);
			c->size_cut = o->size_cut_mm / 1000;
		}
		if (o->threads > 0)
			c->threads = o->threads > 2 ? 2 : o->threads;
		if (o->fixed_steps)
			c->step_tol = 0;
		for (int i = 0; i < o->nset && i < 4; i++) {
			double *a, sc, lo, hi;

			TRY(tw_cfg_param(c, o->set_name[i], &a, &sc, &lo, &hi));
			TRY(tw_cfg_param_enabled(c, o->set_name[i], "--set"));
			if (!(o->set_value[i] >= lo && o->set_value[i] <= hi))
				return tc_err(-EINVAL, "%s = %g: expected [%g, %g]", o->set_name[i],
					      o->set_value[i], lo, hi);
			TRY(tw_cfg_param_set(c, o->set_name[i], o->set_value[i]));
		}
		c->quiet = o->quiet;
	}
	if (c->gravel == TC_GRAVEL_MC && c->g_Ev_ratio != 1)
		return tc_err(-EINVAL, "gravel.Ev_ratio = %g: the mc gravel is isotropic (its "
				       "Mohr–Coulomb return is); 1, or the linear gravel",
			      c->g_Ev_ratio);
	if (o && o->cache_dir)
		TRY(tc_strlcpy(c->cache_dir, o->cache_dir, sizeof(c->cache_dir)));
	else
		TRY(default_cache_dir(c->cache_dir, sizeof(c->cache_dir)));
	return 0;
}

int tw_cfg_effects_text(const struct tw_cfg *c, char *buf, size_t n)
{
	return tw_cfg_effects_list(c, c->enabled, buf, n);
}

int tw_cfg_effects_list(const struct tw_cfg *c, const int *which, char *buf, size_t n)
{
	size_t len = 0;

	(void)c;
	buf[0] = '\0';
	for (int e = 0; e < tc_effect_count(); e++)
		if (which[e])
			len += (size_t)snprintf(buf + len, n > len ? n - len : 0, "%s%s",
						len ? "," : "", tc_effect_at(e)->name);
	return 0;
}
