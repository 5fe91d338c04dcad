/*
 * twin.h - the digital twin of the thermal contraction test: a coupled finite-difference /
 * discrete-element model of the free, composite and reference beams that predicts every strain
 * gauge and temperature sensor of the rig from the chamber's air temperature. This is twin/'s
 * public header.
 *
 *  - Heat: 3-D finite differences through the beams and the gravel layer (Douglas ADI), faces
 *    at the air, the lubricated base and the mould faces as config/twin.conf says.
 *  - Asphalt: 3-D continuum of box zones (about 5 mm, incompatible-mode hexahedra: exact in
 *    bending), linear elastic, eigenstrain from the local temperature, quasi-static.
 *  - Gravel: DEM spheres with the gradation (size cut configurable), linear contacts with
 *    friction, a compacted packing made once and cached on disk; or a continuum (`linear`,
 *    `mc` Mohr–Coulomb with tension cut-off) on the same mesh and interface.
 *  - Interlayer: a coarse-grained parallel-bond layer between the gravel and the beam's bottom
 *    face, which is the coupling wall: its contact forces go to the face's grid points.
 *  - Effects (twin_effects.h): alpha_T and whatever twin/effects/ holds.
 *
 * Use:
 *   struct tc_twin_opts o; tc_twin_opts_init(&o);
 *   tc_twin_create(&tw, rig_cfg, &o);            // builds (the DEM packing from the cache)
 *   for each air reading: tc_twin_advance(tw, t, air_C); tc_twin_values(tw, v);
 *   or a whole history: tc_twin_run(tw, t[], air[], n, out, &res);   (resets first)
 *   tc_twin_set_effect(tw, "alpha_T", 1, p); tc_twin_run(...);          (re-run with new p)
 *
 * Values are in the rig's channel order (cfg->ch): strain in µε from the start of the test
 * (contraction negative), temperatures in °C; NaN for a channel the twin does not model.
 * A twin is used by one thread at a time; it runs its specimens on its own worker threads.
 */
#ifndef TC_TWIN_H
#define TC_TWIN_H

#include "../config/config.h"
#include "twin_effects.h"

enum tc_gravel_model { TC_GRAVEL_DEM, TC_GRAVEL_LINEAR, TC_GRAVEL_MC, TC_GRAVEL_NONE };

struct tc_twin_opts {
	const char *config;  /* twin.conf (NULL: twin.conf in the rig's folder) */
	const char *gravel;  /* "dem" | "linear" | "mc" (NULL: the config's) */
	const char *effects; /* "a,b" enables exactly these ("" none; NULL: the config's) */
	double zone_mm;	     /* NaN: the config's */
	double size_cut_mm;  /* NaN: the config's */
	const char *cache_dir; /* NULL: $TCRIG_CACHE, else $XDG_CACHE_HOME/tcrig, ~/.cache/tcrig */
	int threads;	     /* worker threads (0: the config's) */
	int quiet;	     /* no progress messages on stderr */
	/* --triaxial: each consolidated sample written here (NULL: none) */
	const char *export_sample_dir;
	int fixed_steps;     /* mechanics at the configured steps, never coarser (step_tolerance_ue
			      * 0): predictions that move smoothly with an effect's parameters */
	/* calibration parameters set programmatically ("dem.contact_modulus_MPa", value in the
	 * config's units), after the config's own and its calibrated block */
	int nset;
	const char *set_name[4];
	double set_value[4];
};

void tc_twin_opts_init(struct tc_twin_opts *o);

struct tc_twin_model;

int tc_twin_create(struct tc_twin_model **tw, const struct tc_config *rig, const struct tc_twin_opts *o);
void tc_twin_destroy(struct tc_twin_model *tw);

/* Back to the start: every specimen at the program's initial temperature, at rest, t = 0. */
int tc_twin_reset(struct tc_twin_model *tw);
/* Advances to session time t (>= the last); the air was air_C since the last call. */
int tc_twin_advance(struct tc_twin_model *tw, double t, double air_C);
/* The predicted value of every channel at the last advance (see above). Between the twin's
 * own steps (twin.step_s, twin.max_dT_C) the values are extrapolated linearly from its last
 * two steps. */
void tc_twin_values(const struct tc_twin_model *tw, double *v);
/* Each channel's own true temperature at the last advance, what its instrument's errors
 * follow (the measured-value effects): a strain gauge's is the side face's at its depth and
 * mid-length, a sensor's its true reading, the chamber's the air. */
void tc_twin_instrument_T(const struct tc_twin_model *tw, double *T);
double tc_twin_time(const struct tc_twin_model *tw);

/* ---- a whole history ---------------------------------------------------------------------- */

struct tc_twin_result {
	int nstrain;
	int strain_idx[TC_MAX_CH];  /* channel index of each strain channel */
	double alpha[TC_MAX_CH];    /* per strain channel, 10⁻⁶/°C, as RIG.md defines it */
	double alpha_free, alpha_comp, R;
	/* the top surface's rise at the beam's end over its middle at the end of the run, since
	 * rest (µm, on the centreline; NaN where the twin has no such specimen): a measurement
	 * the rig does not make (two LVDTs on the beam), which tells a base that holds the beam
	 * flat from one that bends it */
	double lift_free_um, lift_comp_um;
	double wall_s;		    /* wall time of the run */
	int steps;		    /* mechanical steps taken */
	long iterations;	    /* solver iterations over the run */
};

/* Resets, then runs along the air history (t[i], air[i]) (t increasing, t[0] = 0). If out is
 * not NULL it receives n rows of nch values (the channels at each t[i]). α is computed from the
 * run as the rig computes it: ε_0, T_0 means over the last alpha_baseline_s of the initial
 * hold, ε_t, T_t means over the last alpha_baseline_s of the history. The values are those of
 * tc_twin_advance and tc_twin_values at each t[i], bit for bit; with the worker thread the
 * composite runs through the whole history on it while the beams run beside it, and a run
 * after a reset repeats the one before. */
int tc_twin_run(struct tc_twin_model *tw, const double *t, const double *air, size_t n, double *out,
		struct tc_twin_result *res);
/* The same, with each row's instruments' own temperatures (tc_twin_instrument_T) in out_T
 * (n rows of nch; NULL: none). */
int tc_twin_run_T(struct tc_twin_model *tw, const double *t, const double *air, size_t n,
		  double *out, double *out_T, struct tc_twin_result *res);
/* The rig's program as an air history at 1 s (the setpoint), n = duration + 1. */
int tc_twin_program_history(const struct tc_config *rig, double **t, double **air, size_t *n);

/* ---- effects ------------------------------------------------------------------------------ */

/* Enables or disables an effect; p (the effect's nparam values, NULL: keep the current) sets
 * its parameters, checked against their bounds. The next step uses them; a parameter that
 * shapes the model (the boundary conditions) takes effect at the next reset. */
int tc_twin_set_effect(struct tc_twin_model *tw, const char *name, int enabled, const double *p);
/* Current state of an effect: returns 1 enabled, 0 disabled, negative if unknown. */
int tc_twin_get_effect(const struct tc_twin_model *tw, const char *name, double *p);

/* ---- what it is ---------------------------------------------------------------------------- */

struct tc_twin_info {
	enum tc_gravel_model gravel;
	const char *gravel_name;
	int particles;		/* DEM gravel particles (0 for a continuum) */
	double size_cut_mm;	/* DEM: the lower size cut */
	double porosity;	/* DEM: of the packing (the sphere skeleton, the whole mould) */
	/* DEM: the packing's figures (docs/twin-dem.md: the packing): the skeleton's porosity
	 * in the layer's interior (a band wall_band_mm from every wall and the top left out),
	 * the layer's with the fines phase (finer than fines_mm, mass fraction fines_fraction)
	 * in the interior and the whole mould, the coordination (closed contacts per particle,
	 * pairs and walls; mechanical: without the rattlers, particles with fewer than two) */
	double porosity_interior, porosity_layer, porosity_layer_whole;
	double fines_mm, fines_fraction, wall_band_mm;
	double coordination, coordination_mech;
	int rattlers;
	int zones;		/* asphalt zones of the composite beam */
	double zone_mm;
	double composite_xy_mm;	/* the composite's zones in plan (gravel none: zone_mm) */
	int bonds;		/* interlayer bonds */
	int gravel_bonds;	/* DEM: the gravel's contact bonds (dem.bond_*) made with the layer */
	int gravel_bonds_broken; /* DEM: ... of them broken since the last reset */
	char effects[256];	/* enabled effects, "alpha_T,film" */
	char calibrate[256];	/* effects.calibrate: those the diagnosis fits to a session */
	char packing[TC_PATH_LEN]; /* DEM: the cache file used */
	double worst_ratio;	/* DEM, mc: the largest unbalanced-force ratio a step ended with */
	int unconverged;	/* mc: (sub)steps accepted above the tolerance at the finest sub-step;
				 * DEM: steps that ended at max_iterations above the tolerance */
	/* DEM: the coupled solve since the last reset (docs/twin-dem.md: the coupled solve and
	 * its convergence): its mechanics steps (step 0 the state at rest), the session time and
	 * number of the step with the worst ratio, the mean iterations (linear solves) of a step,
	 * twin.conf's dem_tolerance and dem_max_iterations */
	int mech_steps;
	double worst_t_s;
	int worst_step;
	double mean_iterations;
	double tolerance;
	int max_iterations;
	int halvings;		/* mc: (sub)steps halved for not converging */
	int max_halvings;	/* mc: twin.conf's mc_max_halvings (the finest sub-step 1/2^this) */
	double max_bond_MPa;	/* DEM: the largest stress an interlayer bond has carried */
};

void tc_twin_info(const struct tc_twin_model *tw, struct tc_twin_info *info);
const char *tc_gravel_name(enum tc_gravel_model g);
int tc_gravel_parse(const char *s, enum tc_gravel_model *g);

/* ---- outputs for ParaView ------------------------------------------------------------------- */

/* Writes the current state to DIR/PREFIX_NNNN.vtu (zones with displacement and strain) and,
 * for DEM gravel, DIR/PREFIX_particles_NNNN.vtp (particles with displacement vectors and
 * contact forces); frame numbers count from 0. */
int tc_twin_write_vtk(struct tc_twin_model *tw, const char *dir, int frame);
/* Writes DIR/twin.pvd listing the frames written, with their session times. */
int tc_twin_write_pvd(const char *dir, const double *t, int nframes, int with_particles);

/* ---- calibration and checks (twin_calib.c, twin_triaxial.c) --------------------------------- */

struct tc_calib_result {
	int nparam;
	char name[3][48];
	double value[3], lo[3], hi[3];
	double alpha_meas[6], alpha_model[6]; /* composite 1/5 and 3/5 at the three intervals */
	double R_meas[3], R_model[3];
	double R_thermal[3]; /* the part of R the gravel's thermal lag alone makes */
	int runs;
	double wall_s;
};

/* Fits the calibration parameters (twin.conf twin.calibration.params) to the SMA13 composite
 * rows of the rig's mixture reference, running the three programs. */
int tc_twin_calibrate(const struct tc_config *rig, const struct tc_twin_opts *o,
		      struct tc_calib_result *res, FILE *log);
/* Writes the calibrated values into twin.conf's calibrated block. */
int tc_twin_calibration_write(const char *twin_conf, const struct tc_calib_result *res);

/* Fits alpha_T's six parameters to the mixture's free-beam rows (RIG.md Table 3): the free
 * beam at a uniform temperature at the end of the final hold reads ε_th(T_f, d) at each gauge.
 * With o, the twin's own free beams (its enabled effects, relaxation among them) then run the
 * three programs, and the rows the closed form is fitted to are corrected by what the twin
 * reads against it, until the twin's free beams meet the lab's rows (fit->rounds). */
struct tc_alpha_fit {
	double closed_worst; /* the closed form's largest relative misfit to the rows it meets
			     * (the lab's, corrected after the first round) */
	double twin_worst;   /* the twin's free beams' (NaN without o) */
	double twin[3][2];   /* the twin's free α (10⁻⁶/°C) per interval, 1/5 and 3/5 */
	int rounds;	     /* fits made (1: the closed form's alone) */
};
int tc_twin_fit_alpha(const struct tc_config *rig, const struct tc_twin_opts *o, double p[6],
		      struct tc_alpha_fit *fit);

/* One test of the triaxial check: the monotonic curve (the unload-reload cycle left out) with
 * at most TC_TRIAX_POINTS points, and the figures read from it. */
#define TC_TRIAX_POINTS 400
struct tc_triaxial_test {
	double confining_kPa;
	double peak_deviator_kPa, peak_strain;
	double elastic_MPa;	/* least-squares slope of the elastic stage (q up to 30 % of peak) */
	double E50_MPa;		/* secant modulus at 50 % of the peak */
	double Eur_MPa;		/* unload-reload: the reload branch's secant over the cycle */
	double ur_strain, ur_amplitude; /* where the cycle starts, and its axial strain amplitude */
	double servo_max, servo_rms; /* side walls' |σ − σ3| / σ3 over the shear, each wall */
	double servo_mean_max, servo_mean_rms; /* the same of the four walls' mean */
	/* up to the smoothed curve's peak: a wall's largest error, the walls' mean's rms */
	double servo_peak_max, servo_peak_mean_rms;
	double inertial_max;	/* the largest inertial number ε̇ d √(ρ/p) over the shear */
	double max_strain;	/* axial strain reached */
	double porosity;
	double porosity_interior; /* the skeleton's one mean diameter in from every wall, as
				   * compacted (twin_dem_pack.c: tw_pack_dense, as the layer) */
	int particles;
	int bonds, bonds_intact; /* contact bonds formed before the shear, and intact after it */
	double wall_s;
	double consolidate_s, shear_s; /* the wall time of each (0: a kept consolidation) */
	double cpu_s;		/* the test's CPU time (its thread's; the kernel's own threads
				 * not counted) */
	int reused;		/* the consolidated sample was kept from an earlier run */
	int npoints;
	double strain[TC_TRIAX_POINTS], deviator_kPa[TC_TRIAX_POINTS];
	double volumetric[TC_TRIAX_POINTS]; /* volumetric strain, compression positive */
};

struct tc_triaxial_result {
	int n;
	struct tc_triaxial_test t[3];
	double E_mean_MPa;	/* the median of the three E50 */
	double elastic_median_MPa; /* the median of the three elastic-stage slopes */
	double friction_deg, cohesion_kPa; /* Mohr–Coulomb envelope through the peaks */
	double fit_rms_kPa;	/* the envelope's residual in σ1 */
	double lab_E_MPa, lab_friction_deg, lab_cohesion_kPa; /* the gravel's material file */
	int particles;
	double wall_s;
};

int tc_twin_triaxial(const struct tc_config *rig, const struct tc_twin_opts *o,
		     struct tc_triaxial_result *res, FILE *log);

/* `tcrig twin --calibrate-dem` (twin_dem_calib.c): the DEM's micro-parameters named in
 * twin.dem_calibration fitted to the gravel material's triaxial figures. */
#define TW_DEM_TARGETS 3 /* E_MPa (elastic-stage slope), friction_deg, cohesion_kPa */
#define TC_DEM_CALIB_MAX_EVALS 200
struct tc_dem_calib_eval {
	double value[4];
	double figure[TW_DEM_TARGETS];
	double wall_s, cpu_s; /* cpu_s: the three tests' CPU time */
	int reused; /* the consolidated samples were kept from an earlier evaluation */
};
struct tc_dem_calib_result {
	int nparam, ntarget;
	char name[3][48];
	double value[3], start[3], lo[3], hi[3];
	int target[TW_DEM_TARGETS]; /* which figure each target is */
	char target_name[TW_DEM_TARGETS][24];
	double target_value[TW_DEM_TARGETS], tolerance[TW_DEM_TARGETS]; /* absolute */
	double lab[TW_DEM_TARGETS];    /* the material file's three figures */
	double figure[TW_DEM_TARGETS]; /* at the fitted values */
	int met;
	char missed[512]; /* the targets not met, with the figures */
	char fixed[320];  /* the DEM's micro-parameters the fit leaves as they are */
	const char *stopped;
	struct tc_triaxial_result triax; /* the test at the fitted values */
	int nevals;
	struct tc_dem_calib_eval eval[TC_DEM_CALIB_MAX_EVALS];
	int evaluations; /* triaxial runs, the last one at the fitted values */
	char material[64];
	double wall_s;
};
int tc_twin_calibrate_dem(const struct tc_config *rig, const struct tc_twin_opts *o,
			  struct tc_dem_calib_result *res, FILE *log);
/* What target k is, and its unit. */
const char *tc_dem_target_what(int k, const char **unit);
/* Before the fit: twin.conf has the dem calibrated block's markers, a block with values in it
 * only with force, and may be written. */
int tc_twin_dem_calibration_check(const char *twin_conf, int force);
/* Writes the fitted values into twin.conf's dem calibrated block: a block that holds values
 * already only with force. */
int tc_twin_dem_calibration_write(const char *twin_conf, const struct tc_dem_calib_result *res,
				  int force);

/* The Mohr–Coulomb envelope of n peaks (σ3, q = σ1 − σ3 in Pa): the least-squares line
 * σ1 = N σ3 + b (gsl_fit_linear), whose points are the Mohr circles tangent to τ = c + σ tan φ:
 * sin φ = (N − 1)/(N + 1), c = b / (2 √N). rms: the line's residual in σ1 (Pa). 0, -EINVAL for
 * fewer than two peaks or a single σ3, -EDOM for N ≤ 0 (no envelope). */
int tc_mohr_coulomb_fit(const double *s3, const double *q, int n, double *phi_deg, double *c_Pa,
			double *rms_Pa);

/* The interlayer's patch test (tcrig twin --interlayer-patch, twin_interlayer.c): for a
 * particle of the cut size and one twice as large, the resolved layer of bonded spheres and
 * the DEM composite's coarse-grained bond at TC_IL_GAPS gaps over the coat's reach, and their
 * mean. Figures (TC_IL_*): [0] resolved, [1] coarse-grained; N/m, N, N·m/rad. */
#define TC_IL_GAPS 8
enum { TC_IL_KT, TC_IL_KC, TC_IL_KS, TC_IL_FT, TC_IL_FS, TC_IL_KR_TOP, TC_IL_KR_C, TC_IL_NFIG };
struct tc_il_row {
	double R_mm, gap_mm, cover;
	int spheres, bonds;
	double v[TC_IL_NFIG][2];
};
struct tc_il_table {
	double thickness_mm, wall_s;
	struct tc_il_row row[2][TC_IL_GAPS], mean[2];
};
int tc_twin_interlayer_patch(const struct tc_config *rig, const struct tc_twin_opts *o,
			     struct tc_il_table *t);

#endif
