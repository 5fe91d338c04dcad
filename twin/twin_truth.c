/*
 * twin_truth.c - the twin as a truth model (drivers.h, tc_truth_ops): what the simulated
 * DM-YB1820 samples when rig.sim.truth = "twin" (config/twin.conf beside the rig) or a path to
 * a twin-style configuration file, and the predictor the twin alongside a test runs when
 * rig.twin.model = "twin". Created from the rig's configuration, advanced along the chamber's
 * air, read in the rig's channel order.
 */
#include "twin.h"
#include "../drivers/drivers.h"

#include <string.h>

static int is_path(const char *s)
{
	size_t n = strlen(s);

	return strchr(s, '/') || (n > 5 && strcmp(s + n - 5, ".conf") == 0);
}

static int create_with(void **st, const struct tc_config *cfg, const char *path)
{
	struct tc_twin_opts o;
	struct tc_twin_model *tw;
	int rc;

	tc_twin_opts_init(&o);
	o.config = path;
	o.quiet = 1;
	rc = tc_twin_create(&tw, cfg, &o);
	if (rc < 0)
		return tc_err_prefix(rc, "truth model \"twin\"");
	*st = tw;
	return 0;
}

/* "twin": config/twin.conf beside the rig (or the file rig.sim.truth names, when the
 * simulator asked for one by path) */
static int twin_truth_create(void **st, const struct tc_config *cfg)
{
	char path[2 * TC_PATH_LEN + 2];

	if (!is_path(cfg->sim.truth))
		return create_with(st, cfg, NULL);
	/* a relative name is the rig's, as its other files are: beside rig.conf */
	if (cfg->sim.truth[0] != '/' && cfg->dir[0])
		snprintf(path, sizeof(path), "%s/%s", cfg->dir, cfg->sim.truth);
	else
		tc_strlcpy(path, cfg->sim.truth, sizeof(path));
	return create_with(st, cfg, path);
}

static int twin_truth_advance(void *st, double t, double air_C)
{
	return tc_twin_advance(st, t, air_C);
}

static void twin_truth_values(void *st, double *v)
{
	tc_twin_values(st, v);
}

static void twin_truth_destroy(void *st)
{
	tc_twin_destroy(st);
}

static void twin_truth_solve(void *st, struct tc_truth_solve *s)
{
	struct tc_twin_info info;

	memset(s, 0, sizeof(*s));
	tc_twin_info(st, &info);
	if (info.gravel != TC_GRAVEL_DEM)
		return;
	s->have = 1;
	s->steps = info.mech_steps;
	s->unconverged = info.unconverged;
	s->worst_step = info.worst_step;
	s->worst_ratio = info.worst_ratio;
	s->worst_t_s = info.worst_t_s;
	s->mean_iterations = info.mean_iterations;
	s->tolerance = info.tolerance;
	s->max_iterations = info.max_iterations;
	s->porosity_interior = info.porosity_layer;
	s->skeleton_porosity_interior = info.porosity_interior;
	s->coordination = info.coordination;
	s->coordination_mech = info.coordination_mech;
	s->gravel_bonds = info.gravel_bonds;
	s->gravel_bonds_broken = info.gravel_bonds_broken;
}

const struct tc_truth_ops tc_truth_twin = {
	.name = "twin",
	.create = twin_truth_create,
	.advance = twin_truth_advance,
	.values = twin_truth_values,
	.destroy = twin_truth_destroy,
	.solve = twin_truth_solve,
};

int tc_truth_is_twin_file(const char *name)
{
	return is_path(name);
}
