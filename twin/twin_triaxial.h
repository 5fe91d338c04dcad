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

/* What the shear that follows does and how its curve is read (twin_triaxial.c's constants). */
struct tw_triaxial_params {
	double end_strain;
	double servo_step; /* a side wall's move a step per relative stress error, m */
	double servo_ki;   /* ... and per the sum of its errors so far, of that */
	int record_every;  /* a record of the curve every this many steps */
	int smooth_w;	   /* the peak and moduli read from a running mean over this many records */
	double elastic_upto; /* the elastic stage: the curve up to this fraction of the peak */
};

/* Called with the sample consolidated at s3, before the friction comes on; a negative return
 * ends the test with it. */
struct tw_triaxial_hook {
	int (*consolidated)(const struct tw_dem *d, double s3, const struct tw_triaxial_params *p,
			    void *arg);
	void *arg;
};

/* tw_triaxial_test_sample with a hook after the consolidation (NULL: none), before the bonds
 * are formed. */
int tw_triaxial_test_sample_hooked(struct tw_dem *d, double density, double friction, double s3,
				   double end_strain, const struct tw_triaxial_hook *hook,
				   struct tc_triaxial_test *t);

/* The platen's path over the shear as the test drives it, from rest to end_strain: de[k] the
 * axial strain of step k (positive: down), in_cycle[k] 1 while the unload-reload cycle runs
 * (those steps are not recorded in the curve). Returns the number of steps (at most max) or
 * -ENOMEM. */
int tw_triaxial_platen_path(double end_strain, double *de, unsigned char *in_cycle, int max);

/* Writes the consolidated sample d (at s3, Pa) for another DEM code into dir: a LIGGGHTS data
 * file and the test's parameters (twin_triaxial_export.c, docs/twin-triaxial.md). */
int tw_triaxial_export(const struct tw_dem *d, const struct tw_cfg *c, double s3,
		       const struct tw_triaxial_params *p, const char *dir);

#endif
