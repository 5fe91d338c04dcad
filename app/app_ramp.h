/*
 * app_ramp.h - the ramp controller: what set point the chamber gets at each tick of a run, and
 * the safety rules every set point passes, in one place.
 *
 *  - The program's set point is streamed every rig.chamber.period_s, so the chamber follows the
 *    ramp as a line, not a staircase.
 *  - Safety (tc_safety_*): no set point outside [min_C, max_C] and none changing faster than
 *    max_rate_C_per_h from the last one the controller confirmed, whatever the program, the
 *    configuration or a reply says; a reading that is not a plausible air temperature, or a
 *    readback that is not the set point written, is rejected and logged, never acted upon.
 *  - Tracking: while the air lags the program by more than rig.chamber.ramp_hold_band_C the
 *    ramp is held (program time stands still), and it resumes once the air is back within half
 *    the band; an `alarm` event on channel "chamber" says so each time.
 *  - A lost controller (no answer, a bad reply, a readback that disagrees): an alarm, the ramp
 *    held, the chamber left at its last valid set point, retries with a back-off doubling from
 *    period_s to rig.chamber.retry_max_s; when it answers again the ramp resumes from there, so
 *    there is no set point jump. Recording goes on meanwhile, the outage visible as NaN air in
 *    /chamber, and the run's end records how long the test ran without its controller.
 *  - At the program's end the final set point stays with the controller (the chamber holds the
 *    final temperature); an abort leaves it at the set point it had.
 */
#ifndef TC_APP_RAMP_H
#define TC_APP_RAMP_H

#include "../core/core.h"
#include "../core/core_program.h"
#include "../config/config.h"
#include "../drivers/drivers.h"

/* ---- safety ------------------------------------------------------------------------------- */

/* Why a set point was changed on its way to the chamber (bits). */
enum { TC_SAFE_LIMIT = 1u << 0, TC_SAFE_RATE = 1u << 1, TC_SAFE_NAN = 1u << 2 };

/* How far outside the set point limits an air reading may still be believed, °C. A chamber can
 * be warmer than max_C (a door opened, a failing compressor) and that must be seen; a reading of
 * 3000 °C or -999 °C (a sensor break code) is not an air temperature. */
#define TC_SAFE_AIR_MARGIN_C 30.0

struct tc_safety {
	double min_C, max_C;
	double max_rate_C_per_s;
	double last_C, last_t; /* the last set point the controller confirmed (NaN before) */
};

void tc_safety_init(struct tc_safety *s, double min_C, double max_C, double max_rate_C_per_h);
/* The set point that may be written at t when want_C is wanted; *why gets TC_SAFE_* bits. */
double tc_safety_clamp(const struct tc_safety *s, double t, double want_C, unsigned *why);
/* The controller confirmed set point sp_C at t: rate limits count from here. */
void tc_safety_confirm(struct tc_safety *s, double t, double sp_C);
/* 1 if air_C can be an air temperature of this chamber. */
int tc_safety_air_plausible(const struct tc_safety *s, double air_C);
/* Refuses a program that the limits would not let run as written (0 or -EINVAL, message). */
int tc_safety_check_program(const struct tc_safety *s, const struct tc_program_cfg *p,
			    const char *where);

/* ---- the ramp controller ------------------------------------------------------------------ */

struct tc_ramp_hooks {
	void *ctx;
	void (*event)(void *ctx, const struct tc_event *ev);
	void (*hold)(void *ctx, int hold); /* hold (1) or release (0) the program's ramp */
	/* Session time now, after a tick's transactions (NULL: the tick's time). A controller that
	 * answers again after timeouts of its own is back when the answer came. */
	double (*now)(void *ctx);
};

struct tc_ramp_cfg {
	double period_s;
	double hold_band_C;	/* rig.chamber.ramp_hold_band_C */
	double retry_max_s;	/* rig.chamber.retry_max_s */
	double air_check_C;	/* controller air vs the rig's T-air channel; 0: no check */
};

/* What one tick did, for /chamber. */
struct tc_ramp_tick {
	double t;
	double setpoint_C; /* the set point the chamber has been given (written now, or held) */
	double readback_C; /* the controller's own readback (NaN: none or rejected) */
	double air_C;	   /* NaN: no valid reading this tick */
	double output;
	int wrote;	   /* a set point was written and confirmed this tick */
};

struct tc_ramp_stats {
	uint64_t writes, rejected, mismatches, limited, outages, holds;
	double lost_s, held_s;
};

struct tc_ramp {
	struct tc_safety safety;
	struct tc_ramp_cfg c;
	struct tc_ramp_hooks h;
	struct tc_chamber *ch;
	double ramp_sign;	 /* +1 for a cooling program: lag = (air - set point) x sign */
	int held_track, held_link, hold_out;
	int link_ok;
	int lost_reminders;	 /* hours of outage reported so far */
	double lost_since, next_try_t, backoff_s, held_since;
	unsigned limit_reported;
	int air_disagree;
	double tair;		 /* the rig's own T-air, NaN when none */
	struct tc_ramp_stats st;
	double last_air;	 /* last valid air reading */
};

/* Reads the ramp's settings (rig.chamber: ramp_hold_band_C, retry_max_s, air_check_C). */
int tc_ramp_cfg_load(struct tc_ramp_cfg *c, const struct tc_config *cfg);
/* Sets the ramp up for a chamber and a program; checks the program against the limits. The
 * first set point is rate-limited from start_C (the set point the chamber has when the test
 * starts). */
int tc_ramp_init(struct tc_ramp *rp, const struct tc_config *cfg, const struct tc_ramp_cfg *c,
		 struct tc_chamber *ch, const struct tc_ramp_hooks *h, double start_C);
/* One tick at session time t: program_sp_C is the program's set point now, phase its phase. */
int tc_ramp_step(struct tc_ramp *rp, double t, double program_sp_C, enum tc_phase phase,
		 struct tc_ramp_tick *out);
/* The rig's own air temperature channel (for the cross-check). */
void tc_ramp_note_tair(struct tc_ramp *rp, double tair_C);
/* Records the end: what the chamber is left holding, and how the controller did. */
void tc_ramp_finish(struct tc_ramp *rp, double t);

#endif
