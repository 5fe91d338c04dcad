/*
 * diag_locate.h - where a twin fails and what its residual looks like: error per channel, per
 * phase and per temperature band, the time windows of the largest residual, sensor faults, and the
 * fit of the residual to generic shapes (proportional to time, to the temperature drop, to the
 * cooling rate, a step below a temperature; only in the composite; growing with depth).
 *
 * Works on arrays only: the measured and predicted values of every channel the twin predicts,
 * on the session's scan times, with the phase of each scan.
 */
#ifndef TC_TWIN_DIAG_LOCATE_H
#define TC_TWIN_DIAG_LOCATE_H

#include "../core/core.h"

#define TC_DIAG_MAX_FAILURES 32
#define TC_DIAG_N_PHASES 3 /* initial_hold, ramp, final_hold */
#define TC_DIAG_MAX_BANDS 16
#define TC_DIAG_MAX_SHAPES 12

struct tc_diag_channel {
	char name[32];
	int is_strain;
	char specimen[16];
	double depth_frac;
	double *meas, *pred; /* n values each; NaN where missing */
	double *resid;	     /* meas − pred */
	const double *T;     /* the temperature that places each sample in a band */
	double sigma;	     /* noise σ estimated from the residual's scan-to-scan scatter */
	int fault;	     /* set by tc_diag_sensor_faults: a broken sensor, not physics */
	char fault_text[128];
};

struct tc_diag_problem {
	size_t n;
	const double *t;
	const int *phase; /* 0 initial hold, 1 ramp, 2 final hold, 3 done */
	double t_cool;	  /* start of the ramp */
	double T_start;	  /* temperature before cooling */
	int nch;
	struct tc_diag_channel ch[TC_MAX_CH];
};

struct tc_diag_failure {
	int channel;
	double t_start, t_end;
	int phase; /* of most of the window */
	double T_lo, T_hi;
	double rmse;
};

struct tc_diag_band {
	double T_lo, T_hi;
	double rmse[TC_MAX_CH]; /* NaN where a channel has no sample in the band */
};

struct tc_diag_where {
	double rmse[TC_MAX_CH];
	double rmse_phase[TC_MAX_CH][TC_DIAG_N_PHASES];
	double rmse_strain; /* over all strain channels */
	int nbands;
	struct tc_diag_band band[TC_DIAG_MAX_BANDS];
	int nfail;
	struct tc_diag_failure fail[TC_DIAG_MAX_FAILURES];
};

/* Residuals, noise estimates (from the scan-to-scan differences, robust to slow misfit). */
void tc_diag_residuals(struct tc_diag_problem *p);
/* Error per channel, phase and 5 °C band; failing windows of window_s seconds. */
void tc_diag_where(const struct tc_diag_problem *p, double window_s, struct tc_diag_where *w);

struct tc_diag_shape {
	char name[32];	/* time, temperature, cooling_rate, step_below, hold_decay,
			 * hold_growth */
	char text[160]; /* what it means, in words */
	double explained; /* fraction of the strain residual's sum of squares it takes */
	double param;	  /* step_below: the temperature; hold_*: the time constant, s */
	double amp[TC_MAX_CH]; /* per channel amplitude (µε per unit of the shape) */
};

struct tc_diag_signature {
	int nshapes;
	struct tc_diag_shape shape[TC_DIAG_MAX_SHAPES]; /* best first */
	double composite_share; /* of the strain residual's sum of squares, in the composite */
	double free_share;
	double depth_ratio_free, depth_ratio_composite; /* rms(3/5) / rms(1/5) */
	double temperature_rmse_C; /* of the temperature sensors' residual */
};

void tc_diag_signature(const struct tc_diag_problem *p, struct tc_diag_signature *s);

/* Marks channels whose data look like a broken sensor: stuck (flat), open (over range or a
 * jump to a rail), mostly missing, or a step no physics makes. Returns how many. */
int tc_diag_sensor_faults(struct tc_diag_problem *p);

#endif
