/*
 * diagnose.h - finding the missing physics (DESIGN.md "Diagnosis"): run the twin on a session's
 * own chamber history, locate where it fails, describe what the residual looks like, and name
 * the effect that is missing by trying every effect not enabled with its parameters fitted to the
 * residual, ranked by how much residual it removes and by ΔBIC so that extra parameters must pay
 * for themselves. The command (`tcrig diagnose`), its JSON, its history and its report sections
 * are in app/app_diagnose.c; this is the engine.
 *
 * Method (the effects' naming rule, with what this build does where it differs; docs/diagnose.md, "Finding the missing
 * physics" says why):
 *  0. The residual of every channel the twin predicts (strain gauges in µε, temperature sensors
 *     in °C), each channel weighted by its own noise σ (scan-to-scan scatter), so that strains
 *     and temperatures count alike; each strain channel's zero is the measurement's mean over
 *     the initial hold. Not pre-whitened: the baseline's AR(1) is the misfit's, not the noise's.
 *  1. The baseline: the effects given with --effects or twin.conf's effects.calibrate have their
 *     parameters fitted to the session (Levenberg–Marquardt in parameters scaled to their
 *     bounds, GSL's linear algebra); other enabled effects keep their configured parameters.
 *  2. Screening: each effect not enabled at its defaults and with each parameter stepped by 2 %
 *     of its range (sensitivities on a coarser twin when the twin is finer than 12.5 mm), the
 *     linearised least-squares step from there, and the twin run at that step. Effects that
 *     only change what an instrument reports are applied to the twin's values without
 *     re-running the physics.
 *  3. Refit: the best three fitted fully; ΔBIC = n_eff ln(SSR₁/SSR₀) + q ln n_eff with n_eff
 *     from the AR(1) of what the fit leaves. Missing when ΔBIC < −6, ≥ 10 % explained and
 *     inside its bounds; then the others are screened again on top of the accepted ones (their
 *     parameters free to move with them) and the best refitted jointly, up to three.
 *  4. Confounding: candidates whose change of the channels at their defaults is nearly parallel
 *     (|cos| > 0.95) are reported as confounded with each other, and so are two plausible
 *     candidates refitted to explain the residual alike (within 5 % of it). With opts.propose,
 *     the two leading plausible candidates are simulated on other programs and the one where
 *     they part most is proposed (struct tc_diag_proposal).
 *  5. Plausibility before naming (docs/diagnose.md, "Plausibility"): a candidate's fitted change
 *     is split into cells, phase (initial hold, ramp, final hold) by specimen (free, composite,
 *     reference, the temperature sensors). Wherever it predicts a change of at least
 *     TC_DIAG_CHECK_SIGMA noise σ (RMS), the residual there must go its way (cosine at least
 *     TC_DIAG_CHECK_ALIGNED): an effect whose physics acts in a cell where the data show nothing
 *     (a drift before the cooling, a gauge's thermal output on the free beams) is not what
 *     happened. An instrument effect on the strain gauges is not named for a residual
 *     confined to the composite after the cooling starts (interface, base or restraint physics).
 *     Candidates that fail a check are ranked after those that pass, not refitted, not named.
 */
#ifndef TC_TWIN_DIAGNOSE_H
#define TC_TWIN_DIAGNOSE_H

#include "../config/config.h"
#include "../replay/session.h"
#include "diag_locate.h"

#define TC_DIAG_MAX_CAND 32
#define TC_DIAG_MAX_Q 8
#define TC_DIAG_MAX_MISSING 3

/* A program on which the two leading candidates were simulated (--propose). */
#define TC_DIAG_MAX_PROGRAMS 8
struct tc_diag_program_trial {
	char name[24];		    /* "final-hold-x2" (the session's own: "session") */
	char what[96];		    /* in words */
	struct tc_program_cfg prog;
	double separation;	    /* the largest difference of the two, in its channel's noise σ */
	char channel[32];	    /* where */
	double t_max_s;		    /* when their difference there is largest */
};

/* A test that tells the two leading candidates apart: each fitted candidate simulated on
 * programs the chamber can run (the session's own, a longer final hold, a longer initial hold,
 * half and twice the cooling rate, a final temperature 10 °C lower or higher), the chamber air
 * at the program's set point; the program where their predictions part most is proposed. */
struct tc_diag_proposal {
	int made;
	char why_not[160];	    /* when not made */
	char a[32], b[32];	    /* the candidates, best first */
	int ntrials;
	struct tc_diag_program_trial trial[TC_DIAG_MAX_PROGRAMS]; /* [0]: the session's program */
	int best;		    /* index into trial */
};

struct tc_diag_opts {
	const char *twin_config; /* twin.conf (NULL: beside the rig's default config) */
	const char *effects;	 /* effects to enable and calibrate, "a,b" (NULL: none) */
	const char *gravel;	 /* gravel model override (NULL: the twin's config) */
	double step_s;		 /* use a sample every step_s of the session (default 10 s) */
	double window_s;	 /* failing windows (default 900 s) */
	int refit;		 /* candidates refitted fully (default 3) */
	double fd_zone_mm;	 /* zones of the twin the sensitivities are taken on (0: 12.5 mm;
				  * < 0: the twin itself) */
	int quiet;
	int propose;		 /* simulate the two leading candidates on other programs */
	FILE *log;		 /* progress, or NULL */
};

#define TC_DIAG_MAX_CHECKS 16
#define TC_DIAG_CHECK_SIGMA 2.0	     /* a cell is checked where the change is this many σ (RMS) */
#define TC_DIAG_CHECK_ALIGNED 0.5    /* and the residual there must go its way (cosine) */

/* One plausibility check of a candidate (diagnose.h, step 5). */
struct tc_diag_check {
	char rule[32];	  /* "shows_where_it_acts", "not_composite_only" */
	char where[40];	  /* "initial_hold/composite", or "strain" */
	double predicted; /* RMS of the candidate's change there, in noise σ */
	double residual;  /* RMS of the residual there before it, in noise σ */
	double explained; /* fraction of the residual's sum of squares there it takes */
	double aligned;	  /* cosine between its change and the residual there */
	int passed;
};

struct tc_diag_candidate {
	char effect[32];
	int q;				/* parameters fitted */
	int pidx[TC_DIAG_MAX_Q];	/* their indexes in the effect's parameter vector */
	double p[16];			/* the effect's whole vector at the fit */
	double explained;		/* fraction of the weighted residual SS it removes */
	double delta_bic;		/* NaN if not refitted */
	double rmse_ue;			/* strain RMSE with it enabled at p (NaN if not refitted) */
	int refitted, at_bound, accepted;
	char confounded_with[160];	/* "alpha_T, gauge_drift" */
	int plausible;			/* every check passed */
	int nchecks;
	struct tc_diag_check check[TC_DIAG_MAX_CHECKS];
};

struct tc_diag_history_row {
	char time_utc[32];
	char effects[256];
	double rmse_ue;
	double rmse_C;
};

struct tc_diagnosis {
	char session[512];
	char gravel[16];
	char enabled[256];		/* effects enabled in the twin for the diagnosis */
	char calibrated[256];		/* those fitted to the session */
	int ncal;			/* calibrated effects and their fitted vectors */
	char cal_effect[8][32];
	double cal_p[8][16];
	struct tc_diag_problem prob;	/* on the sampled times, with the baseline's predictions */
	struct tc_diag_where where;
	struct tc_diag_signature sig;
	double rmse_ue, rmse_C;		/* baseline (after calibration) */
	double rho, n_eff;
	int ncand;
	struct tc_diag_candidate cand[TC_DIAG_MAX_CAND]; /* best first */
	int nmissing;
	int missing[TC_DIAG_MAX_MISSING]; /* indexes into cand */
	double rmse_ue_missing;		/* strain RMSE with the missing effects added */
	double noise_ue;		/* the strain channels' pooled noise σ */
	struct tc_diag_proposal proposal; /* with opts.propose */
	int runs;			/* twin runs made (both models) */
	int runs_fd;			/* of which on the sensitivity model */
	double fd_zone_mm;		/* the sensitivities' zone size */
	double wall_s;
	/* storage */
	double *buf;
};

int tc_diagnose(const char *session_path, const struct tc_diag_opts *o, struct tc_diagnosis **out);
void tc_diagnosis_free(struct tc_diagnosis *d);

#endif
