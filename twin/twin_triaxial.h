/*
 * twin_triaxial.h - one triaxial test on a sample already built (twin_triaxial.c): the test
 * of tcrig twin --triaxial on its random sample, and the unit test's regular packing.
 */
#ifndef TC_TWIN_TRIAXIAL_H
#define TC_TWIN_TRIAXIAL_H

#include "twin_internal.h"

/* d holds the sample: positions, radii, masses (tw_dem_masses), the contact parameters and the
 * six walls on at the sample's box, the walls frictionless. Servoes all walls to an isotropic
 * s3 (Pa) (without rolling resistance: d->roll_mu is held off until the shear), bonds the
 * pairs then touching if d->bond_sn or d->bond_ss is set (tw_dem_bond_contacts), then the
 * friction and the rolling resistance come on and the top platen moves down to end_strain with
 * the side walls servoed to s3; t gets the curve and the figures. 0 or -ENOMEM. */
int tw_triaxial_test_sample(struct tw_dem *d, double density, double friction, double s3,
			    double end_strain, struct tc_triaxial_test *t);

/* What the shear of a sample does and how its curve is read (twin_triaxial.c's constants and
 * the platen's speeds for that sample: the inertial number's target at its σ3 and time step). */
struct tw_triaxial_params {
	double end_strain;
	double servo_step; /* a side wall's move a step per relative stress error, m */
	double servo_ki;   /* ... and per the sum of its errors so far, of that */
	double platen_slow, platen_fast; /* the platen's two speeds, axial strain a step */
	double density;	   /* the spheres', kg/m³ (tw_sphere_density) */
	int record_every;  /* a record of the curve every this many steps */
	int smooth_w;	   /* the peak and moduli read from a running mean over this many records */
	double elastic_upto; /* the elastic stage: the curve up to this fraction of the peak */
};

/* The platen's path over the shear as the test drives it, from rest to p->end_strain: de[k]
 * the axial strain of step k (positive: down), in_cycle[k] 1 while the unload-reload cycle
 * runs (those steps are not recorded in the curve). Returns the number of steps (at most max)
 * or -ENOMEM. */
int tw_triaxial_platen_path(const struct tw_triaxial_params *p, double *de,
			    unsigned char *in_cycle, int max);

/* Writes the consolidated sample d (at s3, Pa) for another DEM code into dir: a LIGGGHTS data
 * file and the test's parameters (twin_triaxial_export.c, docs/twin-triaxial.md). */
int tw_triaxial_export(const struct tw_dem *d, const struct tw_cfg *c, double s3,
		       const struct tw_triaxial_params *p, const char *dir);

/* The consolidated sample of one confining stress, kept between runs that do not change what
 * shapes it (the key: the sample's size, σ3, gradation, fines cut, seed, contact modulus, kn/ks,
 * damping, density, compaction stress, friction): a calibration of the rolling resistance or
 * the bonds consolidates once. */
#define TW_TRIAX_KEYS (13 + 2 * TW_MAX_SIEVES)
struct tw_triax_sample {
	int nkey;
	double key[TW_TRIAX_KEYS];
	int n;
	double *x, *r; /* 3 n, n: as the kernel left them */
	double lo[3], hi[3], rmax;
	double porosity_interior; /* the skeleton's, one mean diameter in from the walls */
	double wall_s; /* what the consolidation took */
};
struct tw_triax_cache {
	struct tw_triax_sample s[3];
};
void tw_triax_cache_free(struct tw_triax_cache *cache);

/* The three tests of tcrig twin --triaxial on the material of c (res's lab figures left as
 * they are), with the consolidated samples of cache where they fit (NULL: none kept); each
 * consolidated sample also written to export_dir for LIGGGHTS (NULL: none). */
int tw_triaxial_run(const struct tw_cfg *c, struct tw_triax_cache *cache, const char *export_dir,
		    struct tc_triaxial_result *res, FILE *log);

/* ---- the inverse method (twin_dem_calib.c): parameters fitted to targets --------------- */

#define TW_FIT_MAX  4
#define TW_FIT_MEMO 64
struct tw_fit_param {
	const char *name;
	double lo, hi, start; /* bounds and the starting value */
};
struct tw_fit_target {
	const char *name;
	double value, tol; /* the target, and how far off it is met (the residual's unit) */
};
/* The model: the figures out[nt] at the parameters v[np]; 0 or a negative errno. */
typedef int (*tw_fit_eval_fn)(void *ctx, const double *v, double *out);
struct tw_fit {
	int np, nt;
	struct tw_fit_param p[TW_FIT_MAX];
	struct tw_fit_target t[TW_FIT_MAX];
	tw_fit_eval_fn eval;
	void (*best)(void *ctx); /* called when the evaluation just made is the best so far */
	void *ctx;
	FILE *log;     /* each evaluation, a line (NULL: none) */
	int max_evals;	    /* evaluations at most */
	double stop_within; /* stop at an evaluation within this fraction of every tolerance
			     * (0: 1, within the tolerances) */
	/* the result: the best point evaluated and its figures */
	double v[TW_FIT_MAX], out[TW_FIT_MAX], worst; /* worst: the largest |misfit| / tol */
	int met;				      /* every target within its tolerance */
	int evals, iterations, done, out_of_evals, converged, rc;
	int restarts;	/* from the best point, the Jacobian's step doubled */
	double fd_step; /* the Jacobian's step in the mapped variables */
	double last_x[TW_FIT_MAX], last_out[TW_FIT_MAX]; /* the Jacobian's base */
	int nmemo;					 /* the points evaluated */
	double memo_x[TW_FIT_MEMO][TW_FIT_MAX], memo_out[TW_FIT_MEMO][TW_FIT_MAX];
};
/* Fits f->p to f->t by nonlinear least squares (gsl_multifit_nlinear) on the residuals
 * (model − target) / tol, stopping at the first evaluation that meets every target within
 * its tolerance. 0 (f->met says whether the best point meets them all), or the model's error. */
int tw_fit_run(struct tw_fit *f);

#endif
