/*
 * app_triaxial.h - the outputs of `tcrig twin --triaxial` (app_twin_triaxial.c): the table, the
 * JSON object with the curves, the HTML report with the curves plotted.
 */
#ifndef TC_APP_TRIAXIAL_H
#define TC_APP_TRIAXIAL_H

#include "../twin/twin.h"

int tc_triaxial_print_json(const struct tc_triaxial_result *r);
void tc_triaxial_print_human(const struct tc_triaxial_result *r);
/* Before the tests run: the report's path may be written (an existing file only with force),
 * and the plotting code is at hand. */
int tc_triaxial_report_check(const char *path, int force);
int tc_triaxial_write_report(const struct tc_triaxial_result *r, const char *path, int force);

/* `tcrig twin --calibrate-dem` (app_twin_calib_dem.c): the fit, its output and the write into
 * path (twin.conf); 0, 1 when a target is not met (nothing written), or an error. */
int tc_twin_calibrate_dem_cmd(const struct tc_config *cfg, const struct tc_twin_opts *o,
			      const char *path, int json, int force);

#endif
