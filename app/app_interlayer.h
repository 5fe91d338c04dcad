/*
 * app_interlayer.h - the outputs of `tcrig twin --interlayer-patch` (app_twin_interlayer.c):
 * the patch test's table, or one JSON object.
 */
#ifndef TC_APP_INTERLAYER_H
#define TC_APP_INTERLAYER_H

#include "../twin/twin.h"

int tc_interlayer_patch_print_json(const struct tc_il_table *t);
void tc_interlayer_patch_print_human(const struct tc_il_table *t);

#endif
