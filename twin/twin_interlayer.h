/*
 * twin_interlayer.h - the resolved interlayer: bonded spheres between two rigid bodies (the
 * beam's face above, a gravel particle or a plate below), solved quasi-statically with PFC's
 * parallel bonds, and the patch test of the DEM composite's coarse-grained bond against it
 * (twin_interlayer.c).
 */
#ifndef TC_TWIN_INTERLAYER_H
#define TC_TWIN_INTERLAYER_H

#include "twin_internal.h"

enum { TW_IL_TOP = -1, TW_IL_BOTTOM = -2 }; /* a bond's other end: a rigid body */

/* The bond's material (SI): linear contact modulus, parallel-bond modulus, kn/ks (both
 * parts), tensile and shear strengths. */
struct tw_il_mat {
	double Ec, Eb, kappa, sn, ss;
};

struct tw_il_bond {
	int i, j;     /* sphere i; j a sphere or TW_IL_TOP / TW_IL_BOTTOM */
	double n[3];  /* unit normal from i to j */
	double xc[3]; /* the contact point */
	double rb, L; /* bond radius (the smaller), length L of kn = E A / L (m) */
	int intact;   /* the parallel bond holds */
	int lin;      /* the linear contact part is closed (in compression) */
};

struct tw_il_net {
	int n, nb, ncap, bcap;
	double *x, *r; /* sphere centres and radii (m) */
	struct tw_il_bond *b;
	double ref[2][3];  /* the reference points of the top and bottom bodies' motions */
	double cover;	   /* the patch: the plan area its bridging spheres cover, a fraction */
	double kground[3]; /* rotational springs of every sphere to the ground (N·m/rad): the
			    * mean field of a sphere's lateral neighbours (tw_il_mean_field) */
	struct tw_il_mat mat;
	struct tw_sparse *sp; /* the factor, kept while the spheres and bonds are these */
	int sp_n, sp_nb;
};

/* A rigid motion of each body: translation (m) and rotation (rad) about its reference point. */
struct tw_il_motion {
	double top[6], bot[6];
};

/* The response of the network to a motion scaled from zero until the bonds have broken:
 * k the initial stiffness (the w-component of the force the top body puts on the network per
 * unit of the motion), peak the largest force on the way (N or N·m), at_peak the motion's
 * scale there, first the force at the first bond's break, broken how many broke by then. */
struct tw_il_curve {
	double k, peak, at_peak, first;
	int broken;
};

void tw_il_init(struct tw_il_net *net, const struct tw_il_mat *mat);
void tw_il_free(struct tw_il_net *net);
int tw_il_add_sphere(struct tw_il_net *net, const double x[3], double r);
/* A bond from sphere i to j (a sphere or a body) with the given normal, point, radius, L. */
int tw_il_add_bond(struct tw_il_net *net, int i, int j, const double n[3], const double xc[3],
		   double rb, double L);
int tw_il_bond_spheres(struct tw_il_net *net, int i, int j);
/* Linear solve for a motion with the bonds' current state: u (6 a sphere, may be NULL) and
 * the force and moment the top body puts on the network (about its reference point). */
int tw_il_solve(struct tw_il_net *net, const struct tw_il_motion *m, double *u, double F[6]);
/* Loads by the motion from zero, bond by bond to failure (or max_breaks), w the component of
 * the top body's force (6: force, moment) measured. */
int tw_il_load(struct tw_il_net *net, const struct tw_il_motion *m, const double w[6],
	       int max_breaks, struct tw_il_curve *c);

/* The coarse-grained bond from the mean field of the coat's spheres (SI): each sphere bridging
 * the gap between the face and a particle of radius R whose top is a gap g below it, under a
 * coat t thick, held by its bonds to both and, against rotation, by its lateral neighbours;
 * summed over the cap at the monolayer's plan coverage. Fills b (twin_dem_couple.h); 0 where
 * no sphere of the coat reaches the particle. */
struct tw_demc_bond;
int tw_il_mean_field(const struct tw_il_mat *mat, double R, double g, double t,
		     struct tw_demc_bond *b);

/* ---- the patch test: one gravel particle under the beam's face ---------------------------- */

struct tw_il_patch {
	double R, gap;	    /* particle radius, gap from its top to the face (m) */
	int spheres, bonds; /* the resolved layer */
	double cover;	    /* the plan area of the particle's reach its spheres cover */
	/* resolved, then coarse-grained: normal stiffness in tension and in compression, shear
	 * stiffness (N/m), tensile and shear strength (N), rocking stiffness about the particle's
	 * top and about its centre (N·m/rad) */
	double kt[2], kc[2], ks[2], Ft[2], Fs[2], krot_top[2], krot_c[2];
};

/* The resolved patch and the coarse-grained bond (tw_demc_coarse_bond) for one particle. */
int tw_il_patch_run(const struct tw_cfg *cf, double R, double gap, struct tw_il_patch *p);
/* The patch at n gaps spread evenly over the coat's reach, (k + ½) t / n, and their mean: the
 * population of particles a coat bonds (a single patch of a few spheres is off the mean field
 * by their discreteness, ±10 %; the layer is the sum over its particles). */
int tw_il_patch_gaps(const struct tw_cfg *cf, double R, int n, struct tw_il_patch *rows,
		     struct tw_il_patch *sum);

#endif
