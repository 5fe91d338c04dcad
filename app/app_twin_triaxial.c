/*
 * app_twin_triaxial.c - what `tcrig twin --triaxial` prints: the table of the three tests and the
 * envelope beside the gravel's material file (the lab's E, φ, c), the same as one JSON object
 * with each test's curve (--json), and a self-contained HTML page (--report FILE.html: the three
 * curves plotted with the vendored dygraphs, the table against the lab; it opens offline).
 */
#include "app.h"
#include "app_triaxial.h"
#include "app_watch.h"

#include <jansson.h>
#include <stdlib.h>
#include <string.h>

/* The inertial number below which a granular flow is quasi-static (GDR MiDi 2004). */
#define QUASI_STATIC_I 1e-3

static json_t *num(double v)
{
	return isfinite(v) ? json_real(v) : json_null();
}

static double worst_inertial(const struct tc_triaxial_result *r)
{
	double w = 0;

	for (int i = 0; i < r->n; i++)
		if (r->t[i].inertial_max > w)
			w = r->t[i].inertial_max;
	return w;
}

static json_t *curve_json(const struct tc_triaxial_test *t)
{
	json_t *c = json_object(), *e = json_array(), *q = json_array(), *v = json_array();

	for (int k = 0; k < t->npoints; k++) {
		json_array_append_new(e, json_real(t->strain[k]));
		json_array_append_new(q, json_real(t->deviator_kPa[k]));
		json_array_append_new(v, json_real(t->volumetric[k]));
	}
	json_object_set_new(c, "strain", e);
	json_object_set_new(c, "deviator_kPa", q);
	json_object_set_new(c, "volumetric", v);
	return c;
}

static json_t *test_json(const struct tc_triaxial_test *t)
{
	json_t *e = json_object();

	json_object_set_new(e, "confining_kPa", json_real(t->confining_kPa));
	json_object_set_new(e, "peak_deviator_kPa", num(t->peak_deviator_kPa));
	json_object_set_new(e, "peak_strain", num(t->peak_strain));
	json_object_set_new(e, "elastic_MPa", num(t->elastic_MPa));
	json_object_set_new(e, "E50_MPa", num(t->E50_MPa));
	json_object_set_new(e, "E_MPa", num(t->E50_MPa));
	json_object_set_new(e, "Eur_MPa", num(t->Eur_MPa));
	json_object_set_new(e, "ur_strain", num(t->ur_strain));
	json_object_set_new(e, "ur_amplitude", num(t->ur_amplitude));
	json_object_set_new(e, "servo_max", num(t->servo_max));
	json_object_set_new(e, "servo_rms", num(t->servo_rms));
	json_object_set_new(e, "servo_mean_max", num(t->servo_mean_max));
	json_object_set_new(e, "servo_mean_rms", num(t->servo_mean_rms));
	json_object_set_new(e, "servo_to_peak_max", num(t->servo_peak_max));
	json_object_set_new(e, "servo_to_peak_mean_rms", num(t->servo_peak_mean_rms));
	json_object_set_new(e, "inertial_max", num(t->inertial_max));
	json_object_set_new(e, "max_strain", num(t->max_strain));
	json_object_set_new(e, "porosity", num(t->porosity));
	json_object_set_new(e, "porosity_interior", num(t->porosity_interior));
	json_object_set_new(e, "particles", json_integer(t->particles));
	json_object_set_new(e, "bonds", json_integer(t->bonds));
	json_object_set_new(e, "bonds_intact", json_integer(t->bonds_intact));
	json_object_set_new(e, "wall_s", json_real(t->wall_s));
	json_object_set_new(e, "consolidate_s", json_real(t->consolidate_s));
	json_object_set_new(e, "shear_s", json_real(t->shear_s));
	json_object_set_new(e, "cpu_s", num(t->cpu_s));
	json_object_set_new(e, "curve", curve_json(t));
	return e;
}

static json_t *result_json(const struct tc_triaxial_result *r)
{
	json_t *o = json_object(), *arr = json_array(), *lab = json_object(), *env = json_object(),
	       *qs = json_object();
	double I = worst_inertial(r);

	for (int i = 0; i < r->n; i++)
		json_array_append_new(arr, test_json(&r->t[i]));
	json_object_set_new(o, "tests", arr);
	json_object_set_new(o, "E_MPa", num(r->E_mean_MPa));
	json_object_set_new(o, "elastic_MPa", num(r->elastic_median_MPa));
	json_object_set_new(o, "friction_deg", num(r->friction_deg));
	json_object_set_new(o, "cohesion_kPa", num(r->cohesion_kPa));
	json_object_set_new(env, "method", json_string("least squares of sigma1 = N sigma3 + b"));
	json_object_set_new(env, "rms_kPa", num(r->fit_rms_kPa));
	json_object_set_new(o, "envelope", env);
	json_object_set_new(lab, "E_MPa", num(r->lab_E_MPa));
	json_object_set_new(lab, "friction_deg", num(r->lab_friction_deg));
	json_object_set_new(lab, "cohesion_kPa", num(r->lab_cohesion_kPa));
	json_object_set_new(o, "lab", lab);
	json_object_set_new(qs, "inertial_max", num(I));
	json_object_set_new(qs, "limit", json_real(QUASI_STATIC_I));
	json_object_set_new(qs, "ok", json_boolean(I < QUASI_STATIC_I));
	json_object_set_new(o, "quasi_static", qs);
	json_object_set_new(o, "particles", json_integer(r->particles));
	json_object_set_new(o, "wall_s", json_real(r->wall_s));
	return o;
}

int tc_triaxial_print_json(const struct tc_triaxial_result *r)
{
	json_t *o = result_json(r);
	char *s = json_dumps(o, JSON_REAL_PRECISION(6));

	json_decref(o);
	if (!s)
		return -ENOMEM;
	printf("%s\n", s);
	free(s);
	return 0;
}

void tc_triaxial_print_human(const struct tc_triaxial_result *r)
{
	double I = worst_inertial(r);

	printf("triaxial test of the DEM packing (%d particles a sample), wall time %.1f s:\n",
	       r->particles, r->wall_s);
	printf("  σ3 (kPa)  peak q (kPa)  at ε (%%)  elastic (MPa)  E50 (MPa)  Eur (MPa)  "
	       "servo max (%%)  wall (s)\n");
	for (int i = 0; i < r->n; i++) {
		const struct tc_triaxial_test *t = &r->t[i];

		printf("  %8.1f %13.1f %9.2f %14.1f %10.1f %10.1f %14.2f %9.1f\n", t->confining_kPa,
		       t->peak_deviator_kPa, 100 * t->peak_strain, t->elastic_MPa, t->E50_MPa,
		       t->Eur_MPa, 100 * t->servo_max, t->wall_s);
	}
	printf("  elastic-stage slope %.0f MPa, E50 %.0f MPa (lab E %.0f), friction angle %.1f° "
	       "(%.1f), cohesion %.1f kPa (%.1f)\n",
	       r->elastic_median_MPa, r->E_mean_MPa, r->lab_E_MPa, r->friction_deg,
	       r->lab_friction_deg, r->cohesion_kPa, r->lab_cohesion_kPa);
	printf("  quasi-static: inertial number at most %.1e (%s %.0e)\n", I,
	       I < QUASI_STATIC_I ? "below" : "NOT below", QUASI_STATIC_I);
}

static void cell(FILE *out, const char *fmt, double v)
{
	fputs("<td>", out);
	if (isfinite(v))
		fprintf(out, fmt, v);
	else
		fputs("—", out);
	fputs("</td>", out);
}

static void write_table(FILE *out, const struct tc_triaxial_result *r)
{
	fputs("<table id=\"triax-table\"><thead><tr><th>σ3 (kPa)</th><th>peak deviator (kPa)</th>"
	      "<th>at axial strain (%)</th><th>elastic-stage slope (MPa)</th><th>E50 (MPa)</th>"
	      "<th>Eur (MPa)</th><th>servo max (%)</th><th>inertial number</th></tr></thead>"
	      "<tbody>\n",
	      out);
	for (int i = 0; i < r->n; i++) {
		const struct tc_triaxial_test *t = &r->t[i];

		fputs("<tr>", out);
		cell(out, "%.1f", t->confining_kPa);
		cell(out, "%.1f", t->peak_deviator_kPa);
		cell(out, "%.2f", 100 * t->peak_strain);
		cell(out, "%.1f", t->elastic_MPa);
		cell(out, "%.1f", t->E50_MPa);
		cell(out, "%.1f", t->Eur_MPa);
		cell(out, "%.2f", 100 * t->servo_max);
		cell(out, "%.1e", t->inertial_max);
		fputs("</tr>\n", out);
	}
	fputs("</tbody></table>\n<table id=\"triax-lab\"><thead><tr><th></th><th>DEM</th>"
	      "<th>lab</th></tr></thead><tbody>\n<tr><td>E (MPa): elastic-stage slope, median</td>",
	      out);
	cell(out, "%.0f", r->elastic_median_MPa);
	cell(out, "%.0f", r->lab_E_MPa);
	fputs("</tr>\n<tr><td>E50 (MPa), median</td>", out);
	cell(out, "%.0f", r->E_mean_MPa);
	cell(out, "%.0f", r->lab_E_MPa);
	fputs("</tr>\n<tr><td>friction angle φ (°)</td>", out);
	cell(out, "%.1f", r->friction_deg);
	cell(out, "%.1f", r->lab_friction_deg);
	fputs("</tr>\n<tr><td>cohesion c (kPa)</td>", out);
	cell(out, "%.1f", r->cohesion_kPa);
	cell(out, "%.1f", r->lab_cohesion_kPa);
	fputs("</tr>\n</tbody></table>\n", out);
}

/* The three curves on one plot: the page's script merges them by strain (null where a curve
 * has no point), dygraphs joins each series over the gaps. */
static const char plot_js[] =
    "(function () {\n"
    "\tvar d = JSON.parse(document.getElementById(\"tc-triax\").textContent);\n"
    "\tvar rows = [], labels = [\"axial strain (%)\"];\n"
    "\td.tests.forEach(function (t, i) {\n"
    "\t\tlabels.push(\"σ3 \" + t.confining_kPa + \" kPa\");\n"
    "\t\tt.curve.strain.forEach(function (e, k) {\n"
    "\t\t\tvar row = [100 * e];\n"
    "\t\t\tfor (var j = 0; j < d.tests.length; j++)\n"
    "\t\t\t\trow.push(j === i ? t.curve.deviator_kPa[k] : null);\n"
    "\t\t\trows.push(row);\n"
    "\t\t});\n"
    "\t});\n"
    "\trows.sort(function (a, b) { return a[0] - b[0]; });\n"
    "\tnew Dygraph(document.getElementById(\"triax-plot\"), rows, {labels: labels,\n"
    "\t\tconnectSeparatedPoints: true, xlabel: \"axial strain (%)\",\n"
    "\t\tylabel: \"deviator stress q (kPa)\", legend: \"always\"});\n"
    "\tdocument.body.setAttribute(\"data-ready\", \"1\");\n"
    "})();\n";

static int write_page(FILE *out, const struct tc_triaxial_result *r)
{
	json_t *o = result_json(r);
	char *s = json_dumps(o, JSON_REAL_PRECISION(6) | JSON_ESCAPE_SLASH);

	json_decref(o);
	if (!s)
		return -ENOMEM;
	fputs("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
	      "<title>tcrig: triaxial test of the DEM gravel</title>\n",
	      out);
	tc_web_inline(out, "style", "dygraph.min.css");
	tc_web_inline(out, "style", "style.css");
	fputs("</head>\n<body class=\"report\">\n<header class=\"top\"><h1>Triaxial test of the "
	      "DEM gravel</h1></header>\n<main>\n<section class=\"card wide\" id=\"sec-triax\">\n",
	      out);
	fprintf(
	    out,
	    "<p>Three servo-controlled tests of a %d-particle sample, wall time %.1f s. "
	    "Mohr–Coulomb envelope: least squares of σ1 = N σ3 + b over the three peaks "
	    "(residual %.2f kPa). Largest inertial number %.1e (quasi-static below %.0e).</p>\n",
	    r->particles, r->wall_s, r->fit_rms_kPa, worst_inertial(r), QUASI_STATIC_I);
	write_table(out, r);
	fputs("<div id=\"triax-plot\" style=\"width:100%;height:420px\"></div>\n</section>\n"
	      "</main>\n<script type=\"application/json\" id=\"tc-triax\">",
	      out);
	fputs(s, out);
	free(s);
	fputs("</script>\n", out);
	tc_web_inline(out, "script", "dygraph.min.js");
	fprintf(out, "<script>\n%s</script>\n</body>\n</html>\n", plot_js);
	return ferror(out) ? -EIO : 0;
}

int tc_triaxial_report_check(const char *path, int force)
{
	int exists = 0, rc = tc_output_check(path, force, &exists);

	if (rc < 0)
		return rc;
	return tc_web_load_dygraphs();
}

int tc_triaxial_write_report(const struct tc_triaxial_result *r, const char *path, int force)
{
	char tmp[TC_PATH_LEN + 32];
	FILE *out = tc_output_create_temp(path, tmp, sizeof(tmp));
	int rc;

	if (!out)
		return -EIO;
	rc = write_page(out, r);
	if (fclose(out) != 0 && rc >= 0)
		rc = tc_err(-EIO, "%s: cannot write: %s", path, strerror(errno));
	else if (rc < 0)
		rc = tc_err(rc, "%s: write failed", tmp);
	if (rc >= 0)
		rc = tc_output_commit(tmp, path, force);
	if (rc < 0)
		remove(tmp);
	return rc;
}
