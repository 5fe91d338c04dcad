/*
 * app_check.h - the checked quantities of a regression replay (`tcrig replay SESSION.h5
 * --check`): a table of providers, each of which computes one group of numbers from a replayed
 * session and knows its default tolerance. The expected-results file and the comparison are
 * replay/expected.h's; this is the list of what is compared.
 *
 * Adding a quantity means adding a provider: a `const struct tc_check_provider` with its name
 * (the group's key in the expected file, a contract once sessions carry it), a one-line
 * description, a default tolerance, the significant digits to keep, and a compute function; then
 * one line in the table of app_check.c. The expected files gain the group at the next
 * `make regress-update REASON="..."` (until then --check reports it as a new quantity, and
 * fails: a quantity nobody has looked at is not checked).
 *
 * The diagnosis (issue 7): the provider "diagnosis" runs `tcrig diagnose` on a recorded session
 * that has a hidden effect (the twin to diagnose it with is hidden/NAME.twin.conf beside it; a
 * session without one has no such group) and keeps its ranking as numbers keyed by effect name
 * (DESIGN.md's `candidates`, `missing`):
 *   "<effect> rank"       1 for the best candidate, 2 for the next, ...
 *   "<effect> explained"  the fraction of the residual it removes
 *   "<effect> delta_bic"  its ΔBIC (for those refitted)
 *   "missing <effect>"    1 for each effect it concludes is missing
 *   "rmse_ue", "rmse_ue_with_missing"
 * with a relative tolerance of 1e-6, which keeps ranks and the missing set exact.
 *
 * A provider whose compute returns TC_CHECK_NOT_APPLICABLE adds no group for that session.
 */
#ifndef TC_APP_CHECK_H
#define TC_APP_CHECK_H

#include "app.h"
#include "../drivers/drivers.h"
#include "../replay/expected.h"

/* What a provider computes from. */
struct tc_check_input {
	const char *session;		      /* the recording's file name */
	const struct tc_session *rec;	      /* the recording */
	const struct tc_session *out;	      /* the replay's session, read back */
	const struct tc_config *cfg;	      /* the configuration it ran with (its /config) */
	const struct tc_summary *summary;     /* the replay's end-of-test α table, as printed */
	const struct tc_source_stats *source; /* the replay source's counters (the decoder's) */
};

#define TC_CHECK_NOT_APPLICABLE 1 /* compute: nothing of this group in this session */

struct tc_check_provider {
	const char *name; /* the group's key in the expected file */
	const char *what; /* one line: what it checks */
	struct tc_tol tol; /* default tolerance */
	int digits;	   /* significant digits kept in the file */
	int (*compute)(const struct tc_check_input *in, struct tc_qgroup *g);
};

/* The providers of this build, in the order of the expected file. */
const struct tc_check_provider *const *tc_check_providers(int *n);
/* Runs every provider: groups[] gets one group each (caller frees with tc_qgroup_free). */
int tc_check_compute(const struct tc_check_input *in, struct tc_qgroup *groups, int *ngroups,
		     int max);

#endif
