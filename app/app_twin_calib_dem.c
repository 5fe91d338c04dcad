/*
 * app_twin_calib_dem.c - what `tcrig twin --calibrate-dem` prints and writes: which of the DEM's
 * micro-parameters it fits to which of the gravel material's triaxial figures, what it leaves
 * fixed and what stays a prediction; the fitted values, the figures against the targets and the
 * residuals (a table, or one JSON object with every evaluation); the values written into
 * twin.conf's dem calibrated block only when every target is met (docs/twin-triaxial.md).
 */
#include "app.h"
#include "app_triaxial.h"

#include <jansson.h>
#include <stdlib.h>
#include <string.h>

static json_t *num(double v)
{
	return isfinite(v) ? json_real(v) : json_null();
}

static int is_target(const struct tc_dem_calib_result *r, int k, int *i)
{
	for (*i = 0; *i < r->ntarget; (*i)++)
		if (r->target[*i] == k)
			return 1;
	return 0;
}

static const char *const figure_names[TW_DEM_TARGETS] = {"E_MPa", "friction_deg", "cohesion_kPa"};

static json_t *figures_json(const struct tc_dem_calib_result *r)
{
	json_t *a = json_array();

	for (int k = 0; k < TW_DEM_TARGETS; k++) {
		json_t *o = json_object();
		const char *unit, *what = tc_dem_target_what(k, &unit);
		int i, t = is_target(r, k, &i);

		json_object_set_new(o, "name", json_string(figure_names[k]));
		json_object_set_new(o, "what", json_string(what));
		json_object_set_new(o, "model", num(r->figure[k]));
		json_object_set_new(o, "lab", num(r->lab[k]));
		json_object_set_new(o, "fitted", json_boolean(t));
		if (t) {
			json_object_set_new(o, "tolerance", json_real(r->tolerance[i]));
			json_object_set_new(o, "residual", num(r->figure[k] - r->target_value[i]));
			json_object_set_new(o, "met",
					    json_boolean(fabs(r->figure[k] - r->target_value[i]) <=
							 r->tolerance[i]));
		}
		json_array_append_new(a, o);
	}
	return a;
}

static json_t *result_json(const struct tc_dem_calib_result *r, const char *written)
{
	json_t *o = json_object(), *p = json_array(), *ev = json_array(), *pred = json_object();

	for (int i = 0; i < r->nparam; i++)
		json_array_append_new(p, json_pack("{s:s, s:f, s:f, s:f, s:f}", "name", r->name[i],
						   "value", r->value[i], "start", r->start[i], "lo",
						   r->lo[i], "hi", r->hi[i]));
	for (int e = 0; e < r->nevals; e++) {
		json_t *v = json_array();

		for (int i = 0; i < r->nparam; i++)
			json_array_append_new(v, json_real(r->eval[e].value[i]));
		json_array_append_new(ev,
				      json_pack("{s:o, s:o, s:o, s:o, s:f, s:o, s:b}", "values", v,
						"E_MPa", num(r->eval[e].figure[0]), "friction_deg",
						num(r->eval[e].figure[1]), "cohesion_kPa",
						num(r->eval[e].figure[2]), "wall_s",
						r->eval[e].wall_s, "cpu_s", num(r->eval[e].cpu_s),
						"consolidation_reused", r->eval[e].reused));
	}
	json_object_set_new(pred, "E50_MPa", num(r->triax.E_mean_MPa));
	json_object_set_new(o, "params", p);
	json_object_set_new(o, "figures", figures_json(r));
	json_object_set_new(o, "predictions", pred);
	json_object_set_new(o, "fixed", json_string(r->fixed));
	json_object_set_new(o, "met", json_boolean(r->met));
	json_object_set_new(o, "stopped", json_string(r->stopped));
	json_object_set_new(o, "evaluations", json_integer(r->evaluations));
	json_object_set_new(o, "evaluation", ev);
	json_object_set_new(o, "material", json_string(r->material));
	json_object_set_new(o, "written", written ? json_string(written) : json_null());
	json_object_set_new(o, "wall_s", json_real(r->wall_s));
	return o;
}

static void print_plan(const struct tc_dem_calib_result *r)
{
	printf("DEM calibration on the triaxial test: %d parameter%s fitted to %d figure%s of %s\n",
	       r->nparam, r->nparam == 1 ? "" : "s", r->ntarget, r->ntarget == 1 ? "" : "s",
	       r->material);
	printf("  fixed (twin.conf): %s\n", r->fixed);
	printf("  predictions (not fitted): E50, the unload-reload modulus");
	for (int k = 0; k < TW_DEM_TARGETS; k++) {
		int i;

		if (!is_target(r, k, &i))
			printf(", %s", tc_dem_target_what(k, NULL));
	}
	printf(", the composite\n");
}

static void print_human(const struct tc_dem_calib_result *r, const char *written)
{
	print_plan(r);
	printf("  %d triaxial runs, %.1f s; stopped: %s\n", r->evaluations, r->wall_s, r->stopped);
	printf("  %-26s %12s %10s   %s\n", "parameter", "value", "start", "bounds");
	for (int i = 0; i < r->nparam; i++)
		printf("  %-26s %12.5g %10.4g   [%g, %g]\n", r->name[i], r->value[i], r->start[i],
		       r->lo[i], r->hi[i]);
	printf("  %-14s %10s %10s %10s %10s  %s\n", "figure", "DEM", "lab", "tolerance", "residual",
	       "");
	for (int k = 0; k < TW_DEM_TARGETS; k++) {
		int i;

		if (is_target(r, k, &i)) {
			double res = r->figure[k] - r->target_value[i];

			printf("  %-14s %10.4g %10.4g %10.3g %+10.3g  %s\n", figure_names[k],
			       r->figure[k], r->lab[k], r->tolerance[i], res,
			       fabs(res) <= r->tolerance[i] ? "met" : "NOT met");
		} else {
			printf("  %-14s %10.4g %10.4g %10s %10s  prediction\n", figure_names[k],
			       r->figure[k], r->lab[k], "-", "-");
		}
	}
	printf("  %-14s %10.4g %10s %10s %10s  prediction\n", "E50_MPa", r->triax.E_mean_MPa, "-",
	       "-", "-");
	if (written)
		printf("written to %s (dem_calibrated)\n", written);
	else
		printf("nothing written\n");
}

int tc_twin_calibrate_dem_cmd(const struct tc_config *cfg, const struct tc_twin_opts *o,
			      const char *path, int json, int force)
{
	struct tc_dem_calib_result *r = calloc(1, sizeof(*r));
	int rc = r ? 0 : -ENOMEM;
	const char *written = NULL;

	/* what would refuse the write is refused before the fit runs */
	if (rc >= 0)
		rc = tc_twin_dem_calibration_check(path, force);
	if (rc >= 0)
		rc = tc_output_folder_ok(path);
	if (rc >= 0)
		rc = tc_twin_calibrate_dem(cfg, o, r, o->quiet ? NULL : stderr);
	if (rc >= 0 && r->met) {
		rc = tc_twin_dem_calibration_write(path, r, force);
		written = rc >= 0 ? path : NULL;
	}
	if (rc >= 0 && json) {
		json_t *j = result_json(r, written);
		char *s = json_dumps(j, JSON_REAL_PRECISION(6));

		json_decref(j);
		if (s)
			printf("%s\n", s);
		free(s);
	} else if (rc >= 0) {
		print_human(r, written);
	}
	if (rc >= 0 && !r->met) {
		fprintf(stderr,
			"tcrig: calibrate-dem: the targets are not met after %d triaxial runs "
			"(%s): %s; nothing written to %s\n",
			r->evaluations, r->stopped, r->missed, path);
		rc = 1;
	}
	free(r);
	return rc;
}
