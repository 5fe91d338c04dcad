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

#endif
