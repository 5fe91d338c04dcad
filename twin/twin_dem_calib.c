/*
 * twin_dem_calib.c - `tcrig twin --calibrate-dem`: the DEM's micro-parameters fitted to the
 * lab's triaxial figures, as the study calibrated its DEM. The parameters (at most three, any of
 * twin_config.c's tw_params) and the targets (the gravel's material file: E_MPa, the
 * elastic-stage slope's median; friction_deg and cohesion_kPa, the Mohr–Coulomb envelope of the
 * three peaks) are named in twin.conf's dem_calibration block; each evaluation is the whole
 * triaxial test (twin_triaxial.c, tw_triaxial_run) with the consolidated samples kept while the
 * parameters leave them alone.
 *
 * The fit: GSL's nonlinear least squares (gsl_multifit_nlinear, trust region with
 * Levenberg–Marquardt steps), each residual the model's misfit over its tolerance, the
 * parameters bounded through a logistic map, the Jacobian by forward differences at a fixed
 * step in the mapped variable (about a tenth of a parameter's value: the DEM's figures carry
 * the packing's noise, which a step of GSL's default 1e-2 would differentiate). Least squares
 * rather than a root finder (gsl_multiroot) for the square case too: the targets are met
 * within tolerances, not exactly, the noisy figures have no exact root, and the same code
 * serves fewer parameters than targets. A fit that stops short (converged on the noise, or
 * stalled) starts again from its best point with the Jacobian's step doubled, up to RESTARTS
 * times. The fit stops at the first evaluation that meets every
 * target within its tolerance, and otherwise keeps the best point it evaluated; the values go
 * into twin.conf with the digits that give the same doubles back, so that `tcrig twin
 * --triaxial` reproduces that evaluation's figures exactly.
 */
#include "twin_internal.h"
#include "twin_triaxial.h"

#include <gsl/gsl_blas.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_vector.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* ---- the fit, on any model of the parameters -------------------------------------------- */

#define FD_STEP	 0.1 /* the Jacobian's first step in the mapped variable */
#define RESTARTS 3   /* a fit that stops short starts again from its best point, its step doubled */

/* v = lo + (hi − lo) / (1 + e^−x): monotone, never beyond the bounds (as twin_calib.c) */
static double bounded(double x, double lo, double hi)
{
	return lo + (hi - lo) / (1 + exp(-x));
}

static double unbounded(double v, double lo, double hi)
{
	double f = (v - lo) / (hi - lo);

	f = f < 1e-3 ? 1e-3 : f > 1 - 1e-3 ? 1 - 1e-3 : f;
	return log(f / (1 - f));
}

/* The worst |residual| of an evaluation (each over its tolerance). */
static double worst_of(const struct tw_fit *f, const double *out)
{
	double w = 0;

	for (int i = 0; i < f->nt; i++) {
		double r = fabs(out[i] - f->t[i].value) / f->t[i].tol;
		w = isfinite(r) && r > w ? r : isfinite(r) ? w : INFINITY;
	}
	return w;
}

/* A point the fit has evaluated already, within MEMO_CLOSE in every mapped variable (a
 * parameter within 0.1 % of an evaluated value): its figures again, not a new run. Near
 * its optimum the trust region shrinks its steps below the packing's noise and would spend
 * whole triaxial runs on points no different. */
#define MEMO_CLOSE 1e-3
static int recall(const struct tw_fit *f, const gsl_vector *x, double *out)
{
	for (int k = 0; k < f->nmemo; k++) {
		int same = 1;

		for (int i = 0; i < f->np; i++)
			same &= fabs(gsl_vector_get(x, (size_t)i) - f->memo_x[k][i]) < MEMO_CLOSE;
		if (same) {
			memcpy(out, f->memo_out[k], sizeof(double) * (size_t)f->nt);
			return 1;
		}
	}
	return 0;
}

static void remember(struct tw_fit *f, const gsl_vector *x, const double *out)
{
	int k = f->nmemo < TW_FIT_MEMO ? f->nmemo++ : f->evals % TW_FIT_MEMO;

	for (int i = 0; i < f->np; i++)
		f->memo_x[k][i] = gsl_vector_get(x, (size_t)i);
	memcpy(f->memo_out[k], out, sizeof(double) * (size_t)f->nt);
}

/* One evaluation at the mapped x: the model's figures, the best point kept. */
static int evaluate(struct tw_fit *f, const gsl_vector *x, double *out)
{
	double v[TW_FIT_MAX], w;
	int rc;

	if (f->done)
		return GSL_EBADFUNC; /* met: no more evaluations */
	if (f->evals >= f->max_evals) {
		f->out_of_evals = 1;
		return GSL_EBADFUNC;
	}
	if (recall(f, x, out))
		return 0;
	for (int i = 0; i < f->np; i++)
		v[i] = bounded(gsl_vector_get(x, (size_t)i), f->p[i].lo, f->p[i].hi);
	f->evals++;
	rc = f->eval(f->ctx, v, out);
	if (rc < 0) {
		f->rc = rc;
		return GSL_EBADFUNC;
	}
	remember(f, x, out);
	w = worst_of(f, out);
	if (f->log) {
		fprintf(f->log, "tcrig: twin: calibration evaluation %d:", f->evals);
		for (int i = 0; i < f->np; i++)
			fprintf(f->log, "%s %s = %.4g", i ? "," : "", f->p[i].name, v[i]);
		fprintf(f->log, " ->");
		for (int i = 0; i < f->nt; i++)
			fprintf(f->log, "%s %s %.4g (%.4g)", i ? "," : "", f->t[i].name, out[i],
				f->t[i].value);
		fprintf(f->log, "; worst misfit %.2f of its tolerance\n", w);
	}
	if (w < f->worst) {
		f->worst = w;
		memcpy(f->v, v, sizeof(v));
		memcpy(f->out, out, sizeof(double) * (size_t)f->nt);
		if (f->best)
			f->best(f->ctx);
	}
	if (w <= (f->stop_within > 0 ? f->stop_within : 1))
		f->done = 1;
	return 0;
}

static int fit_f(const gsl_vector *x, void *data, gsl_vector *r)
{
	struct tw_fit *f = data;
	double out[TW_FIT_MAX];

	if (evaluate(f, x, out) != 0)
		return GSL_EBADFUNC;
	/* a figure the model could not give (NaN) is a point far off, not the end of the fit */
	for (int i = 0; i < f->nt; i++)
		gsl_vector_set(r, (size_t)i,
			       isfinite(out[i]) ? (out[i] - f->t[i].value) / f->t[i].tol : 1e3);
	return GSL_SUCCESS;
}

/* fit_f that remembers the figures of the point GSL stands at (the Jacobian's base). */
static int fit_f_base(const gsl_vector *x, void *data, gsl_vector *r)
{
	struct tw_fit *f = data;
	int rc = fit_f(x, data, r);

	if (rc != GSL_SUCCESS)
		return rc;
	for (int i = 0; i < f->nt; i++)
		f->last_out[i] = gsl_vector_get(r, (size_t)i) * f->t[i].tol + f->t[i].value;
	for (int j = 0; j < f->np; j++)
		f->last_x[j] = gsl_vector_get(x, (size_t)j);
	return rc;
}

/* Forward differences at f->fd_step in each mapped variable, from r (the residuals at x). */
static int fit_df(const gsl_vector *x, void *data, gsl_matrix *J)
{
	struct tw_fit *f = data;
	gsl_vector *xh = gsl_vector_alloc(x->size), *r0 = gsl_vector_alloc((size_t)f->nt);
	gsl_vector *rh = gsl_vector_alloc((size_t)f->nt);
	int rc = GSL_SUCCESS;

	if (!xh || !r0 || !rh)
		rc = GSL_ENOMEM;
	/* GSL asks for the Jacobian where it last evaluated the model; else evaluate it there */
	for (int j = 0; j < f->np && rc == GSL_SUCCESS; j++)
		if (gsl_vector_get(x, (size_t)j) != f->last_x[j])
			rc = fit_f_base(x, f, r0);
	for (int i = 0; i < f->nt && rc == GSL_SUCCESS; i++)
		gsl_vector_set(r0, (size_t)i, (f->last_out[i] - f->t[i].value) / f->t[i].tol);
	for (int j = 0; j < f->np && rc == GSL_SUCCESS; j++) {
		gsl_vector_memcpy(xh, x);
		gsl_vector_set(xh, (size_t)j, gsl_vector_get(x, (size_t)j) + f->fd_step);
		rc = fit_f(xh, f, rh);
		for (int i = 0; i < f->nt && rc == GSL_SUCCESS; i++)
			gsl_matrix_set(
			    J, (size_t)i, (size_t)j,
			    (gsl_vector_get(rh, (size_t)i) - gsl_vector_get(r0, (size_t)i)) /
				f->fd_step);
	}
	gsl_vector_free(xh);
	gsl_vector_free(r0);
	gsl_vector_free(rh);
	return rc;
}

/* One run of GSL's trust region from x, until a target is met, it converges or stalls, or the
 * evaluations run out. */
static void fit_from(struct tw_fit *f, gsl_multifit_nlinear_workspace *w,
		     gsl_multifit_nlinear_fdf *fdf, gsl_vector *x)
{
	int info;

	if (gsl_multifit_nlinear_init(x, fdf, w) != GSL_SUCCESS)
		return;
	while (!f->done && f->iterations < 4 * f->max_evals) {
		int s = gsl_multifit_nlinear_iterate(w);

		f->iterations++;
		if (s != GSL_SUCCESS)
			return; /* met, out of evaluations, no progress, or the model failed */
		if (gsl_multifit_nlinear_test(1e-3, 1e-3, 1e-6, &info, w) == GSL_SUCCESS) {
			f->converged = 1;
			return;
		}
	}
}

int tw_fit_run(struct tw_fit *f)
{
	const gsl_multifit_nlinear_type *T = gsl_multifit_nlinear_trust;
	gsl_multifit_nlinear_parameters fp = gsl_multifit_nlinear_default_parameters();
	gsl_multifit_nlinear_fdf fdf = {0};
	gsl_multifit_nlinear_workspace *w;
	gsl_vector *x;
	int rc = 0;

	if (f->np < 1 || f->np > TW_FIT_MAX || f->nt < f->np || f->nt > TW_FIT_MAX)
		return tc_err(-EINVAL,
			      "calibration: %d parameter%s for %d target%s (one to %d "
			      "parameters, at least as many targets)",
			      f->np, f->np == 1 ? "" : "s", f->nt, f->nt == 1 ? "" : "s",
			      TW_FIT_MAX);
	f->worst = INFINITY;
	f->evals = f->done = f->out_of_evals = f->rc = f->iterations = f->nmemo = 0;
	f->restarts = f->converged = 0;
	f->fd_step = FD_STEP;
	fdf.f = fit_f_base;
	fdf.df = fit_df;
	fdf.n = (size_t)f->nt;
	fdf.p = (size_t)f->np;
	fdf.params = f;
	w = gsl_multifit_nlinear_alloc(T, &fp, (size_t)f->nt, (size_t)f->np);
	x = gsl_vector_alloc((size_t)f->np);
	if (!w || !x) {
		gsl_vector_free(x);
		if (w)
			gsl_multifit_nlinear_free(w);
		return tc_err(-ENOMEM, "calibration: out of memory");
	}
	for (int i = 0; i < f->np; i++)
		gsl_vector_set(x, (size_t)i, unbounded(f->p[i].start, f->p[i].lo, f->p[i].hi));
	fit_from(f, w, &fdf, x);
	/* Stopped short (converged on the packing's noise, or stalled): again from the best point
	 * with a coarser Jacobian, which sees the trend past the noise. */
	while (!f->done && !f->out_of_evals && f->rc == 0 && isfinite(f->worst) &&
	       f->restarts < RESTARTS) {
		f->restarts++;
		f->fd_step *= 2;
		for (int i = 0; i < f->np; i++)
			gsl_vector_set(x, (size_t)i, unbounded(f->v[i], f->p[i].lo, f->p[i].hi));
		if (f->log)
			fprintf(f->log,
				"tcrig: twin: calibration: again from the best point (worst misfit "
				"%.2f), the Jacobian's step doubled to %.2f\n",
				f->worst, f->fd_step);
		fit_from(f, w, &fdf, x);
	}
	gsl_vector_free(x);
	gsl_multifit_nlinear_free(w);
	if (f->rc < 0)
		rc = f->rc;
	else if (!isfinite(f->worst))
		rc = tc_err(-EDOM, "calibration: no evaluation gave figures to fit");
	f->met = rc == 0 && f->worst <= 1;
	return rc;
}

/* ---- the DEM on the triaxial test ------------------------------------------------------- */

static const struct target_def {
	const char *name, *what, *unit;
	double def_tol;
	int relative; /* the tolerance is a fraction of the target */
} target_defs[TW_DEM_TARGETS] = {
    /* the acceptance: slope within 10 %, φ within 1.5°, c within 15 % */
    {"E_MPa", "elastic-stage slope (median of the three tests)", "MPa", 0.10, 1},
    {"friction_deg", "friction angle of the peaks' envelope", "°", 1.5, 0},
    {"cohesion_kPa", "cohesion of the peaks' envelope", "kPa", 0.15, 1},
};

struct dem_eval {
	const struct tw_cfg *base;
	struct tc_dem_calib_result *res;
	struct tw_triax_cache cache;
	struct tc_triaxial_result *triax, *best; /* the last evaluation's test, the best's */
};

static void dem_eval_best(void *ctx)
{
	struct dem_eval *e = ctx;

	*e->best = *e->triax;
}

static void triax_figures(const struct tc_triaxial_result *t, double fig[TW_DEM_TARGETS])
{
	fig[0] = t->elastic_median_MPa;
	fig[1] = t->friction_deg;
	fig[2] = t->cohesion_kPa;
}

/* The config with the parameters set (config units, as tw_params names them). */
static int with_params(const struct tw_cfg *base, const struct tc_dem_calib_result *res,
		       const double *v, struct tw_cfg *c)
{
	*c = *base;
	for (int i = 0; i < res->nparam; i++) {
		int rc = tw_cfg_param_set(c, res->name[i], v[i]);

		if (rc < 0)
			return rc;
	}
	return 0;
}

static int dem_eval_run(void *ctx, const double *v, double *out)
{
	struct dem_eval *e = ctx;
	struct tc_dem_calib_result *res = e->res;
	struct tw_cfg c;
	double fig[TW_DEM_TARGETS];
	int rc = with_params(e->base, res, v, &c);

	if (rc >= 0)
		rc = tw_triaxial_run(&c, &e->cache, NULL, e->triax, NULL);
	if (rc == -EDOM) {
		/* peaks with no envelope (σ1 falling with σ3): no φ, c at this point */
		e->triax->friction_deg = e->triax->cohesion_kPa = NAN;
		rc = 0;
	}
	if (rc < 0)
		return rc;
	triax_figures(e->triax, fig);
	for (int i = 0; i < res->ntarget; i++)
		out[i] = fig[res->target[i]];
	if (res->nevals < TC_DEM_CALIB_MAX_EVALS) {
		struct tc_dem_calib_eval *ev = &res->eval[res->nevals++];

		memcpy(ev->value, v, sizeof(double) * (size_t)res->nparam);
		memcpy(ev->figure, fig, sizeof(fig));
		ev->wall_s = e->triax->wall_s;
		ev->cpu_s = e->triax->t[0].cpu_s + e->triax->t[1].cpu_s + e->triax->t[2].cpu_s;
		ev->reused = e->triax->t[0].reused;
	}
	return 0;
}

/* What the fit leaves as twin.conf has it: the DEM's other micro-parameters, kn/ks. */
static void fixed_text(struct tw_cfg *c, struct tc_dem_calib_result *res)
{
	static const char *const dem[] = {"dem.contact_modulus_MPa", "dem.friction",
					  "dem.rolling_friction", "dem.bond_tensile_kPa",
					  "dem.bond_shear_kPa"};
	size_t len = 0, n = sizeof(res->fixed);

	for (size_t k = 0; k < sizeof(dem) / sizeof(dem[0]); k++) {
		double *a, sc, lo, hi;
		int fitted = 0;

		for (int i = 0; i < res->nparam; i++)
			fitted |= strcmp(res->name[i], dem[k]) == 0 ||
				  (strcmp(res->name[i], "dem.bond_strength_kPa") == 0 &&
				   strncmp(dem[k], "dem.bond_", 9) == 0);
		if (fitted || tw_cfg_param(c, dem[k], &a, &sc, &lo, &hi) < 0)
			continue;
		len += (size_t)snprintf(res->fixed + len, n > len ? n - len : 0, "%s = %g, ",
					dem[k], *a / sc);
	}
	snprintf(res->fixed + len, n > len ? n - len : 0, "dem.kn_ks = %g, dem.damping = %g",
		 c->kn_ks, c->damping);
}

/* The dem_calibration block into res: parameters, their bounds and starts, the targets. */
static int setup(const struct tc_config *rig, struct tw_cfg *c, struct tc_dem_calib_result *res)
{
	const double lab[TW_DEM_TARGETS] = {rig->gravel.E_MPa, rig->gravel.friction_deg,
					    rig->gravel.cohesion_kPa};

	if (c->ndcal == 0)
		return tc_err(-EINVAL, "%s: twin.dem_calibration.params names no parameter",
			      c->path);
	res->nparam = c->ndcal;
	for (int i = 0; i < c->ndcal; i++) {
		double *a, sc;
		int rc;

		tc_strlcpy(res->name[i], c->dcal[i], sizeof(res->name[i]));
		rc = tw_cfg_param(c, c->dcal[i], &a, &sc, &res->lo[i], &res->hi[i]);
		if (rc < 0)
			return rc;
		res->start[i] = *a / sc;
	}
	res->ntarget = 0;
	for (int k = 0; k < TW_DEM_TARGETS; k++) {
		int i = res->ntarget;

		if (!c->dcal_target[k])
			continue;
		if (!isfinite(lab[k]))
			return tc_err(-EINVAL, "%s: gravel material has no %s to calibrate on",
				      rig->path, target_defs[k].name);
		res->target[i] = k;
		tc_strlcpy(res->target_name[i], target_defs[k].name, sizeof(res->target_name[i]));
		res->target_value[i] = lab[k];
		res->tolerance[i] = c->dcal_tol[k] * (target_defs[k].relative ? fabs(lab[k]) : 1);
		res->ntarget++;
	}
	memcpy(res->lab, lab, sizeof(lab));
	fixed_text(c, res);
	return 0;
}

/* The targets it missed, into msg. */
static void missed(const struct tc_dem_calib_result *res, char *msg, size_t n)
{
	size_t len = 0;

	msg[0] = '\0';
	for (int i = 0; i < res->ntarget; i++) {
		const struct target_def *d = &target_defs[res->target[i]];
		double m = res->figure[res->target[i]];

		if (fabs(m - res->target_value[i]) <= res->tolerance[i])
			continue;
		len += (size_t)snprintf(msg + len, n > len ? n - len : 0,
					"%s%s (%s) %.4g %s against %.4g ± %.3g", len ? "; " : "",
					d->name, d->what, m, d->unit, res->target_value[i],
					res->tolerance[i]);
	}
}

int tc_twin_calibrate_dem(const struct tc_config *rig, const struct tc_twin_opts *o,
			  struct tc_dem_calib_result *res, FILE *log)
{
	struct tw_cfg c;
	struct dem_eval e;
	struct tw_fit f;
	double w0 = tc_wall_now();
	int rc = tw_cfg_load(&c, rig, o);

	memset(res, 0, sizeof(*res));
	if (rc < 0)
		return rc;
	rc = setup(rig, &c, res);
	if (rc < 0)
		return rc;
	memset(&e, 0, sizeof(e));
	memset(&f, 0, sizeof(f));
	e.base = &c;
	e.res = res;
	e.triax = calloc(1, sizeof(*e.triax));
	e.best = calloc(1, sizeof(*e.best));
	if (!e.triax || !e.best) {
		free(e.triax);
		free(e.best);
		return tc_err(-ENOMEM, "calibration: out of memory");
	}
	f.np = res->nparam;
	f.nt = res->ntarget;
	for (int i = 0; i < f.np; i++)
		f.p[i] = (struct tw_fit_param){res->name[i], res->lo[i], res->hi[i], res->start[i]};
	for (int i = 0; i < f.nt; i++)
		f.t[i] = (struct tw_fit_target){res->target_name[i], res->target_value[i],
						res->tolerance[i]};
	f.eval = dem_eval_run;
	f.best = dem_eval_best;
	f.ctx = &e;
	f.log = log;
	f.max_evals = c.dcal_max_evals;
	f.stop_within = c.dcal_stop_within;
	rc = tw_fit_run(&f);
	if (rc >= 0) {
		/* the best point evaluated: its test's figures and the predictions */
		memcpy(res->value, f.v, sizeof(double) * (size_t)f.np);
		res->triax = *e.best;
		triax_figures(e.best, res->figure);
		res->met = f.met;
		missed(res, res->missed, sizeof(res->missed));
	}
	res->evaluations = f.evals;
	res->stopped = f.done		? "an evaluation met every target"
		       : f.out_of_evals ? "out of evaluations (dem_calibration.max_evaluations)"
		       : f.restarts >= RESTARTS ? "the fit made no more progress after its restarts"
		       : f.converged		? "the fit converged"
						: "the fit made no more progress";
	res->wall_s = tc_wall_now() - w0;
	snprintf(res->material, sizeof(res->material), "the gravel material \"%s\"",
		 rig->gravel.name);
	tw_triax_cache_free(&e.cache);
	free(e.triax);
	free(e.best);
	return rc;
}

const char *tc_dem_target_what(int k, const char **unit)
{
	if (k < 0 || k >= TW_DEM_TARGETS)
		return NULL;
	if (unit)
		*unit = target_defs[k].unit;
	return target_defs[k].what;
}

/* ---- writing it into twin.conf ---------------------------------------------------------- */

#define DEM_BEGIN "  # --- dem calibrated (written by `tcrig twin --calibrate-dem`"
#define DEM_END	  "  # --- end dem calibrated ---"

static char *read_whole(const char *path)
{
	FILE *f = fopen(path, "r");
	char *text;
	long len;

	if (!f) {
		tc_err(-errno, "%s: cannot read: %s", path, strerror(errno));
		return NULL;
	}
	fseek(f, 0, SEEK_END);
	len = ftell(f);
	fseek(f, 0, SEEK_SET);
	text = len >= 0 ? malloc((size_t)len + 1) : NULL;
	if (!text || fread(text, 1, (size_t)len, f) != (size_t)len) {
		fclose(f);
		free(text);
		tc_err(-EIO, "%s: cannot read", path);
		return NULL;
	}
	fclose(f);
	text[len] = '\0';
	return text;
}

/* The fewest digits that read back as v, with a decimal point (libconfig: a float). */
static const char *exact(double v, char *buf, size_t n)
{
	for (int prec = 6; prec <= 17; prec++) {
		snprintf(buf, n, "%.*g", prec, v);
		if (strtod(buf, NULL) == v)
			break;
	}
	if (!strpbrk(buf, ".eEn"))
		strncat(buf, ".0", n - strlen(buf) - 1);
	return buf;
}

static double median_eur(const struct tc_triaxial_result *t)
{
	double a = t->t[0].Eur_MPa, b = t->t[1].Eur_MPa, c = t->t[2].Eur_MPa;

	return a > b ? (b > c ? b : (a > c ? c : a)) : (a > c ? a : (b > c ? c : b));
}

static void write_block(FILE *f, const struct tc_dem_calib_result *res)
{
	char when[32];
	time_t now = time(NULL);
	struct tm tm;

	strftime(when, sizeof(when), "%Y-%m-%d %H:%M UTC", gmtime_r(&now, &tm));
	fprintf(f, "%s; do not edit by hand) ---\n", DEM_BEGIN);
	fprintf(f, "  # fitted %s to %s:", when, res->material);
	for (int i = 0; i < res->ntarget; i++) {
		const char *unit = "";
		const char *what = tc_dem_target_what(res->target[i], &unit);

		fprintf(f, "%s %s %.4g %s (± %.3g)", i ? "," : "", what, res->target_value[i], unit,
			res->tolerance[i]);
	}
	fprintf(f, ";\n  # %d triaxial runs, %.0f s\n  dem_calibrated = {\n", res->evaluations,
		res->wall_s);
	for (int i = 0; i < res->nparam; i++) {
		char name[64], num[32], *dot;

		tc_strlcpy(name, res->name[i], sizeof(name));
		dot = strchr(name, '.');
		if (dot)
			*dot = '_';
		fprintf(f, "    %s = %s;\n", name, exact(res->value[i], num, sizeof(num)));
	}
	fprintf(f, "  };\n  # at these values, the triaxial test gives:\n");
	for (int k = 0; k < TW_DEM_TARGETS; k++) {
		const char *unit = "", *what = tc_dem_target_what(k, &unit);
		int fitted = -1;

		for (int i = 0; i < res->ntarget; i++)
			if (res->target[i] == k)
				fitted = i;
		if (fitted >= 0)
			fprintf(f, "  #   %s %.4g %s (target %.4g, residual %+.3g)\n", what,
				res->figure[k], unit, res->target_value[fitted],
				res->figure[k] - res->target_value[fitted]);
		else
			fprintf(f, "  #   %s %.4g %s (a prediction; lab %.4g)\n", what,
				res->figure[k], unit, res->lab[k]);
	}
	fprintf(f, "  #   predictions: E50 %.4g MPa, unload-reload modulus %.4g MPa (medians)\n",
		res->triax.E_mean_MPa, median_eur(&res->triax));
}

/* The dem calibrated block's span in text: the markers there, and no values in it unless
 * force. */
static int dem_block(const char *path, char *text, int force, char **b, char **e)
{
	*b = strstr(text, DEM_BEGIN);
	*e = *b ? strstr(*b, DEM_END) : NULL;
	if (!*b || !*e)
		return tc_err(-EINVAL,
			      "%s: no dem calibrated block (the lines \"%s ...\" and "
			      "\"%s\")",
			      path, DEM_BEGIN, DEM_END);
	if (!force && strstr(*b, "dem_calibrated =") && strstr(*b, "dem_calibrated =") < *e)
		return tc_err(-EEXIST,
			      "%s holds a dem_calibrated block already: tcrig does not overwrite "
			      "it (give --force to replace it)",
			      path);
	return 0;
}

int tc_twin_dem_calibration_check(const char *path, int force)
{
	char *text = read_whole(path), *b, *e;
	int rc;

	if (!text)
		return -EIO;
	rc = dem_block(path, text, force, &b, &e);
	free(text);
	if (rc >= 0 && access(path, W_OK) < 0)
		rc = tc_err(-errno, "%s: cannot write: %s", path, strerror(errno));
	return rc;
}

int tc_twin_dem_calibration_write(const char *path, const struct tc_dem_calib_result *res,
				  int force)
{
	char *text = read_whole(path), *b, *e, tmp[TC_PATH_LEN * 2 + 16];
	int rc = 0, fd;
	struct stat st;
	FILE *f;

	if (!text)
		return -EIO;
	if (stat(path, &st) < 0)
		st.st_mode = 0644;
	rc = dem_block(path, text, force, &b, &e);
	if (rc < 0) {
		free(text);
		return rc;
	}
	snprintf(tmp, sizeof(tmp), "%s.partial-XXXXXX", path);
	fd = mkstemp(tmp);
	if (fd >= 0)
		fchmod(fd, st.st_mode & 07777); /* as the twin.conf it replaces */
	f = fd >= 0 ? fdopen(fd, "w") : NULL;
	if (!f) {
		rc = tc_err(-errno, "%s: cannot write: %s", tmp, strerror(errno));
		if (fd >= 0)
			close(fd);
		free(text);
		return rc;
	}
	fwrite(text, 1, (size_t)(b - text), f);
	write_block(f, res);
	fputs(e, f);
	if (fflush(f) != 0 || fsync(fileno(f)) != 0)
		rc = tc_err(-errno, "%s: cannot write: %s", tmp, strerror(errno));
	if (fclose(f) != 0 && rc == 0)
		rc = tc_err(-EIO, "%s: cannot write", tmp);
	if (rc == 0 && rename(tmp, path) < 0)
		rc = tc_err(-errno, "%s: cannot rename to %s: %s", tmp, path, strerror(errno));
	if (rc < 0)
		unlink(tmp);
	free(text);
	return rc;
}
