/*
 * twin_dem_couple.h - the composite specimen with DEM gravel: the asphalt beam's continuum
 * coupled through its bottom face (the coupling wall) and the coarse-grained tack-coat bonds to
 * the gravel packing in its mould, solved quasi-statically (twin_dem_couple.c).
 */
#ifndef TC_TWIN_DEM_COUPLE_H
#define TC_TWIN_DEM_COUPLE_H

#include "twin_internal.h"

struct tw_demc;

int tw_demc_create(struct tw_demc **d, struct tw_specimen *sp);
/* The same on a packing of the caller's (taken over: *pk is left empty), laid under the
 * beam's face as the layer's packing is (its highest particle's top at the face): for the
 * tests of regular packings. */
int tw_demc_create_packed(struct tw_demc **d, struct tw_specimen *sp, struct tw_packing *pk);
void tw_demc_destroy(struct tw_demc *d);
void tw_demc_reset(struct tw_demc *d);
/* Equilibrium for the beam's current eigenstrains (in its fd's eps); returns iterations. */
int tw_demc_solve(struct tw_demc *d, double t, double dt);
struct tw_fd *tw_demc_fd(struct tw_demc *d);
/* The DEM composite of a specimen (twin_mech.c), or NULL: for the tests of its coupling. */
struct tw_demc *tw_mech_dem(const struct tw_specimen *sp);
void tw_demc_info(const struct tw_demc *d, struct tc_twin_info *info);
/* The gravel's contact bonds (dem.bond_*): made when the layer was, and broken since the
 * last reset. */
void tw_demc_gravel_bonds(const struct tw_demc *d, int *made, int *broken);
int tw_demc_vtk(const struct tw_demc *d, const char *path);
/* The coupled solve's normal contact law: the force (N, compression positive) of a contact
 * holding fn0 at rest (or open by gap0 there), of stiffness kn, whose ends have moved apart by
 * dn and whose particles have grown by `grow` (the sum of their radius changes, m); a bonded
 * contact carries tension, another is compression only (≤ 0: open). */
double tw_demc_normal_force(double fn0, double gap0, double kn, double dn, double grow, int bonded);
/* The coupling wall at the last evaluation of the contacts: the force and moment (about the
 * origin) the particles put on the beam's face, summed over their contacts at the points of
 * the face above their centres (wall[0..2] force, N; wall[3..5] moment, N·m), and the same of
 * the forces the contacts put on the face's grid points (nodes). Equal to round-off: the
 * grid points carry the contacts' forces with the bilinear weights, which sum to one and
 * reproduce the point's position. */
/* The coarse-grained interlayer bond of a particle of radius R whose top is a gap g below the
 * face (SI): normal stiffness in tension and in compression, shear stiffness (N/m), moment
 * stiffness about the particle's top point (N·m/rad), the areas (m²) over which the parallel
 * bond's tensile and shear strengths give the bond's (N). 0 (b zeroed) where the coat does not reach the particle. The patch test
 * (twin_interlayer.c) compares it with the resolved layer of spheres. */
struct tw_demc_bond {
	double kn_t, kn_c, ks, kr, area, area_s, Fn_max, Fs_max;
};
int tw_demc_coarse_bond(const struct tw_cfg *cf, double R, double g, struct tw_demc_bond *b);
void tw_demc_wall_balance(const struct tw_demc *d, double wall[6], double nodes[6]);

#endif
