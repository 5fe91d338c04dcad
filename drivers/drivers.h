/*
 * drivers.h - everything that talks to hardware or stands in for it, behind small tables of
 * operations (as libsigrok's drivers are): gauge sources (sim, slcan, socketcan, and the
 * replay readers), chamber controllers (chamber_sim, chamber_modbus), and the truth models that
 * the simulated gauges sample. This is drivers/'s public header.
 *
 * A source is opened from the configuration, then started on the event loop, where it registers
 * its own timers (a simulator, a log replayed at its recorded pace) or file descriptors (a tty,
 * a CAN socket). From there on it delivers scans, raw frames and events to its sink as they come.
 */
#ifndef TC_DRIVERS_H
#define TC_DRIVERS_H

#include "../core/core.h"
#include "../config/config.h"

struct tc_chamber_reading;

/* Where a source's output goes. Any member may be NULL. */
struct tc_sink {
	void *user;
	void (*scan)(void *user, const struct tc_scan *s);
	void (*event)(void *user, const struct tc_event *ev);
	void (*frame)(void *user, const struct tc_frame *f);
	/* The source has delivered its last scan (the end of a log, a closed bus). */
	void (*end)(void *user);
	/* A chamber row of a recording (a replayed session carries its chamber as it was, and no
	 * chamber is driven): the set point written then and the controller's reply (rd->t its
	 * time, rd->setpoint_C the controller's readback). */
	void (*chamber)(void *user, double setpoint_C, const struct tc_chamber_reading *rd);
};

/* What simulated specimens feel: the chamber's true air temperature at session time t. */
struct tc_plant {
	double (*air_C)(void *ctx, double t);
	void *ctx;
};

/* Counters every source keeps; a run prints them at the end and a replay checks them. */
struct tc_source_stats {
	uint64_t scans;	       /* scans delivered */
	uint64_t frames;       /* bus frames received */
	uint64_t bad_frames;   /* frames or lines that did not decode */
	uint64_t unknown_ids;  /* frames for other nodes or unknown ids */
	uint64_t lost_frames;  /* frames known lost (counter gaps, kernel drops) */
	uint64_t missing;      /* channel values delivered as missing */
	uint64_t resets;       /* bridge resets seen */
};

struct tc_source;

struct tc_source_ops {
	const char *name; /* as in rig.source */
	const char *description;
	int (*open)(struct tc_source *src, const struct tc_config *cfg);
	int (*start)(struct tc_source *src, struct tc_loop *loop);
	void (*close)(struct tc_source *src);
	/* Optional: as the run ends, hands on what the source holds dated after its last scan
	 * (a replayed session's chamber rows and events recorded after it). */
	void (*drain)(struct tc_source *src);
};

struct tc_source {
	const struct tc_source_ops *ops;
	void *priv;
	struct tc_sink sink;
	struct tc_plant plant; /* for simulated sources */
	struct tc_clock *clock;
	const char *arg;       /* what to read, if not in the config: a log file, a tty */
	struct tc_source_stats stats;
};

/* Looks up a source by name; NULL (with a message) if there is none. */
const struct tc_source_ops *tc_source_find(const char *name);
/* Opens src with the ops of that name; sink, plant and clock must be set by the caller. */
int tc_source_open(struct tc_source *src, const char *name, const struct tc_config *cfg);
void tc_source_close(struct tc_source *src);

/* ---- chambers ----------------------------------------------------------------------------- */

struct tc_chamber_reading {
	double t;
	double setpoint_C; /* the controller's own readback of its setpoint (NaN if it has none) */
	double air_C;	   /* process value: the chamber's air temperature */
	double output;	   /* controller output, % (-100 full cooling .. +100 full heating) */
};

struct tc_chamber;

struct tc_chamber_ops {
	const char *name; /* as in rig.chamber.driver */
	int (*open)(struct tc_chamber *ch, const struct tc_config *cfg);
	int (*write_setpoint)(struct tc_chamber *ch, double t, double setpoint_C);
	int (*read)(struct tc_chamber *ch, double t, struct tc_chamber_reading *r);
	/* Simulated chambers only: the true air temperature at t (NULL for real controllers). */
	double (*true_air_C)(struct tc_chamber *ch, double t);
	void (*close)(struct tc_chamber *ch);
};

struct tc_chamber {
	const struct tc_chamber_ops *ops;
	void *priv;
};

const struct tc_chamber_ops *tc_chamber_find(const char *name);
int tc_chamber_open(struct tc_chamber *ch, const char *name, const struct tc_config *cfg);
void tc_chamber_close(struct tc_chamber *ch);

/* ---- truth models (what the simulated DM-YB1820 measures) --------------------------------- */

/* The convergence of a truth model that iterates to equilibrium (the DEM twin's coupled
 * solve, docs/twin-dem.md): its steps, those that ended above the tolerance, the worst
 * unbalanced-force ratio of a step with its session time and number, the mean iterations. */
struct tc_truth_solve {
	int have; /* 0: the model has no such solve */
	long steps, unconverged, worst_step;
	double worst_ratio, worst_t_s, mean_iterations, tolerance;
	int max_iterations;
	/* the DEM packing it solves on (docs/twin-dem.md: the packing): the layer's porosity in
	 * its interior with the fines phase, the sphere skeleton's, the coordination and the
	 * mechanical coordination */
	double porosity_interior, skeleton_porosity_interior, coordination, coordination_mech;
	int gravel_bonds, gravel_bonds_broken; /* the gravel's contact bonds: made, broken */
};

struct tc_truth_ops {
	const char *name;
	int (*create)(void **st, const struct tc_config *cfg);
	/* Advances the specimens to session time t; the air was air_C over the step. */
	int (*advance)(void *st, double t, double air_C);
	/* The true value of every configured channel at the last advance, in cfg->ch order:
	 * strain in µε from the start of the test (before the gauge's zero), temperatures in °C. */
	void (*values)(void *st, double *v);
	void (*destroy)(void *st);
	/* Optional: how far the model's own solve got to equilibrium since its start. */
	void (*solve)(void *st, struct tc_truth_solve *s);
};

/* The truth model named by rig.sim.truth ("simple", or a twin-style config file). */
const struct tc_truth_ops *tc_truth_find(const char *name);
/* Whether a rig.sim.truth value names a twin-style configuration file (a path, or *.conf). */
int tc_truth_is_twin_file(const char *name);

#endif
