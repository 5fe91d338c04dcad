/*
 * app_twin_interlayer.c - what `tcrig twin --interlayer-patch` prints: for a particle of the
 * cut size and one twice as large, the resolved layer of bonded spheres under the beam's face
 * against the DEM composite's coarse-grained bond, gap by gap over the coat's reach and on the
 * mean (the figure the layer's many particles add up to), as a table or one JSON object.
 */
#include "app.h"
#include "app_interlayer.h"

#include <jansson.h>

static const char *const fig_name[TC_IL_NFIG] = {
    "kn_tension_N_m",	  "kn_compression_N_m",	  "ks_N_m", "tensile_N", "shear_N",
    "rocking_top_Nm_rad", "rocking_centre_Nm_rad"};
static const char *const fig_label[TC_IL_NFIG] = {"normal stiffness, tension (N/m)",
						  "normal stiffness, compression (N/m)",
						  "shear stiffness (N/m)",
						  "tensile strength (N)",
						  "shear strength (N)",
						  "rocking about the top (N·m/rad)",
						  "rocking about the centre (N·m/rad)"};

static double diff_pct(const double v[2])
{
	return v[0] != 0 ? 100 * (v[1] / v[0] - 1) : NAN;
}

static json_t *row_json(const struct tc_il_row *r)
{
	json_t *o = json_object(), *f = json_object();

	json_object_set_new(o, "R_mm", json_real(r->R_mm));
	if (isfinite(r->gap_mm))
		json_object_set_new(o, "gap_mm", json_real(r->gap_mm));
	json_object_set_new(o, "spheres", json_integer(r->spheres));
	json_object_set_new(o, "bonds", json_integer(r->bonds));
	json_object_set_new(o, "cover", json_real(r->cover));
	for (int k = 0; k < TC_IL_NFIG; k++) {
		json_t *v = json_object();
		json_object_set_new(v, "resolved", json_real(r->v[k][0]));
		json_object_set_new(v, "coarse", json_real(r->v[k][1]));
		json_object_set_new(v, "diff_pct", json_real(diff_pct(r->v[k])));
		json_object_set_new(f, fig_name[k], v);
	}
	json_object_set_new(o, "figures", f);
	return o;
}

int tc_interlayer_patch_print_json(const struct tc_il_table *t)
{
	json_t *o = json_object(), *ps = json_array();
	char *s;

	json_object_set_new(o, "thickness_mm", json_real(t->thickness_mm));
	for (int i = 0; i < 2; i++) {
		json_t *p = row_json(&t->mean[i]), *rows = json_array();
		for (int k = 0; k < TC_IL_GAPS; k++)
			json_array_append_new(rows, row_json(&t->row[i][k]));
		json_object_set_new(p, "gaps", rows);
		json_array_append_new(ps, p);
	}
	json_object_set_new(o, "particles", ps);
	json_object_set_new(o, "wall_s", json_real(t->wall_s));
	s = json_dumps(o, JSON_INDENT(1) | JSON_REAL_PRECISION(6));
	json_decref(o);
	if (!s)
		return tc_err(-ENOMEM, "tcrig twin: out of memory for the JSON output");
	printf("%s\n", s);
	free(s);
	return 0;
}

void tc_interlayer_patch_print_human(const struct tc_il_table *t)
{
	printf(
	    "interlayer patch test: a coat %.2f mm thick of bonded 0.5-1.0 mm spheres under the "
	    "face,\nresolved against the DEM composite's coarse-grained bond (wall time %.1f s)\n",
	    t->thickness_mm, t->wall_s);
	for (int i = 0; i < 2; i++) {
		const struct tc_il_row *m = &t->mean[i];

		printf(
		    "\nparticle of %.1f mm, the mean over %d gaps from %.3f to %.3f mm (%d spheres "
		    "in all, their cover %.2f):\n",
		    2 * m->R_mm, TC_IL_GAPS, t->row[i][0].gap_mm, t->row[i][TC_IL_GAPS - 1].gap_mm,
		    m->spheres, m->cover);
		printf("  %-36s %12s %12s %8s\n", "", "resolved", "coarse", "diff");
		for (int k = 0; k < TC_IL_NFIG; k++)
			printf("  %-36s %12.4g %12.4g %+7.1f%%\n", fig_label[k], m->v[k][0],
			       m->v[k][1], diff_pct(m->v[k]));
		printf("  by gap (mm): normal, shear stiffness; tensile, shear strength (diff)\n");
		for (int g = 0; g < TC_IL_GAPS; g++) {
			const struct tc_il_row *r = &t->row[i][g];
			printf("    %.3f  %3d spheres  %+7.1f%% %+7.1f%%  %+7.1f%% %+7.1f%%\n",
			       r->gap_mm, r->spheres, diff_pct(r->v[TC_IL_KT]),
			       diff_pct(r->v[TC_IL_KS]), diff_pct(r->v[TC_IL_FT]),
			       diff_pct(r->v[TC_IL_FS]));
		}
	}
	printf("\nThe coarse bond has one normal stiffness (the bonds' own: compression closes the "
	       "contacts beside them)\nand no moment of its own (docs/twin-dem.md, the "
	       "interlayer).\n");
}
