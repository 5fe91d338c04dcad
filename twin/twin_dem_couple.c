/* temporary: DEM composite under construction */
#include "twin_dem_couple.h"
int tw_demc_create(struct tw_demc **d, struct tw_specimen *sp) { (void)d; (void)sp; return tc_err(-ENOSYS, "DEM composite not built yet"); }
void tw_demc_destroy(struct tw_demc *d) { (void)d; }
void tw_demc_reset(struct tw_demc *d) { (void)d; }
int tw_demc_solve(struct tw_demc *d, double t, double dt) { (void)d; (void)t; (void)dt; return -ENOSYS; }
struct tw_fd *tw_demc_fd(struct tw_demc *d) { (void)d; return NULL; }
void tw_demc_info(const struct tw_demc *d, struct tc_twin_info *info) { (void)d; (void)info; }
int tw_demc_vtk(const struct tw_demc *d, const char *path) { (void)d; (void)path; return -ENOSYS; }
void tw_packing_free(struct tw_packing *p) { (void)p; }
int tc_twin_calibrate(const struct tc_config *rig, const struct tc_twin_opts *o, struct tc_calib_result *res, FILE *log) { (void)rig; (void)o; (void)res; (void)log; return -ENOSYS; }
int tc_twin_calibration_write(const char *p, const struct tc_calib_result *res) { (void)p; (void)res; return -ENOSYS; }
int tc_twin_triaxial(const struct tc_config *rig, const struct tc_twin_opts *o, struct tc_triaxial_result *res, FILE *log) { (void)rig; (void)o; (void)res; (void)log; return -ENOSYS; }
