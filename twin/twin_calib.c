/*
 * twin_calib.c - fitting the twin to the lab, with GSL's nonlinear least squares
 * (gsl_multifit_nlinear, trust region, finite-difference Jacobian):
 *  - alpha_T to a mixture's free-beam rows (tcrig twin --fit-alpha): six parameters, six
 *    values, from the closed form of the free beam at the end of the hold;
 *  - the gravel and interlayer (tcrig twin --calibrate): at most three parameters, chosen in
 *    twin.conf, to the SMA13 composite rows (six α and three R), each evaluation three whole
 *    programs (to 0, −10 and −20 °C). The calibrated values go back to twin.conf's calibrated
 *    block; the other mixtures' composites are then predictions.
 * The calibration also reports the part of R that the gravel's thermal lag makes alone (the
 * composite's beam on a frictionless base, warmed and cooled through its gravel): the rest is
 * the gravel's mechanical restraint.
 */
#include "twin_internal.h"

#include <gsl/gsl_blas.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_vector.h>
#include <stdlib.h>
#include <string.h>

/* ---- alpha_T to the free rows -------------------------------------------------------------- */

struct alpha_fit {
	const struct tc_effect_ops *ops;
	double free_1_5[3], free_3_5[3]; /* the rows the closed form meets */
	const double *final_C;
	double T0;
};

/* p (unconstrained) -> alpha_T's parameters: the width through exp */
static void alpha_params(const gsl_vector *x, double p[6])
{
	for (int i = 0; i < 6; i++)
		p[i] = gsl_vector_get(x, (size_t)i);
	p[1] = 0.2 + exp(p[1]);
}

/* The closed form's α at an interval's gauge (g 0: 1/5, 1: 3/5). */
static double alpha_closed(const struct alpha_fit *a, const double p[6], int k, int g)
{
	double Tf = a->final_C[k];

	return a->ops->thermal_strain(p, Tf, a->T0, g ? 0.6 : 0.2, 0) / (Tf - a->T0);
}

static int alpha_f(const gsl_vector *x, void *data, gsl_vector *f)
{
	const struct alpha_fit *a = data;
	double p[6];

	alpha_params(x, p);
	for (int k = 0; k < TC_N_INTERVALS; k++)
		for (int g = 0; g < 2; g++) {
			double meas = g ? a->free_3_5[k] : a->free_1_5[k];

			gsl_vector_set(f, (size_t)(2 * k + g), (alpha_closed(a, p, k, g) - meas) / meas);
		}
	return GSL_SUCCESS;
}

/* The closed form fitted to a's rows from a few starting glass transitions (the fit is local):
 * the best within the parameters' bounds, and its largest relative misfit. */
static int fit_closed(const struct alpha_fit *a, const struct tc_config *rig, double out[6],
		      double *worst)
{
	const gsl_multifit_nlinear_type *T = gsl_multifit_nlinear_trust;
	gsl_multifit_nlinear_parameters fp = gsl_multifit_nlinear_default_parameters();
	gsl_multifit_nlinear_fdf fdf = {0};
	double best = INFINITY, bestp[6] = {0};

	fdf.f = alpha_f;
	fdf.n = 6;
	fdf.p = 6;
	fdf.params = (void *)a;
	for (int start = 0; start < 7; start++) {
		double Tg0 = 5 - 5 * start;
		gsl_multifit_nlinear_workspace *w = gsl_multifit_nlinear_alloc(T, &fp, 6, 6);
		gsl_vector *x = gsl_vector_alloc(6);
		double tan_last = (a->free_1_5[2] * 30 - a->free_1_5[1] * 20) / 10;
		double tan_last3 = (a->free_3_5[2] * 30 - a->free_3_5[1] * 20) / 10;
		double p[6], chi;
		int info;

		/* α_l at the top/bottom from 1/5 and 3/5 linearly */
		gsl_vector_set(x, 0, Tg0);
		gsl_vector_set(x, 1, log(3.0));
		gsl_vector_set(x, 2, a->free_1_5[0] + (a->free_1_5[0] - a->free_3_5[0]) / 2);
		gsl_vector_set(x, 3, a->free_1_5[0] - 2 * (a->free_1_5[0] - a->free_3_5[0]));
		gsl_vector_set(x, 4, tan_last + (tan_last - tan_last3) / 2);
		gsl_vector_set(x, 5, tan_last - 2 * (tan_last - tan_last3));
		gsl_multifit_nlinear_init(x, &fdf, w);
		gsl_multifit_nlinear_driver(200, 1e-12, 1e-12, 1e-12, NULL, NULL, &info, w);
		alpha_params(gsl_multifit_nlinear_position(w), p);
		chi = 0;
		for (int i = 0; i < 6; i++) {
			double v = fabs(gsl_vector_get(gsl_multifit_nlinear_residual(w), (size_t)i));
			if (v > chi)
				chi = v;
		}
		if (chi < best && p[0] > -60 && p[0] < 40 && p[1] <= 40) {
			int ok = 1;
			for (int i = 2; i < 6; i++)
				ok &= p[i] >= 0 && p[i] <= 300;
			if (ok) {
				best = chi;
				memcpy(bestp, p, sizeof(bestp));
			}
		}
		gsl_vector_free(x);
		gsl_multifit_nlinear_free(w);
	}
	if (!isfinite(best))
		return tc_err(-EDOM, "alpha_T: no fit within the parameters' bounds (material %s)",
			      rig->mixture.name);
	memcpy(out, bestp, sizeof(bestp));
	*worst = best;
	return 0;
}

/* The twin's free beams with alpha_T at p, its other effects as o enables them, over the three
 * programs (no gravel: the free beams do not touch one): α per interval at 1/5 and 3/5. */
static int twin_free_rows(const struct tc_config *rig, const struct tc_twin_opts *o,
			  const double p[6], double out[3][2])
{
	for (int k = 0; k < TC_N_INTERVALS; k++) {
		struct tc_config cfg;
		struct tc_twin_opts to = *o;
		struct tc_twin_model *tw = NULL;
		struct tc_twin_result res;
		double *t = NULL, *air = NULL;
		size_t n;
		int rc = tc_config_load_text(&cfg, rig->text, rig->path), seen = 0;

		if (rc < 0)
			return rc;
		tc_strlcpy(cfg.dir, rig->dir, sizeof(cfg.dir));
		rc = tc_config_set_final(&cfg, rig->mixture.ref.final_C[k]);
		to.gravel = "none";
		to.quiet = 1;
		if (rc >= 0)
			rc = tc_twin_create(&tw, &cfg, &to);
		if (rc >= 0)
			rc = tc_twin_set_effect(tw, "alpha_T", 1, p);
		if (rc >= 0)
			rc = tc_twin_program_history(&cfg, &t, &air, &n);
		if (rc >= 0)
			rc = tc_twin_run(tw, t, air, n, NULL, &res);
		for (int i = 0; rc >= 0 && i < res.nstrain; i++) {
			const struct tc_channel_cfg *ch = &cfg.ch[res.strain_idx[i]];

			if (strcmp(ch->specimen, "free") == 0) {
				out[k][ch->depth_frac < 0.4 ? 0 : 1] = res.alpha[i];
				seen |= ch->depth_frac < 0.4 ? 1 : 2;
			}
		}
		if (rc >= 0 && seen != 3)
			rc = tc_err(-EINVAL, "alpha_T: the rig has no free beam gauges at 1/5 and 3/5");
		free(t);
		free(air);
		tc_twin_destroy(tw);
		tc_config_free(&cfg);
		if (rc < 0)
			return rc;
	}
	return 0;
}

/* Rounds of the correction, and the twin's misfit at which it stops. */
#define ALPHA_ROUNDS 6
#define ALPHA_MET 5e-4

int tc_twin_fit_alpha(const struct tc_config *rig, const struct tc_twin_opts *o, double out[6],
		      struct tc_alpha_fit *fit)
{
	const struct tc_reference_alpha *r = &rig->mixture.ref;
	struct alpha_fit a = {tc_effect_find("alpha_T"), {0}, {0}, r->final_C, rig->program.initial_C};
	double p[6], worst, best = INFINITY;
	int rc;

	memset(fit, 0, sizeof(*fit));
	fit->twin_worst = NAN;
	if (!a.ops || !a.ops->thermal_strain)
		return tc_err(-ENOENT, "alpha_T is not in this build");
	for (int k = 0; k < TC_N_INTERVALS; k++) {
		if (!isfinite(r->free_1_5[k]) || !isfinite(r->free_3_5[k]))
			return tc_err(-EINVAL, "material %s: the fit needs both free rows at all three "
					       "intervals",
				      rig->mixture.name);
		a.free_1_5[k] = r->free_1_5[k];
		a.free_3_5[k] = r->free_3_5[k];
	}
	rc = fit_closed(&a, rig, p, &worst);
	if (rc < 0)
		return rc;
	fit->rounds = 1;
	fit->closed_worst = worst;
	memcpy(out, p, sizeof(p));
	if (!o)
		return 0;
	/* the twin's free beams against the rows; the rows the closed form meets corrected by
	 * the twin's departure from it (multiplicatively: the departure is a share of α), and
	 * fitted again, keeping the best the twin meets. The closed form's own misfit to the
	 * rows is the floor: the twin meets them as well as the form can. */
	for (;;) {
		double tw[3][2], tw_worst = 0;

		rc = twin_free_rows(rig, o, p, tw);
		if (rc < 0)
			return rc;
		for (int k = 0; k < TC_N_INTERVALS; k++)
			for (int g = 0; g < 2; g++) {
				double meas = g ? r->free_3_5[k] : r->free_1_5[k];
				double e = fabs(tw[k][g] / meas - 1);

				if (e > tw_worst)
					tw_worst = e;
			}
		if (getenv("TCRIG_TWIN_DEBUG"))
			fprintf(stderr, "alpha_T: round %d: closed form %.3f %%, the twin %.3f %% "
					"(%.2f %.2f %.2f / %.2f %.2f %.2f)\n",
				fit->rounds, 100 * worst, 100 * tw_worst, tw[0][0], tw[1][0], tw[2][0],
				tw[0][1], tw[1][1], tw[2][1]);
		if (fit->rounds > 1 && tw_worst > 0.98 * best)
			break; /* at the closed form's own floor */
		if (tw_worst < best) {
			best = tw_worst;
			memcpy(out, p, sizeof(p));
			memcpy(fit->twin, tw, sizeof(tw));
			fit->twin_worst = tw_worst;
			fit->closed_worst = worst;
		}
		if (tw_worst < ALPHA_MET || fit->rounds >= ALPHA_ROUNDS)
			break;
		/* the twin reads tw where the closed form reads closed: the closed form is to read
		 * the rows over that departure */
		for (int k = 0; k < TC_N_INTERVALS; k++) {
			a.free_1_5[k] = r->free_1_5[k] * alpha_closed(&a, p, k, 0) / tw[k][0];
			a.free_3_5[k] = r->free_3_5[k] * alpha_closed(&a, p, k, 1) / tw[k][1];
		}
		rc = fit_closed(&a, rig, p, &worst);
		if (rc < 0)
			return rc;
		fit->rounds++;
	}
	return 0;
}

/* ---- the gravel and interlayer to the SMA13 composite -------------------------------------- */

struct calib {
	const struct tc_config *rig;
	const struct tc_twin_opts *o;
	struct tc_calib_result *res;
	const char *gravel; /* the gravel model it runs (NULL: the twin's) */
	FILE *log;
	double alpha[3][2], R[3];
	int runs;
};

/* Runs the three programs with the parameters v (config units); α and R per interval. */
static int run_three(struct calib *cb, const double *v, const char *gravel, double alpha[3][2],
		     double R[3])
{
	for (int k = 0; k < TC_N_INTERVALS; k++) {
		struct tc_config cfg;
		struct tc_twin_opts o = *cb->o;
		struct tc_twin_model *tw = NULL;
		struct tc_twin_result res;
		double *t = NULL, *air = NULL;
		size_t n;
		int rc = tc_config_load_text(&cfg, cb->rig->text, cb->rig->path);

		if (rc < 0)
			return rc;
		tc_strlcpy(cfg.dir, cb->rig->dir, sizeof(cfg.dir));
		rc = tc_config_set_final(&cfg, cb->rig->mixture.ref.final_C[k]);
		o.nset = cb->res->nparam;
		for (int i = 0; i < o.nset; i++) {
			o.set_name[i] = cb->res->name[i];
			o.set_value[i] = v[i];
		}
		o.quiet = 1;
		if (gravel)
			o.gravel = gravel;
		if (rc >= 0)
			rc = tc_twin_create(&tw, &cfg, &o);
		if (rc >= 0)
			rc = tc_twin_program_history(&cfg, &t, &air, &n);
		if (rc >= 0)
			rc = tc_twin_run(tw, t, air, n, NULL, &res);
		if (rc >= 0) {
			for (int i = 0; i < res.nstrain; i++) {
				const struct tc_channel_cfg *ch = &cfg.ch[res.strain_idx[i]];
				if (strcmp(ch->specimen, "composite") == 0)
					alpha[k][ch->depth_frac < 0.4 ? 0 : 1] = res.alpha[i];
			}
			R[k] = res.R;
		}
		free(t);
		free(air);
		tc_twin_destroy(tw);
		tc_config_free(&cfg);
		cb->runs++;
		if (rc < 0)
			return rc;
	}
	return 0;
}

/* The fit runs on unbounded x; a parameter is v = lo + (hi − lo) / (1 + e^−x), monotone (a
 * periodic map such as lo + (hi − lo)(1 + sin x)/2 lets the fit wrap past a bound and back,
 * which it did with the optimum at a bound) and never beyond its physical range. */
static double bounded(double x, double lo, double hi)
{
	return lo + (hi - lo) / (1 + exp(-x));
}

static double unbounded(double v, double lo, double hi)
{
	double f = (v - lo) / (hi - lo);

	if (f < 1e-3)
		f = 1e-3;
	if (f > 1 - 1e-3)
		f = 1 - 1e-3;
	return log(f / (1 - f));
}

static int calib_f(const gsl_vector *x, void *data, gsl_vector *f)
{
	struct calib *cb = data;
	const struct tc_reference_alpha *r = &cb->rig->mixture.ref;
	double v[3], alpha[3][2], R[3];
	int rc;

	for (int i = 0; i < cb->res->nparam; i++) {
		double lo = cb->res->lo[i], hi = cb->res->hi[i];
		v[i] = bounded(gsl_vector_get(x, (size_t)i), lo, hi);
	}
	rc = run_three(cb, v, cb->gravel, alpha, R);
	if (rc < 0)
		return GSL_EBADFUNC;
	for (int k = 0; k < 3; k++) {
		gsl_vector_set(f, (size_t)(3 * k), (alpha[k][0] - r->composite_1_5[k]) /
							    r->composite_1_5[k]);
		gsl_vector_set(f, (size_t)(3 * k + 1), (alpha[k][1] - r->composite_3_5[k]) /
								r->composite_3_5[k]);
		/* R within 0.02 weighs as α within 3 % */
		gsl_vector_set(f, (size_t)(3 * k + 2), (R[k] - r->R[k]) * 0.03 / 0.02);
	}
	if (cb->log) {
		fprintf(cb->log, "tcrig: twin: calibration run %d:", cb->runs / 3);
		for (int i = 0; i < cb->res->nparam; i++)
			fprintf(cb->log, " %s = %.4g", cb->res->name[i], v[i]);
		fprintf(cb->log, " -> R %.3f %.3f %.3f\n", R[0], R[1], R[2]);
	}
	memcpy(cb->alpha, alpha, sizeof(alpha));
	memcpy(cb->R, R, sizeof(R));
	return GSL_SUCCESS;
}

int tc_twin_calibrate(const struct tc_config *rig, const struct tc_twin_opts *o,
		      struct tc_calib_result *res, FILE *log)
{
	const struct tc_reference_alpha *r = &rig->mixture.ref;
	struct tw_cfg c;
	struct calib cb = {rig, o, res, NULL, log, {{0}}, {0}, 0};
	double w0 = tc_wall_now(), v[3];
	int rc = tw_cfg_load(&c, rig, o);

	memset(res, 0, sizeof(*res));
	if (rc < 0)
		return rc;
	for (int k = 0; k < 3; k++)
		if (!isfinite(r->composite_1_5[k]) || !isfinite(r->composite_3_5[k]) ||
		    !isfinite(r->R[k]))
			return tc_err(-EINVAL, "--calibrate: mixture %s has no composite rows to "
					       "calibrate on (RIG.md gives them for SMA13)",
				      rig->mixture.name);
	if (c.ncal == 0)
		return tc_err(-EINVAL, "%s: twin.calibration.params names no parameter", c.path);
	for (int i = 0; i < c.ncal; i++) {
		char what[600];

		snprintf(what, sizeof(what), "%s: twin.calibration.params", c.path);
		rc = tw_cfg_param_enabled(&c, c.cal[i], what);
		if (rc < 0)
			return rc;
	}
	/* --gravel, else twin.calibration.gravel, else the twin's model */
	cb.gravel = o && o->gravel ? o->gravel
				   : c.cal_gravel >= 0 ? tc_gravel_name((enum tc_gravel_model)c.cal_gravel)
						       : NULL;
	if (log)
		fprintf(log, "tcrig: twin: calibrating with gravel %s\n",
			cb.gravel ? cb.gravel : tc_gravel_name(c.gravel));
	res->nparam = c.ncal;
	for (int i = 0; i < c.ncal; i++) {
		double *a, sc;

		tc_strlcpy(res->name[i], c.cal[i], sizeof(res->name[i]));
		tw_cfg_param(&c, c.cal[i], &a, &sc, &res->lo[i], &res->hi[i]);
		v[i] = *a / sc;
	}
	{
		const gsl_multifit_nlinear_type *T = gsl_multifit_nlinear_trust;
		gsl_multifit_nlinear_parameters fp = gsl_multifit_nlinear_default_parameters();
		gsl_multifit_nlinear_fdf fdf = {0};
		gsl_multifit_nlinear_workspace *w;
		gsl_vector *x = gsl_vector_alloc((size_t)res->nparam);
		int info;

		fdf.f = calib_f;
		fdf.n = 9;
		fdf.p = (size_t)res->nparam;
		fdf.params = &cb;
		fp.h_df = 1e-2; /* finite differences on the bounded parameters */
		w = gsl_multifit_nlinear_alloc(T, &fp, 9, (size_t)res->nparam);
		for (int i = 0; i < res->nparam; i++)
			gsl_vector_set(x, (size_t)i, unbounded(v[i], res->lo[i], res->hi[i]));
		gsl_multifit_nlinear_init(x, &fdf, w);
		rc = gsl_multifit_nlinear_driver(12, 1e-4, 1e-4, 1e-6, NULL, NULL, &info, w);
		for (int i = 0; i < res->nparam; i++) {
			double xi = gsl_vector_get(gsl_multifit_nlinear_position(w), (size_t)i);
			res->value[i] = bounded(xi, res->lo[i], res->hi[i]);
		}
		gsl_vector_free(x);
		gsl_multifit_nlinear_free(w);
		if (rc != GSL_SUCCESS && rc != GSL_EMAXITER && rc != GSL_ENOPROG)
			return tc_err(-EDOM, "--calibrate: the fit failed (%s)", gsl_strerror(rc));
	}
	/* the final point, and the thermal part of R */
	rc = run_three(&cb, res->value, cb.gravel, cb.alpha, cb.R);
	if (rc < 0)
		return rc;
	for (int k = 0; k < 3; k++) {
		res->alpha_meas[2 * k] = r->composite_1_5[k];
		res->alpha_meas[2 * k + 1] = r->composite_3_5[k];
		res->alpha_model[2 * k] = cb.alpha[k][0];
		res->alpha_model[2 * k + 1] = cb.alpha[k][1];
		res->R_meas[k] = r->R[k];
		res->R_model[k] = cb.R[k];
	}
	{
		double alpha[3][2], R[3];
		rc = run_three(&cb, res->value, "none", alpha, R);
		if (rc < 0)
			return rc;
		memcpy(res->R_thermal, R, sizeof(R));
	}
	res->runs = cb.runs;
	res->wall_s = tc_wall_now() - w0;
	return 0;
}

/* What the fitted values leave, as comments under the block: α's error at each gauge and R,
 * per interval. */
static void calibration_residuals(FILE *f, const struct tc_calib_result *res)
{
	static const char *const intervals[] = {"0", "-10", "-20"};

	for (int i = 0; i < res->nparam; i++) {
		double span = res->hi[i] - res->lo[i];

		/* the fit would go further than the parameter's physical range lets it */
		if (res->value[i] > res->hi[i] - 0.03 * span)
			fprintf(f, "  # %s ends at its upper bound (%g)\n", res->name[i], res->hi[i]);
		else if (res->value[i] < res->lo[i] + 0.03 * span)
			fprintf(f, "  # %s ends at its lower bound (%g)\n", res->name[i], res->lo[i]);
	}
	fprintf(f, "  # at these values, against RIG.md's SMA13 composite rows:\n");
	for (int k = 0; k < 3; k++) {
		double e1 = 100 * (res->alpha_model[2 * k] / res->alpha_meas[2 * k] - 1);
		double e3 = 100 * (res->alpha_model[2 * k + 1] / res->alpha_meas[2 * k + 1] - 1);

		fprintf(f, "  #   10→%s °C: α 1/5 %+.1f %%, 3/5 %+.1f %%, R %.3f (RIG.md %.2f)\n",
			intervals[k], e1, e3, res->R_model[k], res->R_meas[k]);
	}
}

int tc_twin_calibration_write(const char *path, const struct tc_calib_result *res)
{
	static const char *const begin = "  # --- calibrated (written by `tcrig twin --calibrate`";
	static const char *const end = "  # --- end calibrated ---";
	FILE *f = fopen(path, "r");
	char *text = NULL, *b, *e, tmp[TC_PATH_LEN * 2];
	long len;
	int rc = 0;

	if (!f)
		return tc_err(-errno, "%s: cannot read: %s", path, strerror(errno));
	fseek(f, 0, SEEK_END);
	len = ftell(f);
	fseek(f, 0, SEEK_SET);
	text = malloc((size_t)len + 1);
	if (!text || fread(text, 1, (size_t)len, f) != (size_t)len) {
		fclose(f);
		free(text);
		return tc_err(-EIO, "%s: cannot read", path);
	}
	fclose(f);
	text[len] = '\0';
	b = strstr(text, begin);
	e = b ? strstr(b, end) : NULL;
	if (!b || !e) {
		free(text);
		return tc_err(-EINVAL, "%s: no calibrated block (the lines \"%s ...\" and \"%s\")",
			      path, begin, end);
	}
	snprintf(tmp, sizeof(tmp), "%s.tmp", path);
	f = fopen(tmp, "w");
	if (!f) {
		free(text);
		return tc_err(-errno, "%s: cannot write: %s", tmp, strerror(errno));
	}
	fwrite(text, 1, (size_t)(b - text), f);
	fprintf(f, "%s; do not edit by hand) ---\n  calibrated = {\n", begin);
	for (int i = 0; i < res->nparam; i++) {
		char name[64], *dot;

		tc_strlcpy(name, res->name[i], sizeof(name));
		dot = strchr(name, '.');
		if (dot)
			*dot = '_';
		fprintf(f, "    %s = %.6g;\n", name, res->value[i]);
	}
	fprintf(f, "  };\n");
	calibration_residuals(f, res);
	fputs(e, f);
	if (fclose(f) != 0 || rename(tmp, path) < 0)
		rc = tc_err(-EIO, "%s: cannot write", path);
	free(text);
	return rc;
}
