/*
 * app_twin_cmd.c - `tcrig twin`: runs the twin along the test program and reports α per gauge and
 * R at the end of the final hold beside RIG.md's measurements; with --vtk it writes ParaView
 * files over time; --calibrate fits the gravel and interlayer to the SMA13 composite rows and
 * writes them to twin.conf; --triaxial runs a simulated triaxial test of the DEM packing.
 */
#include "app.h"
#include "../twin/twin.h"
#include "app_interlayer.h"
#include "app_triaxial.h"

#include <getopt.h>
#include <jansson.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

static void usage(FILE *f)
{
	fprintf(f, "usage: tcrig twin [-c twin.conf] [--rig rig.conf] [--mixture SMA13|AC16|AC20]\n"
		   "                  [--final T] [--gravel dem|linear|mc] [--effects a,b] [--json]\n"
		   "                  [--vtk DIR] [--zone MM] [--size-cut MM] [--cache DIR]\n"
		   "                  [--set dem.contact_modulus_MPa=V ...]\n"
		   "       tcrig twin --calibrate [-c twin.conf] [--gravel G]\n"
		   "       tcrig twin --triaxial [--json] [--size-cut MM] [--report FILE.html [--force]]\n"
		   "                  [--export-sample DIR]\n"
		   "       tcrig twin --interlayer-patch [--json]\n"
		   "       tcrig twin --calibrate-dem [-c twin.conf] [--json] [--force]\n"
		   "       tcrig twin --fit-alpha [--mixture M]\n"
		   "       tcrig twin --effects-list\n\n"
		   "Runs the twin along the test program (the setpoint as the air) and prints α of\n"
		   "every gauge and R at the end of the final hold, beside RIG.md's Table 3.\n"
		   "  -c FILE         the twin's configuration (default: twin.conf beside the rig)\n"
		   "  --rig FILE      the rig's configuration (default: config/rig.conf)\n"
		   "  --json          one JSON object: mixture, final_C, gravel, effects, alpha, R,\n"
		   "                  particles, solve (DEM: the coupled solve's convergence), wall_s\n"
		   "  --vtk DIR       ParaView files every 30 min of the program (DIR/twin.pvd)\n"
		   "  --calibrate     fit twin.calibration.params to the SMA13 composite rows and\n"
		   "                  write them to the twin's configuration file\n"
		   "  --triaxial      triaxial test of the DEM packing at 27.6, 68.9, 103.4 kPa:\n"
		   "                  per test the curve, elastic-stage slope, E50, peak, Eur;\n"
		   "                  the Mohr-Coulomb envelope of the peaks (docs/twin-triaxial.md)\n"
		   "  --report FILE   with --triaxial: an HTML page with the curves plotted\n"
		   "  --export-sample DIR  with --triaxial: each consolidated sample as a LIGGGHTS\n"
		   "                  data file and its parameters (bench/liggghts-triaxial.sh)\n"
		   "  --interlayer-patch  the DEM composite's coarse-grained interlayer bond\n"
		   "                  against the resolved layer of bonded spheres under the face\n"
		   "                  (docs/twin-dem.md, the interlayer)\n"
		   "  --calibrate-dem fit twin.dem_calibration.params to the gravel material's\n"
		   "                  triaxial figures (E, phi, c) and write them to twin.conf's\n"
		   "                  dem calibrated block (docs/twin-triaxial.md); exit 1, nothing\n"
		   "                  written, when a target is not met\n"
		   "  --force         replace an existing --report file, or a dem calibrated block\n"
		   "  --fit-alpha     fit alpha_T so that the twin's free beams (its effects as\n"
		   "                  enabled) meet the mixture's free rows, and write them to its\n"
		   "                  material file (material.twin.alpha_T)\n");
}

struct twin_args {
	const char *rig, *mixture, *vtk, *report;
	double final_C;
	int json, calibrate, calibrate_dem, triaxial, list, fit_alpha, force, patch;
	struct tc_twin_opts o;
};

static int parse_args(int argc, char **argv, struct twin_args *a)
{
	static const struct option lo[] = {
		{"rig", required_argument, NULL, 'r'},	   {"mixture", required_argument, NULL, 'm'},
		{"final", required_argument, NULL, 'f'},   {"gravel", required_argument, NULL, 'g'},
		{"effects", required_argument, NULL, 'e'}, {"json", no_argument, NULL, 'j'},
		{"vtk", required_argument, NULL, 'v'},	   {"zone", required_argument, NULL, 'z'},
		{"size-cut", required_argument, NULL, 's'}, {"cache", required_argument, NULL, 'C'},
		{"calibrate", no_argument, NULL, 'K'},	   {"triaxial", no_argument, NULL, 'T'},
		{"effects-list", no_argument, NULL, 'L'},  {"quiet", no_argument, NULL, 'q'},
		{"fit-alpha", no_argument, NULL, 'A'},	   {"set", required_argument, NULL, 'S'},
		{"report", required_argument, NULL, 'R'},  {"force", no_argument, NULL, 'F'},
		{"export-sample", required_argument, NULL, 'X'},
		{"interlayer-patch", no_argument, NULL, 'P'},
		{"calibrate-dem", no_argument, NULL, 'D'},
		{"help", no_argument, NULL, 'h'},	   {NULL, 0, NULL, 0}};
	int c;
	char *end;

	memset(a, 0, sizeof(*a));
	tc_twin_opts_init(&a->o);
	a->final_C = NAN;
	optind = 1;
	while ((c = getopt_long(argc, argv, "c:h", lo, NULL)) != -1) {
		switch (c) {
		case 'c':
			a->o.config = optarg;
			break;
		case 'r':
			a->rig = optarg;
			break;
		case 'm':
			a->mixture = optarg;
			break;
		case 'f':
			if (tc_parse_number("--final", optarg, -273.15, 1000, "°C", &a->final_C) <
			    0)
				return -EINVAL;
			break;
		case 'g':
			a->o.gravel = optarg;
			break;
		case 'e':
			a->o.effects = optarg;
			break;
		case 'j':
			a->json = 1;
			break;
		case 'v':
			a->vtk = optarg;
			break;
		case 'z':
			/* NaN is "not given" downstream: every value here is a finite one */
			if (tc_parse_number("--zone", optarg, 0.5, 50, "mm", &a->o.zone_mm) < 0)
				return -EINVAL;
			break;
		case 's':
			if (tc_parse_number("--size-cut", optarg, 0.5, 26.5, "mm",
					    &a->o.size_cut_mm) < 0)
				return -EINVAL;
			break;
		case 'C':
			a->o.cache_dir = optarg;
			break;
		case 'K':
			a->calibrate = 1;
			break;
		case 'D':
			a->calibrate_dem = 1;
			break;
		case 'R':
			a->report = optarg;
			break;
		case 'X':
			a->o.export_sample_dir = optarg;
			break;
		case 'F':
			a->force = 1;
			break;
		case 'T':
			a->triaxial = 1;
			break;
		case 'P':
			a->patch = 1;
			break;
		case 'L':
			a->list = 1;
			break;
		case 'A':
			a->fit_alpha = 1;
			break;
		case 'S': {
			char *eq = strchr(optarg, '=');
			if (!eq || a->o.nset >= 4)
				return tc_err(-EINVAL, "--set %s: expected NAME=VALUE (at most four), e.g. "
						       "dem.contact_modulus_MPa=500",
					      optarg);
			*eq = '\0';
			a->o.set_name[a->o.nset] = optarg;
			a->o.set_value[a->o.nset] = strtod(eq + 1, &end);
			if (end == eq + 1 || *end || !isfinite(a->o.set_value[a->o.nset]))
				return tc_err(-EINVAL,
					      "--set %s: expected a finite number after =, got "
					      "\"%s\"",
					      optarg, eq + 1);
			a->o.nset++;
			break;
		}
		case 'q':
			a->o.quiet = 1;
			break;
		case 'h':
			usage(stdout);
			return 1;
		default:
			usage(stderr);
			return tc_err(-EINVAL, "tcrig twin: bad usage");
		}
	}
	if (optind < argc)
		return tc_err(-EINVAL, "tcrig twin: unexpected argument \"%s\"", argv[optind]);
	if (a->report && !a->triaxial)
		return tc_err(-EINVAL, "tcrig twin: --report FILE.html goes with --triaxial");
	if (a->o.export_sample_dir && !a->triaxial)
		return tc_err(-EINVAL, "tcrig twin: --export-sample DIR goes with --triaxial");
	return 0;
}

static void list_effects(void)
{
	for (int i = 0; i < tc_effect_count(); i++) {
		const struct tc_effect_ops *e = tc_effect_at(i);
		char hooks[128];

		tc_effect_hook_names(e->hooks, hooks, sizeof(hooks));
		printf("%-20s %s (changes: %s)\n", e->name, e->summary, hooks);
		for (int k = 0; k < e->nparam; k++)
			printf("    %-16s default %-8g in [%g, %g] %s  %s\n", e->param[k].name,
			       e->param[k].def, e->param[k].lo, e->param[k].hi, e->param[k].unit,
			       e->param[k].what);
	}
}

static int interval_index(const struct tc_config *cfg)
{
	for (int k = 0; k < TC_N_INTERVALS; k++)
		if (fabs(cfg->mixture.ref.final_C[k] - cfg->program.final_C) < 1e-6)
			return k;
	return -1;
}

/* RIG.md's value for a strain channel at this interval (NaN where none). */
static double reference_alpha(const struct tc_config *cfg, int ch)
{
	const struct tc_reference_alpha *r = &cfg->mixture.ref;
	const struct tc_channel_cfg *c = &cfg->ch[ch];
	int k = interval_index(cfg), top = c->depth_frac < 0.4;

	if (k < 0)
		return NAN;
	if (strcmp(c->specimen, "free") == 0)
		return top ? r->free_1_5[k] : r->free_3_5[k];
	if (strcmp(c->specimen, "composite") == 0)
		return top ? r->composite_1_5[k] : r->composite_3_5[k];
	return NAN;
}

static int run_vtk(struct tc_twin_model *tw, const struct tc_config *cfg, const char *dir,
		   struct tc_twin_result *res)
{
	double *t = NULL, *air = NULL, times[64], w0 = tc_wall_now();
	size_t n = 0;
	int rc, frames = 0;
	struct tc_twin_info info;

	if (mkdir(dir, 0777) < 0 && errno != EEXIST)
		return tc_err(-errno, "--vtk %s: cannot create: %s", dir, strerror(errno));
	rc = tc_twin_program_history(cfg, &t, &air, &n);
	if (rc < 0)
		return rc;
	rc = tc_twin_reset(tw);
	for (size_t i = 0; i < n && rc >= 0; i++) {
		rc = tc_twin_advance(tw, t[i], air[i]);
		if (rc >= 0 && ((long)t[i] % 1800 == 0 || i == n - 1) && frames < 64) {
			rc = tc_twin_write_vtk(tw, dir, frames);
			times[frames++] = t[i];
		}
	}
	tc_twin_info(tw, &info);
	if (rc >= 0)
		rc = tc_twin_write_pvd(dir, times, frames, info.particles > 0);
	/* and the α of the same run */
	if (rc >= 0)
		rc = tc_twin_run(tw, t, air, n, NULL, res);
	res->wall_s = tc_wall_now() - w0;
	free(t);
	free(air);
	return rc;
}

static void print_human(const struct tc_config *cfg, const struct tc_twin_info *info,
			const struct tc_twin_result *res)
{
	int k = interval_index(cfg);

	printf("twin: %s, %g → %g °C, gravel %s", cfg->mixture.name, cfg->program.initial_C,
	       cfg->program.final_C, info->gravel_name);
	if (info->gravel == TC_GRAVEL_DEM)
		printf(" (%d particles, size cut %.3g mm, porosity %.3f)", info->particles,
		       info->size_cut_mm, info->porosity_layer);
	printf(", zones %.3g mm", info->zone_mm);
	if (info->composite_xy_mm != info->zone_mm)
		printf(" (the composite %.3g × %.3g × %.3g mm)", info->composite_xy_mm,
		       info->composite_xy_mm, info->zone_mm);
	printf(", effects %s\n", info->effects[0] ? info->effects : "none");
	printf("  %-10s %-6s %12s %10s %8s\n", "specimen", "gauge", "α (10⁻⁶/°C)", "RIG.md",
	       "error");
	for (int i = 0; i < res->nstrain; i++) {
		const struct tc_channel_cfg *ch = &cfg->ch[res->strain_idx[i]];
		double ref = reference_alpha(cfg, res->strain_idx[i]);
		const char *g = strchr(ch->name, '-');

		printf("  %-10s %-6s %12.2f", ch->specimen, g ? g + 1 : ch->name, res->alpha[i]);
		if (isfinite(ref))
			printf(" %10.1f %+7.1f %%", ref, 100 * (res->alpha[i] - ref) / ref);
		printf("\n");
	}
	printf("  %-17s %12.3f", "R", res->R);
	if (k >= 0 && isfinite(cfg->mixture.ref.R[k]))
		printf(" %10.2f %+8.3f", cfg->mixture.ref.R[k], res->R - cfg->mixture.ref.R[k]);
	if (isfinite(res->lift_free_um) || isfinite(res->lift_comp_um))
		printf("\n  %-17s free %.1f µm, composite %.1f µm (the ends' rise over the middle, "
		       "top surface)",
		       "ends' lift", res->lift_free_um, res->lift_comp_um);
	printf("\n  %d mechanics steps, %ld solver iterations, %.2f s wall\n", res->steps,
	       res->iterations, res->wall_s);
	if (info->gravel == TC_GRAVEL_DEM) {
		printf("  DEM: %d interlayer bonds (largest stress carried %.3g MPa), packing %s\n",
		       info->bonds, info->max_bond_MPa, info->packing);
		printf("  DEM packing: porosity %.3f in the interior (%.3f in the whole mould) with "
		       "the fines below %.3g mm (%.0f %% of the mass) filling the skeleton's voids; "
		       "the spheres' skeleton %.3f (%.3f); the interior leaves out %.1f mm along "
		       "every wall; coordination %.2f, %.2f without its %d rattlers\n",
		       info->porosity_layer, info->porosity_layer_whole, info->fines_mm,
		       100 * info->fines_fraction, info->porosity_interior, info->porosity,
		       info->wall_band_mm, info->coordination, info->coordination_mech,
		       info->rattlers);
		if (info->gravel_bonds > 0)
			printf("  DEM: %d gravel contact bonds, %d intact, %d broken\n",
			       info->gravel_bonds, info->gravel_bonds - info->gravel_bonds_broken,
			       info->gravel_bonds_broken);
		printf("  DEM solve: %d mechanics steps, %.1f iterations a step on average (at most "
		       "%d); %d step%s ended above the unbalanced-force ratio %.2g; worst ratio %.2g "
		       "at t = %.0f s (step %d)\n",
		       info->mech_steps, info->mean_iterations, info->max_iterations,
		       info->unconverged, info->unconverged == 1 ? "" : "s", info->tolerance,
		       info->worst_ratio, info->worst_t_s, info->worst_step);
	}
	if (info->gravel == TC_GRAVEL_MC && info->max_halvings > 0)
		printf("  mc: worst unbalanced-force ratio of a step %.2g, %d (sub)step%s halved "
		       "for not converging, %d left above the tolerance at the finest sub-step "
		       "(1/%d)\n",
		       info->worst_ratio, info->halvings, info->halvings == 1 ? "" : "s",
		       info->unconverged, 1 << info->max_halvings);
	else if (info->gravel == TC_GRAVEL_MC)
		printf("  mc: worst unbalanced-force ratio of a step %.2g, %d step%s accepted "
		       "above the tolerance, stalled or at max_iterations (mc_max_halvings = 0: "
		       "none halved)\n",
		       info->worst_ratio, info->unconverged, info->unconverged == 1 ? "" : "s");
}

/* The DEM composite's coupled solve: how far each step got to equilibrium (a NaN ratio, a
 * step that failed, is null). */
static json_t *solve_json(const struct tc_twin_info *info)
{
	json_t *s = json_object();

	json_object_set_new(s, "ratio", json_string("mean unbalanced force / mean contact force"));
	json_object_set_new(s, "tolerance", json_real(info->tolerance));
	json_object_set_new(s, "max_iterations", json_integer(info->max_iterations));
	json_object_set_new(s, "steps", json_integer(info->mech_steps));
	json_object_set_new(s, "unconverged", json_integer(info->unconverged));
	json_object_set_new(s, "worst_ratio", isfinite(info->worst_ratio)
						      ? json_real(info->worst_ratio)
						      : json_null());
	json_object_set_new(s, "worst_t_s", json_real(info->worst_t_s));
	json_object_set_new(s, "worst_step", json_integer(info->worst_step));
	json_object_set_new(s, "mean_iterations", json_real(info->mean_iterations));
	return s;
}

static json_t *num_or_null(double v)
{
	return isfinite(v) ? json_real(v) : json_null();
}

/* The DEM packing's figures (docs/twin-dem.md: the packing). */
static json_t *packing_json(const struct tc_twin_info *info)
{
	json_t *s = json_object();

	json_object_set_new(s, "porosity_interior", num_or_null(info->porosity_layer));
	json_object_set_new(s, "porosity_whole", num_or_null(info->porosity_layer_whole));
	json_object_set_new(s, "skeleton_porosity_interior", num_or_null(info->porosity_interior));
	json_object_set_new(s, "skeleton_porosity_whole", num_or_null(info->porosity));
	json_object_set_new(s, "wall_band_mm", num_or_null(info->wall_band_mm));
	json_object_set_new(s, "fines_mm", num_or_null(info->fines_mm));
	json_object_set_new(s, "fines_fraction", num_or_null(info->fines_fraction));
	json_object_set_new(s, "coordination", num_or_null(info->coordination));
	json_object_set_new(s, "coordination_mechanical", num_or_null(info->coordination_mech));
	json_object_set_new(s, "rattlers", json_integer(info->rattlers));
	json_object_set_new(s, "cache", json_string(info->packing));
	return s;
}

static void print_json(const struct tc_config *cfg, const struct tc_twin_info *info,
		       const struct tc_twin_result *res)
{
	json_t *o = json_object(), *al = json_object(), *ef = json_array();
	char buf[256], *save = NULL;
	char *s;

	json_object_set_new(o, "mixture", json_string(cfg->mixture.name));
	json_object_set_new(o, "final_C", json_real(cfg->program.final_C));
	json_object_set_new(o, "gravel", json_string(info->gravel_name));
	tc_strlcpy(buf, info->effects, sizeof(buf));
	for (char *tok = strtok_r(buf, ",", &save); tok; tok = strtok_r(NULL, ",", &save))
		json_array_append_new(ef, json_string(tok));
	json_object_set_new(o, "effects", ef);
	for (int i = 0; i < res->nstrain; i++) {
		const struct tc_channel_cfg *ch = &cfg->ch[res->strain_idx[i]];

		if (strcmp(ch->specimen, "free") && strcmp(ch->specimen, "composite"))
			continue;
		json_object_set_new(al, ch->name, isfinite(res->alpha[i]) ? json_real(res->alpha[i])
									    : json_null());
	}
	json_object_set_new(o, "alpha", al);
	json_object_set_new(o, "R", isfinite(res->R) ? json_real(res->R) : json_null());
	json_object_set_new(o, "particles", json_integer(info->particles));
	if (info->gravel == TC_GRAVEL_DEM) {
		json_t *b = json_object();

		json_object_set_new(o, "solve", solve_json(info));
		json_object_set_new(o, "packing", packing_json(info));
		json_object_set_new(b, "made", json_integer(info->gravel_bonds));
		json_object_set_new(b, "intact",
				    json_integer(info->gravel_bonds - info->gravel_bonds_broken));
		json_object_set_new(b, "broken", json_integer(info->gravel_bonds_broken));
		json_object_set_new(o, "gravel_bonds", b);
	}
	json_object_set_new(o, "wall_s", json_real(res->wall_s));
	s = json_dumps(o, JSON_REAL_PRECISION(8));
	printf("%s\n", s);
	free(s);
	json_decref(o);
}

/* The fit's worst gauge and worst R against the rows, and how many are within 3 % and 0.02
 * (what RIG.md's rows can say of a calibration: the lab's gauges scatter by about that). */
static void print_calibration_verdict(const struct tc_config *cfg,
				      const struct tc_calib_result *res)
{
	double worst_a = 0, worst_r = 0;
	int ka = 0, kr = 0, na = 0, nr = 0;

	for (int i = 0; i < 6; i++) {
		double e = (res->alpha_model[i] - res->alpha_meas[i]) / res->alpha_meas[i];

		if (!isfinite(e))
			continue;
		na += fabs(e) <= 0.03;
		if (fabs(e) > fabs(worst_a))
			worst_a = e, ka = i;
	}
	for (int k = 0; k < 3; k++) {
		double e = res->R_model[k] - res->R_meas[k];

		if (!isfinite(e))
			continue;
		nr += fabs(e) <= 0.02;
		if (fabs(e) > fabs(worst_r))
			worst_r = e, kr = k;
	}
	printf("  α within 3 %%: %d of 6 (worst %+.1f %%, 10→%g %s); R within 0.02: %d of 3 "
	       "(worst %+.3f, 10→%g)\n",
	       na, 100 * worst_a, cfg->mixture.ref.final_C[ka / 2], ka % 2 ? "3/5" : "1/5", nr,
	       worst_r, cfg->mixture.ref.final_C[kr]);
}

static int cmd_calibrate(const struct tc_config *cfg, struct twin_args *a)
{
	struct tc_calib_result res;
	int rc = tc_twin_calibrate(cfg, &a->o, &res, a->o.quiet ? NULL : stderr);
	char path[TC_PATH_LEN * 2];

	if (rc < 0)
		return rc;
	if (a->o.config)
		snprintf(path, sizeof(path), "%s", a->o.config);
	else
		snprintf(path, sizeof(path), "%s/twin.conf", cfg->dir);
	rc = tc_twin_calibration_write(path, &res);
	if (rc < 0)
		return rc;
	printf("calibrated %d parameter%s on the SMA13 composite rows (%d runs, %.1f s):\n",
	       res.nparam, res.nparam == 1 ? "" : "s", res.runs, res.wall_s);
	for (int i = 0; i < res.nparam; i++)
		printf("  %-28s %10.4g   [%g, %g]\n", res.name[i], res.value[i], res.lo[i],
		       res.hi[i]);
	printf("  interval   gauge  α measured  α twin   error    R measured  R twin  R thermal\n");
	for (int k = 0; k < 3; k++)
		for (int g = 0; g < 2; g++) {
			double me = res.alpha_meas[2 * k + g], mo = res.alpha_model[2 * k + g];

			printf("  10→%-5g  %s   %9.1f %8.2f %+7.1f %%", cfg->mixture.ref.final_C[k],
			       g ? "3/5" : "1/5", me, mo, 100 * (mo - me) / me);
			if (g == 0)
				printf("  %9.2f %8.3f %8.3f", res.R_meas[k], res.R_model[k],
				       res.R_thermal[k]);
			printf("\n");
		}
	print_calibration_verdict(cfg, &res);
	printf("written to %s\n", path);
	return 0;
}

/* Writes the fitted alpha_T into the material file between markers (replacing an earlier
 * fit), inside its material group. */
static int write_alpha(const char *path, const double *p, const struct tc_effect_ops *ops)
{
	static const char *const begin = "  # --- alpha_T fitted by `tcrig twin --fit-alpha`";
	static const char *const end = "  # --- end alpha_T ---\n";
	FILE *f = fopen(path, "r");
	char *text, *b, *e, *close, tmp[TC_PATH_LEN * 2 + 8];
	long len;

	if (!f)
		return tc_err(-errno, "%s: cannot read: %s", path, strerror(errno));
	fseek(f, 0, SEEK_END);
	len = ftell(f);
	fseek(f, 0, SEEK_SET);
	text = calloc((size_t)len + 1, 1);
	if (!text || fread(text, 1, (size_t)len, f) != (size_t)len) {
		fclose(f);
		free(text);
		return tc_err(-EIO, "%s: cannot read", path);
	}
	fclose(f);
	b = strstr(text, begin);
	e = b ? strstr(b, end) : NULL;
	close = strrchr(text, '}');
	if (!close) {
		free(text);
		return tc_err(-EINVAL, "%s: no material group to add to", path);
	}
	snprintf(tmp, sizeof(tmp), "%s.tmp", path);
	f = fopen(tmp, "w");
	if (!f) {
		free(text);
		return tc_err(-errno, "%s: cannot write: %s", tmp, strerror(errno));
	}
	if (b && e) {
		fwrite(text, 1, (size_t)(b - text), f);
	} else {
		/* before the closing brace of the material group */
		while (close > text && close[-1] != '\n')
			close--;
		fwrite(text, 1, (size_t)(close - text), f);
	}
	fprintf(f, "%s (RIG.md's free rows; do not edit by hand) ---\n", begin);
	fprintf(f, "  twin = {\n    alpha_T = {\n");
	for (int i = 0; i < ops->nparam; i++)
		fprintf(f, "      %-15s = %9.4f;   # %s, %s\n", ops->param[i].name, p[i],
			ops->param[i].unit, ops->param[i].what);
	fprintf(f, "    };\n  };\n%s", end);
	if (b && e)
		fputs(e + strlen(end), f);
	else
		fputs(close, f);
	free(text);
	if (fclose(f) != 0 || rename(tmp, path) < 0)
		return tc_err(-EIO, "%s: cannot write", path);
	return 0;
}

static int cmd_fit_alpha(const struct tc_config *cfg, const struct tc_twin_opts *o,
			 const char *mixture)
{
	const struct tc_effect_ops *ops = tc_effect_find("alpha_T");
	struct tc_alpha_fit fit;
	double p[6];
	char path[TC_PATH_LEN * 2];
	int rc = ops ? tc_twin_fit_alpha(cfg, o, p, &fit) : -ENOENT;

	if (rc < 0)
		return rc;
	snprintf(path, sizeof(path), "%s/materials/%s.conf", cfg->dir,
		 mixture ? mixture : cfg->mixture.name);
	rc = write_alpha(path, p, ops);
	if (rc < 0)
		return rc;
	printf("alpha_T for %s (the twin's free beams' largest misfit to the free rows %.2f %%, "
	       "after %d fit%s of the closed form; the form's own %.2f %%), written to %s:\n",
	       cfg->mixture.name, 100 * fit.twin_worst, fit.rounds, fit.rounds > 1 ? "s" : "",
	       100 * fit.closed_worst, path);
	for (int i = 0; i < ops->nparam; i++)
		printf("  %-15s %9.4f %s\n", ops->param[i].name, p[i], ops->param[i].unit);
	printf("  the twin's free beams (10⁻⁶/°C, its effects as enabled):\n");
	for (int k = 0; k < TC_N_INTERVALS; k++)
		printf("    to %5.1f °C   1/5 %6.2f (lab %6.2f)   3/5 %6.2f (lab %6.2f)\n",
		       cfg->mixture.ref.final_C[k], fit.twin[k][0], cfg->mixture.ref.free_1_5[k],
		       fit.twin[k][1], cfg->mixture.ref.free_3_5[k]);
	return 0;
}

static int cmd_interlayer_patch(const struct tc_config *cfg, struct twin_args *a)
{
	struct tc_il_table *t = malloc(sizeof(*t));
	int rc = t ? tc_twin_interlayer_patch(cfg, &a->o, t) : -ENOMEM;

	if (rc >= 0 && a->json)
		rc = tc_interlayer_patch_print_json(t);
	else if (rc >= 0)
		tc_interlayer_patch_print_human(t);
	free(t);
	return rc;
}

/* 0, 1 when the targets are not met (nothing written), or an error */
static int cmd_calibrate_dem(const struct tc_config *cfg, struct twin_args *a)
{
	char path[TC_PATH_LEN * 2];

	if (a->o.config)
		snprintf(path, sizeof(path), "%s", a->o.config);
	else
		snprintf(path, sizeof(path), "%s/twin.conf", cfg->dir);
	return tc_twin_calibrate_dem_cmd(cfg, &a->o, path, a->json, a->force);
}

static int cmd_triaxial(const struct tc_config *cfg, struct twin_args *a)
{
	struct tc_triaxial_result *r = malloc(sizeof(*r));
	int rc = r ? 0 : -ENOMEM;

	/* a report that cannot be written is refused before the tests run */
	if (rc >= 0 && a->report)
		rc = tc_triaxial_report_check(a->report, a->force);
	if (rc >= 0)
		rc = tc_twin_triaxial(cfg, &a->o, r, a->o.quiet ? NULL : stderr);
	if (rc >= 0 && a->report)
		rc = tc_triaxial_write_report(r, a->report, a->force);
	if (rc >= 0 && a->json)
		rc = tc_triaxial_print_json(r);
	else if (rc >= 0)
		tc_triaxial_print_human(r);
	free(r);
	return rc;
}

int tc_cmd_twin(int argc, char **argv)
{
	struct twin_args a;
	struct tc_config cfg;
	struct tc_twin_model *tw = NULL;
	struct tc_twin_info info;
	struct tc_twin_result res;
	int rc = parse_args(argc, argv, &a);

	if (rc > 0)
		return 0;
	if (rc < 0) {
		fprintf(stderr, "tcrig: %s\n", tc_err_msg());
		return 2;
	}
	if (a.list) {
		list_effects();
		return 0;
	}
	if (!a.o.quiet)
		tc_log_set_level(TC_LOG_INFO);
	rc = tc_config_load(&cfg, a.rig ? a.rig : tc_default_config());
	if (rc < 0) {
		fprintf(stderr, "tcrig: %s\n", tc_err_msg());
		return 2;
	}
	if (a.mixture)
		rc = tc_config_set_mixture(&cfg, a.mixture);
	if (rc >= 0 && isfinite(a.final_C))
		rc = tc_config_set_final(&cfg, a.final_C);
	if (rc >= 0 && a.fit_alpha)
		rc = cmd_fit_alpha(&cfg, &a.o, a.mixture);
	else if (rc >= 0 && a.calibrate)
		rc = cmd_calibrate(&cfg, &a);
	else if (rc >= 0 && a.calibrate_dem)
		rc = cmd_calibrate_dem(&cfg, &a);
	else if (rc >= 0 && a.triaxial)
		rc = cmd_triaxial(&cfg, &a);
	else if (rc >= 0 && a.patch)
		rc = cmd_interlayer_patch(&cfg, &a);
	else if (rc >= 0) {
		rc = tc_twin_create(&tw, &cfg, &a.o);
		if (rc >= 0) {
			if (a.vtk) {
				rc = run_vtk(tw, &cfg, a.vtk, &res);
			} else {
				double *t = NULL, *air = NULL;
				size_t n;

				rc = tc_twin_program_history(&cfg, &t, &air, &n);
				if (rc >= 0)
					rc = tc_twin_run(tw, t, air, n, NULL, &res);
				free(t);
				free(air);
			}
		}
		if (rc >= 0) {
			tc_twin_info(tw, &info);
			if (a.json)
				print_json(&cfg, &info, &res);
			else
				print_human(&cfg, &info, &res);
		}
		tc_twin_destroy(tw);
	}
	tc_config_free(&cfg);
	if (rc < 0) {
		fprintf(stderr, "tcrig: %s\n", tc_err_msg());
		return 2;
	}
	return a.calibrate_dem && rc > 0 ? 1 : 0; /* --calibrate-dem: a target not met */
}
