/* placeholder during development */
#include "twin_internal.h"
int tc_twin_calibrate(const struct tc_config *rig, const struct tc_twin_opts *o, struct tc_calib_result *res, FILE *log) { (void)rig; (void)o; (void)res; (void)log; return tc_err(-ENOSYS, "not yet"); }
int tc_twin_calibration_write(const char *p, const struct tc_calib_result *res) { (void)p; (void)res; return -ENOSYS; }
int tc_twin_triaxial(const struct tc_config *rig, const struct tc_twin_opts *o, struct tc_triaxial_result *res, FILE *log) { (void)rig; (void)o; (void)res; (void)log; return tc_err(-ENOSYS, "not yet"); }
