/* placeholder */
#include "twin_internal.h"
int tc_twin_triaxial(const struct tc_config *rig, const struct tc_twin_opts *o, struct tc_triaxial_result *res, FILE *log) { (void)rig; (void)o; (void)res; (void)log; return tc_err(-ENOSYS, "not yet"); }
