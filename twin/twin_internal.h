/*
 * twin_internal.h - what the twin's own files share: its configuration (config/twin.conf), the
 * sparse solver wrapper, the thermal grids, the finite-difference meshes, the DEM and the
 * specimens. Nothing outside twin/ includes this; twin.h is the public header.
 */
#ifndef TC_TWIN_INTERNAL_H
#define TC_TWIN_INTERNAL_H

#include "twin.h"

#include <cholmod.h>
#include <pthread.h>

#define TW_G 9.81
#define TW_MAX_SIEVES 16
#define TW_GEN_MODULUS 100e6 /* contact modulus a packing is made with, Pa */
#define TW_HCOLS 7	     /* columns of a DEM pair's history (struct tw_dem: nb_ft) */

/* ---- configuration (twin_config.c) --------------------------------------------------------- */

/* How the DEM composite's mould holds the particles touching it at rest (mould.dem_walls):
 * by Coulomb friction, compression only; its floor held (no sliding, tension carried, never
 * breaking) and its sides by friction; or every wall held, as the continuum gravel's are. */
enum tw_dem_walls { TW_WALLS_FRICTION, TW_WALLS_FLOOR, TW_WALLS_HELD };

struct tw_cfg {
	char path[TC_PATH_LEN];
	/* geometry, m */
	double beam[3], gravel_h, ref[3], gauge_len, ref_gauge_len;
	/* numerics */
	double zone;	     /* m */
	double composite_xy; /* m: the composite's zones in plan (tw_composite_xy) */
	double thermal_dt;   /* s */
	double step_s;	     /* mechanics at least this often while temperatures change */
	double max_dT;	     /* ... and whenever a zone has changed this much, °C */
	double step_tol;     /* adaptive steps: the carried values' error, µε (0: fixed steps) */
	double tol;	     /* equilibrium: unbalanced-force ratio */
	int max_iter;
	double dem_tol;	     /* the DEM composite's ratio */
	int dem_max_iter;
	int dem_tangent;     /* each step from the tangent of the last step's contact state */
	int mc_max_halvings; /* mc: a step is halved at most this many times (to 1/2^n) */
	int threads;
	enum tc_gravel_model gravel;
	/* heat */
	struct tc_thermal_bc bc;
	/* asphalt */
	double alpha0;	     /* constant α without alpha_T, 10⁻⁶/°C (NaN: mean of the free rows) */
	/* mould */
	double wall_friction;
	int dem_walls; /* the DEM's mould walls: TW_WALLS_* */
	/* DEM gravel */
	double size_cut, dmax;	/* m */
	/* the fines phase (twin_dem_pack.c): the gradation finer than this (or than the cut) is
	 * not spheres but fills the skeleton's voids; its mass is carried by the spheres (their
	 * density tw_sphere_density); 0: none, every size down to the cut is spheres. m */
	double fines;
	int nsieve;
	double sieve[TW_MAX_SIEVES], passing[TW_MAX_SIEVES]; /* m, fraction */
	double kn_ks, friction, damping, contact_modulus; /* -, -, -, Pa */
	/* rolling resistance (PFC's rrlinear): kr = ks R̄² with R̄ = r1 r2 / (r1 + r2), the
	 * rolling moment capped at roll_mu R̄ Fn; 0: none */
	double roll_mu;
	/* linear contact bonds (the fines and the suction): every touching gravel pair is
	 * bonded when the layer (or a triaxial sample) is made; a bond carries tension and holds
	 * the contact from sliding until its normal force in tension exceeds bond_sn π r̄² or its
	 * shear force bond_ss π r̄² (r̄ = min(r1, r2)); then it breaks for good and the contact is
	 * a frictional linear one. Pa; 0: no bonds */
	double bond_sn, bond_ss;
	double compaction;	/* Pa */
	double lid_stress;	/* Pa: the beam's weight on the layer */
	double dem_density;
	uint64_t seed;
	/* interlayer (coarse-grained parallel-bond layer) */
	double il_thickness;	/* m: how deep the tack coat reaches into the gravel surface */
	double il_modulus, pb_modulus, pb_kn_ks, pb_sn, pb_ss, il_friction; /* Pa, Pa, -, Pa, Pa */
	double il_coverage;	/* fraction of the contact area the tack coat covers */
	double crust_h;		/* m: depth of the gravel the tack coat binds into a crust (0: none) */
	double crust_E, crust_nu; /* Pa, -: the bound crust's modulus and Poisson's ratio */
	/* continuum gravel */
	double g_E, g_nu, g_phi, g_c, g_t; /* Pa, -, rad, Pa, Pa */
	double g_Ev_ratio;	/* the linear gravel's vertical to horizontal modulus, E_v/E_h */
	/* effects */
	int enabled[TC_EFFECT_MAX];
	int calibrate[TC_EFFECT_MAX]; /* effects.calibrate: the diagnosis fits them to a session */
	double p[TC_EFFECT_MAX][TC_EFFECT_MAX_PARAMS];
	/* the DEM's calibration on the triaxial test (twin.dem_calibration) */
	int ndcal;
	char dcal[3][48];
	int dcal_target[3];  /* E_MPa, friction_deg, cohesion_kPa: a target (1) or a prediction */
	double dcal_tol[3];  /* 0.10 (of E), 1.5 (°), 0.15 (of c) */
	int dcal_max_evals;
	double dcal_stop_within; /* the fit stops within this fraction of every tolerance */
	/* calibration */
	int ncal;
	char cal[3][48];
	int cal_gravel;		/* the gravel model the calibration runs (enum), -1: the model's */
	/* the calibrated block's values that belong to the model the calibration ran (the
	 * continuum gravel's E, ν): where they are and what they replaced */
	int ncal_own;
	size_t cal_own_off[4]; /* offsets in this struct */
	double cal_own_was[4];
	/* the calibrated blocks' effect parameters (EFFECT.PARAM), applied again over the
	 * mixture's material.twin values */
	int ncal_eff;
	size_t cal_eff_off[8];
	double cal_eff_val[8];
	char cache_dir[TC_PATH_LEN];
	int quiet;
};

/* The composite's zones in plan, its beam's and a continuum gravel's alike (the three gravel
 * models on one mesh): composite_zone_mm, or zone_mm where that is coarser. */
static inline double tw_composite_xy(const struct tw_cfg *c)
{
	return c->composite_xy > c->zone ? c->composite_xy : c->zone;
}

int tw_cfg_load(struct tw_cfg *c, const struct tc_config *rig, const struct tc_twin_opts *o);
/* A calibration parameter by name ("dem.contact_modulus_MPa"): its address, the factor from
 * config units to SI, bounds in config units. */
int tw_cfg_param(struct tw_cfg *c, const char *name, double **addr, double *scale, double *lo,
		 double *hi);
/* Sets the parameter to v (config units), and what it sets with it (dem.bond_strength_kPa:
 * both bond strengths); 0 or -EINVAL for an unknown name. */
int tw_cfg_param_set(struct tw_cfg *c, const char *name, double v);
/* An effect's parameter (EFFECT.PARAM) acts only with its effect enabled: an error naming
 * `what` (the option or key that gave it) if it is not; 0 for every other parameter. */
int tw_cfg_param_enabled(const struct tw_cfg *c, const char *name, const char *what);
int tw_cfg_effects_text(const struct tw_cfg *c, char *buf, size_t n);
int tw_cfg_effects_list(const struct tw_cfg *c, const int *which, char *buf, size_t n);

/* ---- sparse SPD solves (twin_sparse.c, CHOLMOD) ------------------------------------------- */

struct tw_sparse {
	cholmod_common cm;
	cholmod_sparse *A; /* upper triangle, CSC */
	cholmod_factor *L;
	cholmod_dense *X, *B, *Y, *E;
	cholmod_sparse *Bset, *Xset; /* tw_sp_solve_subset: the rows of its loads, of its answer */
	cholmod_dense *Xs, *Ys, *Es;
	int n;
	int started;
	int *iperm;
	int simplicial; /* set before tw_sp_build: a factor that tw_sp_diag_update can modify */
	int converted;	/* the factor was made supernodal and converted to simplicial LDLᵀ */
	/* a simplicial factor and the matrix's values as factored, for tw_sp_restore, and
	 * whether tw_sp_diag_update has changed the factor since */
	cholmod_factor *L0;
	double *Ax0;
	int updated;
};

int tw_sp_init(struct tw_sparse *s);
/* Builds A (n × n) from entries (r, c, v) with r <= c; duplicates are summed. */
int tw_sp_build(struct tw_sparse *s, int n, const int *r, const int *c, const double *v, size_t nz);
/* Address of A(j, j), for changing a diagonal (then refactor). */
double *tw_sp_diag(struct tw_sparse *s, int j);
int tw_sp_factor(struct tw_sparse *s);
/* Back to the matrix and the factor of the last tw_sp_factor, exactly, whatever
 * tw_sp_diag_update and tw_sp_diag changed since (an update and its downdate leave the factor
 * off in its last bits, and a diagonal k added and taken away the matrix). */
int tw_sp_restore(struct tw_sparse *s);
/* L Lᵀ := A + k Σ e_j e_jᵀ over the m equations j[] (k may be negative), without refactoring
 * (simplicial factors): one rank-m update; A's own diagonal is the caller's to change. */
int tw_sp_diag_update(struct tw_sparse *s, const int *j, int m, double k);
int tw_sp_solve(struct tw_sparse *s, const double *b, double *x);
/* The rows that tw_sp_solve_subset's loads are on (a copy is kept). */
int tw_sp_subset(struct tw_sparse *s, const int *rows, int nrows);
/* x := A⁻¹ b on the rows that loads on the subset's rows reach in the factor's elimination
 * tree (CHOLMOD's sparse solve: those rows and their ancestors; b zero elsewhere); x's other
 * rows are left as they were. A supernodal factor, or no subset: the whole solve. */
int tw_sp_solve_subset(struct tw_sparse *s, const double *b, double *x);
void tw_sp_matvec(const struct tw_sparse *s, const double *x, double *y);
void tw_sp_free(struct tw_sparse *s);

/* Triplet lists */
struct tw_trip {
	int *r, *c;
	double *v;
	size_t n, cap;
};
int tw_trip_add(struct tw_trip *t, int r, int c, double v);
void tw_trip_free(struct tw_trip *t);

/* ---- heat (twin_thermal.c) ----------------------------------------------------------------- */

/* A box of nodes on a regular grid, one quarter of a specimen (mirror planes at x = 0, y = 0 of
 * the quarter, i.e. the specimen's mid-planes), layers of materials along z. */
struct tw_thermal_mat {
	double k, rho_c; /* W/(m·K), J/(m³·K) */
};

struct tw_thermal {
	int nx, ny, nz; /* nodes */
	double dx, dy, dz;
	double dt;
	int *cell_mat;		/* per z cell layer: material index */
	struct tw_thermal_mat mat[2];
	double *T;		/* nodes, x fastest */
	double *cap;		/* J/K */
	double *gx, *gy, *gz;	/* conductance to the +1 neighbour, W/K */
	double *hA;		/* W/K to the air (Robin faces) */
	unsigned char *fixed;	/* node at the air temperature */
	double *lu[3][2];	/* Thomas factors per direction: sub/diag' */
	double *w1, *w2, *au; /* work */
	double t, air;
	double *T_old;		/* tw_thermal_step_latent: the temperatures before the step */
};

/* Face conditions of a box: for each of -x,+x,-y,+y,-z,+z the face group (or -1: mirror,
 * i.e. no flux) and, for the composite, per z cell layer whether the side faces there belong
 * to the asphalt (exposed) or the gravel (mould). */
struct tw_box_faces {
	int xlo, xhi, ylo, yhi, zlo, zhi; /* TC_FACE_* or -1 (mirror / insulated) */
	int side_gravel_below;		  /* side faces of z cells below this index are mould */
};

int tw_thermal_init(struct tw_thermal *th, int nx, int ny, int nz, double dx, double dy, double dz,
		    const int *cell_mat, const struct tw_thermal_mat *mats, int nmat,
		    const struct tw_box_faces *faces, const struct tc_thermal_bc *bc, double dt,
		    double T0);
void tw_thermal_reset(struct tw_thermal *th, double T0);
/* One step of dt to air_C (Douglas ADI, second order). */
void tw_thermal_step(struct tw_thermal *th, double air_C);
/* The same with an apparent heat capacity of material 1 (the gravel): cx(arg, T) J/(m³·K) on
 * top of its own, e.g. the latent heat of pore water (operator split: each node's change is
 * scaled by C / (C + V_gravel·cx) at the step's mean temperature). */
void tw_thermal_step_latent(struct tw_thermal *th, double air_C, double (*cx)(void *, double),
			    void *arg);
double tw_thermal_at(const struct tw_thermal *th, int i, int j, int k);
void tw_thermal_free(struct tw_thermal *th);

/* ---- finite-difference continuum (twin_fd.c) ------------------------------------------------ */

struct tw_elastic {
	double E, nu;
	double D[6][6];
	double Ke[24][24]; /* box zone, incompatible modes condensed */
	double Bc[6][24];  /* strain at the centre (= zone mean) */
	double g[24];	   /* load of a unit isotropic eigenstrain */
	double V;
};

void tw_elastic_init(struct tw_elastic *m, double E, double nu, double hx, double hy, double hz);
/* The same for a cross-anisotropic material (below); Ev == Eh is tw_elastic_init. */
void tw_elastic_init_cross(struct tw_elastic *m, double Eh, double Ev, double nu, double hx,
			   double hy, double hz);
void tw_mat_D(double E, double nu, double D[6][6]);
/*
 * Cross-anisotropic (transversely isotropic about z) stiffness, Voigt xx yy zz yz xz xy, of a
 * compacted granular layer: Young's modulus Eh in the plane, Ev vertically, one Poisson ratio
 * nu for both the in-plane pair and a horizontal strain under a vertical stress
 * (ε_x = −nu·σ_z/Ev; then the vertical strain under a horizontal stress is −nu·σ_x/Ev too,
 * by symmetry), the shear moduli the isotropic ones of Eh. Positive definite for Ev/Eh
 * above 2nu²/(1 − nu) (0.38 at nu 0.35).
 */
void tw_mat_D_cross(double Eh, double Ev, double nu, double D[6][6]);

/* A box mesh of zones; node (i, j, k) with i fastest. */
struct tw_mesh {
	int nx, ny, nz;	     /* zones */
	double h[3];	     /* zone size */
	double origin[3];
	int nnode;
	int *eq;	     /* 3 per node: equation number or -1 (fixed) */
	int neq;
};

static inline int tw_node(const struct tw_mesh *m, int i, int j, int k)
{
	return i + (m->nx + 1) * (j + (m->ny + 1) * k);
}
void tw_zone_nodes(const struct tw_mesh *m, int i, int j, int k, int nodes[8]);
void tw_node_pos(const struct tw_mesh *m, int n, double x[3]);

/* A finite-difference continuum of one or two box blocks of zones (block 0 the asphalt beam,
 * block 1 the continuum gravel below it), over a quarter of the specimen (symmetry planes at the
 * blocks' x and y origins) or the whole (DEM composite). */
struct tw_block {
	int nx, ny, nz;	  /* zones */
	double origin[3]; /* the corner of the block (for a quarter: the mid-planes) */
	int node0, zone0;
	int mat;	  /* 0 asphalt, 1 gravel */
};

struct tw_spring {	  /* interlayer bond of the continuum: beam node a, gravel node b */
	int a, b;
	double kn, ks;	  /* N/m */
};

/* mc's default halvings of a step that does not converge: none. At the shipped 0.5 °C steps
 * mc's iteration fails at its floor, not for the step's size, and halving moves the answer
 * within mc's spread of ±1 % at 3-4 times the cost (docs/twin.md: how far mc's answer is known);
 * coarser steps want them (test_twin_mc.c). */
#define TW_MC_HALVINGS_DEFAULT 0

struct tw_fd {
	int quarter;
	double h[3];
	double L, W, H, Hg; /* the specimen (full) */
	int nblk;
	struct tw_block blk[2];
	int nnode, nzone;
	int (*zn)[8];
	unsigned char *zmat;
	double *zc;	/* zone centres, 3 per zone (full-specimen coordinates) */
	double *zdepth; /* asphalt zones: depth fraction of the centre from the top; else NaN */
	struct tw_elastic el[4]; /* 0 asphalt, 1 gravel, 2 bound crust, 3 the layer it ends in */
	int *eq, neq;
	int nspr;
	struct tw_spring *spr;
	/* unilateral frictionless supports: the free and reference beams' base, the continuum
	 * gravel's mould side walls (each a penalty spring on one equation, on while pressed) */
	int nsup, *sup_eq;
	signed char *sup_sign; /* +1: the wall resists u > 0; -1: it resists u < 0 */
	unsigned char *sup_on;
	double k_pen;
	/* the linear solve's lift-off forecast: each support's penetration and the load at the
	 * last two steps (sup_hist of them), a list of equations to change */
	double *sup_pen[2], *rhs_hist[2];
	int sup_hist, *sup_work;
	int no_forecast; /* 1: without it (the unit test's reference) */
	int debug;	 /* TCRIG_TWIN_DEBUG was set at the build: mc's iterations to stderr */
	struct tw_sparse sp;
	double *u, *rhs, *fg, *tmp;
	double *eps;		/* per zone: isotropic eigenstrain (strain) */
	double *ep, *ep_old;	/* per zone: plastic strain (mc), 6 each */
	double *xeig;		/* per zone: inelastic strain from effects (6) */
	unsigned char *yield;	/* per zone: yielded in the last step */
	int mc;
	double mc_G, mc_K, mc_phi, mc_c, mc_t;
	double *ext;		/* external nodal forces (DEM coupling wall), neq */
	int nyield;
	double mc_worst;	/* mc: the largest ratio a solve ended with since the reset */
	int mc_unconverged;	/* mc: (sub)steps accepted above the tolerance, at the finest */
	int mc_halvings;	/* mc: (sub)steps halved since the reset, for not converging */
	int mc_substeps;	/* mc: sub-steps committed short of a whole step */
	double *mc_buf;		/* mc's work (twin_fd.c: mc_alloc) */
	double *mc_u0;		/* mc: the last whole solve's displacements, and a load (2 neq) */
	int *mc_rows, mc_nrows;	/* mc: the gravel's equations */
	int mc_whole;		/* mc: the mould's walls changed contact: a whole solve next */
	int mc_max_halvings;	/* mc: the finest sub-step is 1/2^this of a step */
	double mc_h;		/* mc: the sub-step (a fraction of a step) reached, for the next */
	int mc_wait;		/* mc: sub-steps to converge before one twice as long is tried */
	int mc_streak;		/* mc: sub-steps converged since the last change of size */
};

struct tw_fd_params {
	int quarter, support;
	double L, W, H, Hg, h;	  /* m */
	double hxy;		  /* > 0: the zones' size in x and y (h stays the height's) */
	double E_a, nu_a, rho_a;  /* asphalt */
	double E_g, nu_g, rho_g;  /* continuum gravel (bulk density); E_g is its horizontal E */
	double Ev_ratio_g;	  /* its vertical modulus over E_g (0 or 1: isotropic) */
	double kn_area, ks_area;  /* interlayer stiffness per area, Pa/m (continuum composite) */
	double crust_h, E_c, nu_c; /* the bound crust on top of the gravel: depth (m), E, ν */
	int gravel_block;	  /* 1: a continuum gravel block under the beam */
	int no_factor;		  /* assemble only (the DEM composite solves the whole system) */
};

int tw_fd_build(struct tw_fd *fd, const struct tw_fd_params *p);
void tw_fd_free(struct tw_fd *fd);
/* Equilibrium for the zones' eigenstrains (fd->eps, fd->xeig) and external forces: returns the
 * iterations (>= 1) or a negative errno. */
int tw_fd_solve(struct tw_fd *fd, double tol, int max_iter);
/* mc's sub-step control after a (sub)step that converged (ok) or not, the one a size longer
 * than the sub-step before it (grew): fd->mc_h, the next one's fraction of a step (halved on a
 * failure; doubled after fd->mc_wait converged in a row), and mc_wait (doubled when a longer
 * one fails, halved when it converges; 1 to 16). twin_fd.c: mc_solve. */
void tw_mc_next_size(struct tw_fd *fd, int ok, int grew);
/* The state as built: no displacement, eigenstrain, plastic strain, load; every support in
 * contact. 0 or -EDOM (the factor's update failed). */
int tw_fd_reset(struct tw_fd *fd);
/* fd->rhs := gravity + external forces + the zones' eigenstrain loads. */
void tw_fd_rhs(struct tw_fd *fd);
/* Displacement component c at a point (full-specimen coordinates) of block b. */
double tw_fd_disp(const struct tw_fd *fd, int b, int c, const double x[3]);
/* Zone mean strain (6). */
void tw_fd_zone_strain(const struct tw_fd *fd, int z, double e[6]);
int tw_fd_vtk(const struct tw_fd *fd, const char *path, const double *u0);

/* ---- Mohr–Coulomb (twin_mc.c) -------------------------------------------------------------- */

/* Returns the stress on the yield surface (tension positive, Pa) for a trial stress; 1 if it
 * yielded. Non-associated, no dilation; tension cut-off. */
int tw_mc_return(double sig[6], double G, double K, double phi, double c, double t_cut);
void tw_eig_sym3(const double a[6], double w[3], double v[3][3]);

/* ---- DEM (twin_dem.c: the explicit kernel; twin_dem_pack.c: the packing) ------------------ */

/*
 * Spheres with linear contacts (PFC's linear model with the deformability method:
 * kn = E* π r̄² / (r1 + r2), r̄ = min(r1, r2); ks = kn / κ), Coulomb friction with a tangential
 * spring history per contact, Cundall's local damping, box walls with friction, gravity, and a
 * neighbour list with a skin rebuilt from a cell grid (O(N)) when a particle has moved half the
 * skin. Inertial masses may be scaled (quasi-static cycling); gravity uses the real ones.
 */
struct tw_dem {
	int n;
	double *x, *v, *f;	/* 3 n */
	double *w, *tq;		/* angular velocity, torque: 3 n */
	double *r, *m, *minv, *Iinv; /* radius, real mass, 1/inertial mass, 1/inertial moment */
	double E, kn_ks, mu, damp, mu_wall;
	/* the richer contact law (twin_dem.c: pair_loop_rich), tw_cfg's roll_mu, bond_sn,
	 * bond_ss: rolling resistance (PFC's rrlinear: kr = ks R̄², R̄ = r1 r2 / (r1 + r2), the
	 * moment from the relative rotation increment in the contact plane, |M| capped at
	 * roll_mu R̄ max(Fn, 0); pairs only, not the walls) and linear contact bonds (formed by
	 * tw_dem_bond_contacts; strengths in Pa, times π r̄², r̄ = min(r1, r2)). While roll_mu is
	 * 0 and no bond was formed, the plain law's vector paths run. */
	double roll_mu, bond_sn, bond_ss;
	int bonded;		/* bonds formed by tw_dem_bond_contacts (intact or since broken) */
	double g;		/* gravity, m/s² (along -z); 0 off */
	double dt;
	/* box walls: -x +x -y +y -z +z at lo/hi; wall_on: 1 present */
	double lo[3], hi[3];
	int wall_on[6];
	double wall_force[6];	/* the normal force each wall takes, N */
	/* neighbour list over pairs i < j (CSR), with each pair's history: TW_HCOLS columns of
	 * nb_n at nb_ft, column c of pair k at nb_ft[c * nb_n + k]: 0-2 the tangential spring
	 * force on j, 3-5 the rolling moment on j, 6 the bond (1 intact, 0 none or broken: a
	 * double, so that the pair loop vectorises over it with the rest); carried through the
	 * list's rebuilds and the particles' renumbering (the force and moment negated when a
	 * pair's ends swap) */
	int *nb_start, *nb_j;
	double *nb_ft;
	double *nb_fix;		/* the richer law: the pairs at a cap this step (NULL until a
				 * step needs them) */
	double *nb_kn;		/* normal stiffness of each listed pair (at the list's build) */
	double *wall_kn;	/* each particle's normal and shear stiffness on a wall (the same) */
	unsigned char *near_wall; /* particle within reach of a wall at the last list build */
	int nb_n, nb_cap;
	double *xlist, skin, rmax;
	int rebuilds;
	double *wall_ft;	/* 6 walls × 3 per particle */
	unsigned char *wall_hist; /* per particle: the walls whose wall_ft may be nonzero */
	long steps;
	/* the step's two phases (twin_dem.c): each pair's row, the pairs where each particle is
	 * j (CSR, by i), each pair's contact (8 doubles: force on j, n × ft, fn, in contact) */
	int *nb_i, *in_start, *in_k;
	double *nb_out;
	void (*pairs)(struct tw_dem *d, int k0, int k1);
	void (*law)(struct tw_dem *d, int k0, int k1); /* this step's: pairs, or the richer law
							* on the same target */
	double *blk;		/* per 256 particles: normal force, contacts, unbalanced force,
				 * whether one has moved half the skin */
	int moved;		/* a particle has moved half the skin since the list was made */
	struct tw_wall_log {	/* per part of a step: the walls' normal forces, particle order */
		int *k;
		double *fn;
		int n;
	} wlog[3];
	int *wall_k;		/* room for the logs: 6 per particle */
	double *wall_fn;
	int split, band_end;	/* two threads: the second part's first particle; the first
				 * part's rows reach the second's particles up to band_end */
	double split_bias;	/* the first part's time per unit of modelled cost over the
				 * second's, as measured (0: not yet, taken as 1) */
	double part_cost[2];	/* the two parts' modelled costs at this split */
	double part_time[2];	/* and their measured wall times since the list was made */
	int part_steps;
	/* particle order (twin_dem.c, renumber_particles): at every list build the particles are
	 * renumbered by the grid's cells (z slowest, x fastest; in a cell by x, then y, then z),
	 * every per-particle array and each contact's history with them, so that a row's
	 * neighbours are near it in memory and the two threads' shared band is one layer of
	 * cells. id[i]: the stable id of the particle now at i (its index as loaded); slot[e]:
	 * where the particle of id e now is. The order is a function of the positions alone: a
	 * bed gives the same bits whatever order it was loaded in. */
	int *id, *slot;
	int keep_order;		/* 1: the order as loaded (no renumbering: the bench's before) */
	long reorders;		/* list builds that renumbered, and particles they moved */
	long reordered;
	/* threads */
	int nthreads;
	void *pool;
	/* diagnostics of the last step */
	double mean_unbal, mean_contact;
	int ncontacts;
};

int tw_dem_alloc(struct tw_dem *d, int n, int nthreads);
void tw_dem_free(struct tw_dem *d);
/* Sets real and (scaled) inertial masses from the radii and density; scale_inertia makes the
 * smallest particles' critical step apply to all (density scaling), and the time step. */
void tw_dem_masses(struct tw_dem *d, double density, int scale_inertia);
/* Makes the neighbour list; call it after moving particles or changing radii yourself (the
 * steps rebuild it when they have moved a particle half the skin). */
int tw_dem_neighbours(struct tw_dem *d);
/* One explicit cycle; returns the unbalanced-force ratio (mean unbalanced / mean contact). */
double tw_dem_step(struct tw_dem *d);
double tw_dem_kinetic(const struct tw_dem *d);
/* Cycles until the ratio is below tol (at least min cycles) or max cycles; returns cycles. */
long tw_dem_cycle(struct tw_dem *d, double tol, long min_cycles, long max_cycles);
/* The kernel's vector path by name ("avx512", "avx2", "generic"; the widest the CPU runs is
 * taken by default): all give the same bits. -ENOTSUP where the CPU lacks its instructions. */
int tw_dem_set_path(struct tw_dem *d, const char *name);
/* Array a (width values per particle, in the kernel's order) into out in the particles' id
 * order (out[width e + c] = a[width slot[e] + c]). */
void tw_dem_by_id(const struct tw_dem *d, const double *a, int width, double *out);
/* The spatial order of n spheres at x (3 n) of radii r: perm[q] is the index of the q-th, by
 * cells of the largest diameter (z slowest, x fastest), in a cell by x, then y, then z: a
 * function of the positions alone. 0 or -ENOMEM. */
int tw_spatial_order(const double *x, const double *r, int n, int *perm);
/* Bonds every listed pair that touches now (overlap >= 0) with a linear contact bond of
 * d->bond_sn, d->bond_ss (both 0: none is formed); makes the list first if there is none, and
 * widens the skin, if it must, so that a bond stretched to its tensile strength is still
 * listed. Returns the pairs bonded, or a negative errno. */
int tw_dem_bond_contacts(struct tw_dem *d);
/* The bonds intact now. */
int tw_dem_count_bonds(const struct tw_dem *d);
/* Contact stiffnesses of a pair (or a particle and a wall: r2 = 0). */
void tw_dem_contact_k(const struct tw_dem *d, double r1, double r2, double *kn, double *ks);

/* The compacted packing of the gravel layer, cached: positions, radii, and the contact forces
 * it holds (pairs and walls), at rest under gravity in the mould. */
struct tw_pcontact {
	int i, j;	  /* j < 0: wall -(j + 1) */
	double fn;	  /* normal force at rest, N (0 for a near pair) */
	double gap;	  /* at rest: negative overlap (> 0 a gap), m */
	double ft[3];	  /* tangential force at rest */
};

struct tw_packing {
	int n;
	double *x, *r;	  /* 3n, n */
	double L, W, H;	  /* the mould; H the top of the layer (the highest particle) */
	double porosity;  /* solid volume / (L W H) complement */
	int nc;
	struct tw_pcontact *c;
	char path[TC_PATH_LEN];
	int from_cache;
	double gen_wall_s;
	struct tw_pack_figures {  /* tw_packing_measure */
		double band;	  /* m: left out of the interior along each wall and the top */
		double n_interior; /* the sphere skeleton's porosity in the interior */
		double n_whole;	  /* ... and in the whole mould (= porosity) */
		double fines_frac; /* the fines phase's mass fraction P(d_f) */
		double fines;	  /* m: d_f as used, min(fines, size cut) */
		double coord;	  /* closed contacts (pairs and walls) per particle */
		double coord_mech; /* ... without the rattlers, and their contacts */
		int rattlers;	  /* particles with fewer than two closed contacts */
	} fig;
};

int tw_packing_get(const struct tw_cfg *c, double L, double W, double H, struct tw_packing *p);
void tw_packing_free(struct tw_packing *p);
/* Puts the packing in spatial order (tw_spatial_order): its particles and contacts (each
 * particle's pairs by j, then its walls), a pair's ends as i < j. A function of the positions
 * alone: a packing gives the same arrays whatever order it came in. 0 or -ENOMEM. */
int tw_packing_sort(struct tw_packing *p);
/* The fines phase: d_f as used (min(fines, size cut); 0: none) and its mass fraction P(d_f). */
double tw_fines_size(const struct tw_cfg *c);
double tw_fines_fraction(const struct tw_cfg *c);
/* The spheres' density: the grains' over 1 − P(d_f), so that the skeleton weighs what the layer
 * does (the fines rest on it). */
double tw_sphere_density(const struct tw_cfg *c);
/* The layer's porosity with the fines phase filling the skeleton's voids, from the skeleton's
 * n_s: 1 − (1 − n_s) / (1 − P). */
static inline double tw_layer_porosity(double n_s, double fines_frac)
{
	return 1 - (1 - n_s) / (1 - fines_frac);
}
/* The volume of a sphere (centre x, radius R) inside the box lo..hi: exact areas of its slices
 * (a disc in a rectangle, closed form) integrated over height (adaptive Gauss–Kronrod, QAGP,
 * the slices' kinks as break points, to 1e-12 relative). */
double tw_sphere_box_volume(const double x[3], double R, const double lo[3], const double hi[3]);
/* The solid volume of n spheres inside the box lo..hi. */
double tw_solid_in_box(const double *x, const double *r, int n, const double lo[3],
		       const double hi[3]);
/* The packing's figures (p->fig): the skeleton's porosity in the interior (a band of one mean
 * diameter left out along every wall and the top), in the whole mould, the coordination. */
void tw_packing_measure(struct tw_packing *p, const struct tw_cfg *c);
/* Into the twin's info: the packing's figures. */
void tw_packing_info(const struct tw_packing *p, struct tc_twin_info *info);
/* Random placement without overlap of spheres at a fraction s of the radii rf (largest first)
 * in the box lo..hi (d->x). The count placed, or -EAGAIN / -ENOMEM. */
int tw_pack_place(struct tw_dem *d, const double *rf, double s, const double lo[3],
		  const double hi[3], uint64_t seed);
/* Makes a skeleton dense, the layer's and the triaxial sample's alike: the spheres (placed by
 * tw_pack_place at PACK_PLACE_SCALE of rf, by id, in a box where at full size they fill about
 * half of it) grow to rf without friction, the walls in `servo` (bit k: wall k, -x +x -y +y
 * -z +z) compact them, still without friction, to the compaction stress and hold it until
 * they are at rest (the densest state they reach); then friction (mu on pairs, mu_wall on the
 * walls) and gravity g come on at the same stress, to rest. Returns the cycles, or < 0. */
struct tw_pack_spec {
	double density;	/* of the spheres, kg/m³ */
	double stress;	/* Pa */
	unsigned servo;
	double mu, mu_wall, g;
};
long tw_pack_dense(struct tw_dem *d, const double *rf, const struct tw_pack_spec *s);
#define PACK_PLACE_SCALE 0.55
/* Radii with the gradation (coarser than d_f; between d_f and the cut at the cut) for a volume
 * of spheres; deterministic in seed. */
int tw_gradation_radii(const struct tw_cfg *c, double volume, uint64_t seed, double **r, int *n);
/* Generates the layer's packing in the mould (no cache): tw_pack_dense with the lid servoed,
 * the count of spheres from porosity (the whole mould's, a first guess: corrected once if the
 * layer ends more than 1 % off H), unloading to the beam's weight, measured. */
int tw_packing_generate(const struct tw_cfg *c, double L, double W, double H, double porosity,
			struct tw_packing *p, FILE *log);

/* ---- specimens and the model (twin_model.c, twin_beam.c, twin_composite.c) ----------------- */

enum tw_kind { TW_FREE, TW_COMPOSITE, TW_REFERENCE };

struct tw_gauge {
	int ch;		 /* rig channel */
	double depth;	 /* fraction from the top surface */
};

struct tw_sensor {
	int ch;
	int where;	/* 0 top surface centre, 1 gravel surface (interface) centre, 2 air */
};

struct tw_model;

/* The mechanical solver of a specimen (beam alone or beam + gravel). */
struct tw_mech;

struct tw_specimen {
	enum tw_kind kind;
	struct tw_model *model;
	double L, W, H, Hg;
	struct tw_thermal th;
	int ng, ns;
	struct tw_gauge g[TC_MAX_CH];
	struct tw_sensor s[TC_MAX_CH];
	struct tw_mech *mech;
	/* the zones' eigenstrain (µε) at the last mechanics step, and now */
	int nzone;
	double *eps_last, *eps_now;
	/* output history: values at the last two mechanics steps, for extrapolation */
	double t_mech[2];
	double val_mech[2][TC_MAX_CH];	 /* gauge strains */
	double theta_mech[2][TC_MAX_CH]; /* proxy (local free strain) at those steps */
	int nmech;
	double theta_now[TC_MAX_CH], theta_prev[TC_MAX_CH];
	double t_th_prev;
	double T_sensor[TC_MAX_CH], T_sensor_prev[TC_MAX_CH];
	double T_gauge[TC_MAX_CH], T_gauge_prev[TC_MAX_CH]; /* at each gauge, on the side face */
	long iterations;
	int steps;
	int rc;
	char err[256]; /* the message of a failure on the worker thread (tc_err's is per thread) */
	/* adaptive mechanics steps: the change (°C's worth) and the time that trigger the next
	 * step, the largest error of the values carried between steps (µε), the air at the last
	 * two steps, and how much finer than the configured steps they may go (1 unless the air
	 * has just changed course) */
	double dT_next, dt_next, step_err_max, air_mech[2], step_floor;
	int kink; /* the air changed course since the last step */
	double wall_thermal, wall_mech; /* seconds spent, for the benchmarks */
};

struct tw_model {
	const struct tc_config *rig;
	struct tw_cfg cfg;
	const struct tc_effect_ops *eff[TC_EFFECT_MAX];
	int neff;
	double T0;
	double t, air, t_th; /* time, air, time of the last thermal step */
	struct tw_specimen sp[3];
	int nsp;
	/* measured hooks' state */
	double *meas_state;
	double last_values[TC_MAX_CH];
	double last_T_own[TC_MAX_CH]; /* each channel's own true temperature, at the same time */
	double t_last_values;
	/* workers */
	pthread_t thr[2];
	int nthr;
	pthread_mutex_t mu;
	pthread_cond_t cv_go, cv_done;
	int go_gen, done_count, quit;
	void (*job)(void *); /* the worker's next job, and its argument */
	void *job_arg;
	struct tw_packing pack;
	int have_pack;
};

/* Free thermal strain of the asphalt (µε from T0) at T and depth fraction d, effects applied. */
double tw_asphalt_strain(const struct tw_model *m, double T, double d);
double tw_gravel_strain(const struct tw_model *m, double T);
/* A DEM particle's radius strain (µε from T0) at the temperature T of its centre, from the
 * particle hooks, and the radius R (at T0) becomes there. */
double tw_particle_strain(const struct tw_model *m, double T);
double tw_particle_radius(const struct tw_model *m, double R, double T);
/* The gravel's extra heat capacity (J/(m³·K)) at T from the gravel hooks (latent heat). */
double tw_gravel_extra_cap(const struct tw_model *m, double T);
int tw_has_gravel_heat(const struct tw_model *m);
int tw_has_stress_update(const struct tw_model *m);
/* The interlayer hooks: fills b's scales (from 1) for its state; 0 if no effect acts there. */
int tw_interlayer_scale(const struct tw_model *m, struct tc_bond_ctx *b);

/* Mechanics of one specimen: build, reset, solve for the current eigenstrains, read gauges. */
int tw_mech_create(struct tw_specimen *sp);
void tw_mech_reset(struct tw_specimen *sp);
int tw_mech_solve(struct tw_specimen *sp, double t, double dt);
void tw_mech_gauges(const struct tw_specimen *sp, double *strain_ue);
/* The top surface's rise at the beam's end over its middle since rest (µm, centreline): a
 * beam curling up is positive. */
double tw_mech_end_lift_um(const struct tw_specimen *sp);
void tw_mech_destroy(struct tw_specimen *sp);
int tw_mech_vtk(const struct tw_specimen *sp, const char *dir, const char *prefix, int frame);
void tw_mech_info(const struct tw_specimen *sp, struct tc_twin_info *info);

/* The zone centre's temperature from the thermal grid (quarter, mirrored). */
double tw_zone_T(const struct tw_specimen *sp, double x, double y, double z);

#endif
