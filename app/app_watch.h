/*
 * app_watch.h - watching a test, live and afterwards: the twin alongside (a thread that predicts
 * every channel from the measured air temperature and writes /twin at the scan times), the
 * deviation flags and sensor-fault detectors, the web monitor (libmicrohttpd) and the HTML report.
 *
 * All of it attaches to a run (app.h) through one call, tc_watch_attach(), so `tcrig run` and a
 * replay (which is the same run API) get the same twin, flags and monitor. Configuration groups
 * (config/rig.conf): rig.twin, rig.flags, rig.monitor; each is validated here.
 */
#ifndef TC_APP_WATCH_H
#define TC_APP_WATCH_H

#include "app.h"
#include "../drivers/drivers.h"

#include <pthread.h>

/* ---- deviation flags and sensor faults (app_flags.c) ------------------------------------- */

/*
 * rig.flags. A model-deviation flag opens on a strain channel when its residual (measured -
 * predicted, averaged over smooth_s) stays beyond the band max(band_sigma x σ, band_min_ue) for
 * min_duration_s; it closes when the residual has stayed inside close_fraction x band for
 * close_s. σ is the channel's noise, estimated from the residual's scan-to-scan differences
 * (robustly, over noise_window_s) unless sigma_ue is set. Sensor faults are found on the
 * measured values alone: a strain reading that does not change at all for flat_s (flat line), a
 * channel that reports "gauge open" or "over range" for open_s, and a channel missing for
 * dropout_s or longer (a dropout burst). While a channel has a sensor fault it raises no
 * deviation flag, so a broken gauge is not read as missing physics.
 */
struct tc_flags_cfg {
	int enabled;
	double band_sigma, band_min_ue, min_duration_s;
	double close_fraction, close_s, smooth_s;
	double sigma_ue; /* NaN: estimated */
	double noise_window_s;
	double flat_s, flat_tol_ue, open_s, dropout_s;
};

void tc_flags_cfg_default(struct tc_flags_cfg *fc);
/* Reads rig.flags (absent: the defaults), with file:line messages for bad values. */
int tc_flags_cfg_load(struct tc_flags_cfg *fc, const struct tc_config *cfg);

enum tc_flag_state { TC_FLAG_IDLE, TC_FLAG_PENDING, TC_FLAG_OPEN, TC_FLAG_CLOSING };

/* Sensor faults, as bits per channel. */
enum tc_fault_bit { TC_FAULT_FLAT = 1u << 0, TC_FAULT_OPEN = 1u << 1, TC_FAULT_DROPOUT = 1u << 2 };

#define TC_FLAGS_SMOOTH_MAX 256
#define TC_FLAGS_NOISE_MAX 1024

struct tc_flag_chan {
	int ch; /* index in cfg->ch */
	enum tc_flag_state state;
	double t_beyond;       /* first time beyond the band (the flag's start) */
	double t_inside;       /* first time back inside the closing band */
	double peak, peak_t;   /* signed residual of largest magnitude since t_beyond */
	double T_start, T_last; /* partner temperature at the start, and now */
	enum tc_phase phase_start;
	double band, sigma;    /* current band and noise estimate, µε */
	/* running mean of the residual over smooth_s */
	double sm_t[TC_FLAGS_SMOOTH_MAX], sm_r[TC_FLAGS_SMOOTH_MAX], sm_sum;
	int sm_head, sm_len;
	double r_smooth;       /* last smoothed residual (NaN before one) */
	/* |Δ residual| over the noise window, for σ */
	double nz[TC_FLAGS_NOISE_MAX];
	int nz_head, nz_len, nz_since;
	double last_r, last_t;
	int nflags;	       /* flags raised so far */
};

struct tc_fault_chan {
	unsigned active;       /* TC_FAULT_* bits */
	double open_since;     /* NaN when not open */
	double miss_since;     /* NaN when not missing */
	uint64_t nmiss;	       /* scans missing in the current run of them */
	double flat_v, flat_since;
	uint64_t nflat;
	int strain;
};

/* One open (or opening) flag, for display. */
struct tc_flag_info {
	char channel[TC_EV_CHANNEL_LEN];
	enum tc_flag_state state;
	double start_s, peak_ue, peak_t, band_ue;
};

typedef void (*tc_flags_emit_fn)(void *ctx, const struct tc_event *ev);

struct tc_flags {
	struct tc_flags_cfg cfg;
	const struct tc_config *rig;
	int ns;
	struct tc_flag_chan fl[TC_MAX_CH]; /* per strain channel */
	struct tc_fault_chan fa[TC_MAX_CH]; /* per channel */
	double t;			    /* last scan time */
	enum tc_phase phase;		    /* the program's phase at it */
	double period;			    /* scan period, s */
	tc_flags_emit_fn emit;
	void *ctx;
	uint64_t deviations, faults;
};

int tc_flags_init(struct tc_flags *f, const struct tc_flags_cfg *fc, const struct tc_config *rig,
		  tc_flags_emit_fn emit, void *ctx);
/* One recorded scan (zeroed) with the twin's prediction for each strain channel (in strain
 * channel order; NaN where there is none) and the program's phase at the scan. */
void tc_flags_scan(struct tc_flags *f, const struct tc_scan *s, const double *pred_strain,
		   enum tc_phase phase);
/* The twin's input became degraded at t0 (its good air was last read then): a flag that began
 * with it is dropped, an earlier one ends there; until the input is good again the caller
 * passes no prediction to tc_flags_scan, so no flag comes from a degraded prediction. */
void tc_flags_twin_degraded(struct tc_flags *f, double t0, const struct tc_scan *s,
			    enum tc_phase phase);
/* The end of the run: flags still open are closed (and said so), ongoing faults reported. */
void tc_flags_finish(struct tc_flags *f);
/* Flags open or closing now; returns how many were written (at most max). */
int tc_flags_open(const struct tc_flags *f, struct tc_flag_info *out, int max);

/* ---- the twin's air input (app_air.c) ------------------------------------------------------ */

/*
 * The twin alongside is driven by one air temperature, taken from a chain of sources, best
 * first: the configured one (rig.twin.air), then the other measured air, then the set point the
 * chamber was given (the program's when there is no chamber). "auto" and "chamber": chamber ->
 * the chamber-air channel (T-air) -> set point; a channel name: that channel -> chamber -> set
 * point; a run without a chamber reading before its first scan takes the chamber-air channel
 * first. A source fails when it has had no valid reading for its stale time (rig.twin.air_stale_s,
 * at least 2.5 of its periods): the chamber's air missing (a lost controller, a rejected reply),
 * a channel open, over range, missing or outside the chamber's plausible air. The twin then takes
 * the next healthy source, and goes back to a better one once that has read validly for its stale
 * time again; each change is an `alarm` event naming the source and why. A prediction made while
 * the twin is not on its first source is degraded (TC_AIR_*): recorded so in /twin/input, shown
 * by the monitor, and it raises no deviation flag.
 *
 * Everything is decided in scan time: a chamber reading waits in a queue until the scans have
 * reached its time (a live run's chamber tick that waited for a silent controller comes before
 * the scans of that wait), so the choice depends on the readings in time order only, the same
 * in a run and in its replay.
 */
struct tc_twin_cfg;

enum tc_air_kind { TC_AIR_SRC_CHAMBER, TC_AIR_SRC_CHANNEL, TC_AIR_SRC_SETPOINT };

/* How a prediction's air was had (/twin/input): 0 its first source; else degraded. */
enum tc_air_quality { TC_AIR_OK = 0, TC_AIR_FALLBACK = 1, TC_AIR_SETPOINT = 2 };

#define TC_AIR_MAX_SRC 3
#define TC_AIR_QUEUE 64 /* chamber readings waiting for the scans to reach them */

struct tc_air_source {
	enum tc_air_kind kind;
	int ch;			/* the channel (TC_AIR_SRC_CHANNEL), else -1 */
	char name[TC_NAME_LEN]; /* "chamber", a channel's name, "set point" */
	double stale_s;
	double last_valid_t; /* time of its last valid reading (NaN: none yet) */
	double valid_since;  /* start of its current run of valid readings (NaN: none) */
	double value;	     /* its last valid reading, °C */
	char why[80];	     /* why its last reading was not valid */
	int seen;	     /* a reading, valid or not, has come */
};

struct tc_air_input {
	struct tc_air_source src[TC_AIR_MAX_SRC];
	int n;		       /* sources in the chain, best first */
	int active;	       /* the one the twin uses now */
	int ready;	       /* the chain is set up */
	double min_C, max_C;   /* a plausible air temperature */
	double t0;	       /* the first choice's time */
	double degraded_since; /* NaN when on the first source */
	double lost_t;	       /* when the first source last read validly before it failed */
	double degraded_s;     /* time off the first source, in spells that ended */
	int spells;	       /* times it left the first source */
	char chamber_why[48];  /* the chamber's last alarm, for the reason of a lost air */
	double qt[TC_AIR_QUEUE], qv[TC_AIR_QUEUE]; /* chamber readings not yet reached */
	char qwhy[TC_AIR_QUEUE][48];		   /* and the alarm standing at each */
	int qhead, qlen;
	tc_flags_emit_fn emit;
	void *ctx;
};

/* Sets the chain up; chamber_first: the chamber heads it (auto: a chamber reading came before
 * the first scan). */
void tc_air_init(struct tc_air_input *a, const struct tc_config *cfg, const struct tc_twin_cfg *tc,
		 int chamber_first, tc_flags_emit_fn emit, void *ctx);
/* Raises every measured source's stale time to at least min_s (a live run at a high --speed:
 * one second of wall time, app_watch.c). */
void tc_air_set_min_stale(struct tc_air_input *a, double min_s);
/* A chamber reading at t (air NaN: none valid this tick), queued until the scans reach t. */
void tc_air_queue_chamber(struct tc_air_input *a, double t, double air_C);
/* Takes the next queued chamber reading at or before upto (1), and notes it; 0 if none. A full
 * queue gives its oldest whatever upto. */
int tc_air_next_chamber(struct tc_air_input *a, double upto, double *t, double *air_C);
/* Notes a chamber reading at t now, why it is missing if it is (tc_air_next_chamber does, in
 * time order). */
void tc_air_note_chamber(struct tc_air_input *a, double t, double air_C, const char *why);
/* A chamber alarm (its text says why the air may be missing). */
void tc_air_note_chamber_alarm(struct tc_air_input *a, const char *text);
/* A scan: the channel sources' readings. */
void tc_air_note_scan(struct tc_air_input *a, const struct tc_scan *s);
/* Chooses the source at t (events on a change); returns it. */
const struct tc_air_source *tc_air_select(struct tc_air_input *a, double t);
/* The quality of a prediction made now. */
enum tc_air_quality tc_air_quality(const struct tc_air_input *a);
/* Time spent off the first source up to t, s. */
double tc_air_degraded_s(const struct tc_air_input *a, double t);
/* The name of the source the twin uses now ("" before the chain is set up). */
const char *tc_air_active_name(const struct tc_air_input *a);

/* ---- the twin alongside (app_twin.c) ------------------------------------------------------ */

/*
 * rig.twin. `model` names a predictor with the truth-model interface (drivers.h): "simple" (the
 * 1-D model the simulated gauges sample), "twin" (the FDM-DEM twin), or "none". `air` says which
 * measured air temperature drives it: "auto" (the chamber's readings, or, in a run without a
 * chamber, the scans' chamber-air channel), "chamber", or a channel name. The twin predicts up to
 * horizon_s ahead of the last air reading (holding it), so predictions are ready before the scans
 * they belong to; it reports (an `alarm` event) when a scan waits longer than max_lag_s of
 * session time for its prediction. queue is the size of the air-reading queue. air_stale_s:
 * an air source with no valid reading for this long (at least 2.5 of its reading periods) has
 * failed, and one that failed is trusted again after reading validly for as long (app_air.c).
 */
struct tc_twin_cfg {
	char model[TC_NAME_LEN];
	char air[TC_NAME_LEN];
	double horizon_s, max_lag_s, air_stale_s;
	int queue;
};

int tc_twin_cfg_load(struct tc_twin_cfg *tc, const struct tc_config *cfg);

struct tc_twin;

/* One row of predictions on the twin's time grid: every channel, cfg->ch order, strain from the
 * start of the test. */
struct tc_twin_row {
	double t;
	double v[TC_MAX_CH];
};

/* Where the twin stands, for the monitor and the end-of-run line. */
struct tc_twin_stats {
	uint64_t rows;		/* predictions made */
	double twin_t;		/* session time the twin has predicted to */
	double lead_min_s, lead_sum_s; /* twin_t - scan time, at each scan's arrival */
	uint64_t lead_n, late;	/* scans seen; scans whose prediction was not ready */
	double max_lag_s;	/* longest wait of a scan for its prediction, session s */
	double compute_s;	/* wall time spent in the model */
	uint64_t dropped_air;	/* air readings the full queue could not take (reported) */
	struct tc_truth_solve solve; /* the model's solve, as of its last row */
};

/* period: the prediction grid (the scan period). block: the caller may wait for the twin
 * (a --speed max run: nothing is real time), else it never waits. */
int tc_twin_start(struct tc_twin **tw, const struct tc_twin_cfg *tc, const struct tc_config *cfg,
		  double period, int block);
/* An air reading at session time t. Returns 1 if the queue was full and it was not taken. */
int tc_twin_push_air(struct tc_twin *tw, double t, double air_C);
/* The measurements have reached session time t (lets the twin predict at least that far). */
void tc_twin_reach(struct tc_twin *tw, double t);
/* Interpolates the prediction at t into v (all channels). Returns 0, or -EAGAIN if the twin has
 * not got that far yet. With wait set (and a blocking twin) waits for it. */
int tc_twin_predict(struct tc_twin *tw, double t, double *v, int wait);
/* Tells the twin that no scan after t will come: it predicts up to t, and tc_twin_predict with
 * wait set waits for it from now on (a blocking twin's behaviour), row by row. */
void tc_twin_finish(struct tc_twin *tw, double t);
void tc_twin_get_stats(struct tc_twin *tw, struct tc_twin_stats *st);
void tc_twin_note_lead(struct tc_twin *tw, double scan_t);
/* Counts a scan that had to wait lag_s for its prediction. */
void tc_twin_count_late(struct tc_twin *tw, double lag_s);
void tc_twin_stop(struct tc_twin *tw);

/* ---- the web monitor (app_monitor.c) ------------------------------------------------------ */

/*
 * rig.monitor. listen is HOST:PORT (default 127.0.0.1:8080; port 0 picks a free one). The monitor
 * is read-only unless control is true; then operator actions need `token` (at least 16
 * characters; if empty, a random one is made and printed at start) in an Authorization: Bearer
 * header. linger_s keeps serving that long after the test ends. max_connections and
 * per_ip_connections bound the connections in all and from one address, idle_timeout_s how long
 * one may sit without a request while others wait: past a bound the oldest idle connection is
 * closed to make room (app_conns.h), so idle sockets never lock the operator out.
 */
struct tc_monitor_cfg {
	char listen[128];
	int control;
	char token[128];
	double linger_s;
	int max_connections, per_ip_connections;
	double idle_timeout_s;
	double history_points;
};

int tc_monitor_cfg_load(struct tc_monitor_cfg *mc, const struct tc_config *cfg);

struct tc_monitor;

/* Column layout of a monitor row (one per recorded scan). */
struct tc_monitor_layout {
	int nch, ns, nt;
	int sidx[TC_MAX_CH], tidx[TC_MAX_CH];
	char name[TC_MAX_CH][TC_NAME_LEN];
	char kind[TC_MAX_CH][16];
	char specimen[TC_MAX_CH][16];
	char partner[TC_MAX_CH][TC_NAME_LEN];
};

/* Row: t, setpoint, air, then measured strain (ns), twin strain (ns), measured temperatures
 * (nt), twin temperatures (nt), α measured (ns), α twin (ns), R measured, R twin, the phase
 * (enum tc_phase) and the program time left, s. */
#define TC_MON_COLS(ns, nt) (3 + 4 * (ns) + 2 * (nt) + 4)
int tc_monitor_cols(const struct tc_monitor_layout *lay);

struct tc_monitor_status {
	char phase[24];
	double t_s, setpoint_C, air_C, remaining_s, R, R_twin, twin_lead_s;
	double alpha[TC_MAX_CH], alpha_twin[TC_MAX_CH]; /* per strain channel */
	char twin_input[TC_NAME_LEN]; /* the twin's air source now ("" without a twin) */
	int twin_degraded;	      /* enum tc_air_quality of its predictions now */
	int finished;
	uint64_t scans;
};

/* Operator actions arriving from the web; the loop drains them. */
struct tc_monitor_action {
	enum tc_control_action action;
	char text[TC_EV_TEXT_LEN];
	uint64_t id;
};

int tc_monitor_layout_from_config(struct tc_monitor_layout *lay, const struct tc_config *cfg);
int tc_monitor_layout_from_session(struct tc_monitor_layout *lay, const struct tc_session *s);
/* Starts serving (tc_monitor_announce says where). source is
 * shown on the page ("run" or the followed file's name). */
int tc_monitor_start(struct tc_monitor **mon, const struct tc_monitor_cfg *mc,
		     const struct tc_monitor_layout *lay, const char *source, int can_control);
/* Prints where it listens (and the token) on stderr: "tcrig: monitor at http://H:P/ ...". */
void tc_monitor_announce(const struct tc_monitor *mon);
/* The port it listens on (after a port-0 start). */
int tc_monitor_port(const struct tc_monitor *mon);
const char *tc_monitor_token(const struct tc_monitor *mon);
/* Appends a row (TC_MON_COLS values); twin columns may be NaN and filled later. */
int tc_monitor_push_row(struct tc_monitor *mon, const double *row, const struct tc_monitor_status *st);
/* Fills the twin columns of row k (a late prediction). */
void tc_monitor_fill_twin(struct tc_monitor *mon, uint64_t k, const double *row);
void tc_monitor_push_event(struct tc_monitor *mon, const struct tc_event *ev);
void tc_monitor_set_flags(struct tc_monitor *mon, const struct tc_flag_info *fl, int n);
void tc_monitor_set_status(struct tc_monitor *mon, const struct tc_monitor_status *st);
/* Takes the next operator action waiting, if any (1), else 0. */
int tc_monitor_take_action(struct tc_monitor *mon, struct tc_monitor_action *a);
/* Answers the web request that asked for action id (ok, or an error text). */
void tc_monitor_ack_action(struct tc_monitor *mon, uint64_t id, int ok, const char *msg);
/* JSON pieces shared by the monitor and the report (NaN is null; strings safe in <script>). */
void tc_json_num(FILE *f, double v, const char *fmt);
void tc_json_str(FILE *f, const char *s);
void tc_json_row(FILE *f, const double *row, int cols);
void tc_json_event(FILE *f, double t, const char *kind, const char *channel, double value,
		   const char *text);
void tc_json_layout(FILE *f, const struct tc_monitor_layout *lay);
/* Rows served so far (for tests and benchmarks). */
uint64_t tc_monitor_rows(struct tc_monitor *mon);
void tc_monitor_stop(struct tc_monitor *mon);

/* The monitor's own files (app_web.c): name -> contents; NULL if it has none of that name. */
struct tc_web_file {
	const char *name, *type;
	const char *data;
	size_t len;
};
const struct tc_web_file *tc_web_file(const char *name);
/* The file inlined into a self-contained page: <tag>contents</tag> (empty if it has none). */
void tc_web_inline(FILE *out, const char *tag, const char *name);
/* Loads Debian's dygraphs (libjs-dygraphs) into the table; call once before serving. */
int tc_web_load_dygraphs(void);

/* ---- attaching it all to a run (app_watch.c) ---------------------------------------------- */

struct tc_watch_opts {
	const char *monitor; /* HOST:PORT to serve the monitor on; NULL: no monitor */
	int no_twin;	     /* run without the twin alongside, whatever rig.twin.model says */
	int block;	     /* wait for the twin's predictions, whatever the clock (a replay: the
			      * numbers must not depend on its speed); a --speed max run always does */
	const char *source;  /* what the monitor shows as the source (NULL: "run") */
	int read_only;	     /* the monitor takes no operator action (a replay) */
};

struct tc_watch;

/* Attaches the twin alongside, the flags and (if asked) the monitor to a created run. */
int tc_watch_attach(struct tc_watch **w, struct tc_run *r, const struct tc_watch_opts *o);
/* After tc_run_execute: keeps the monitor up for rig.monitor.linger_s, prints the twin's line. */
void tc_watch_after(struct tc_watch *w);
void tc_watch_destroy(struct tc_watch *w);
struct tc_monitor *tc_watch_monitor(struct tc_watch *w);
void tc_watch_twin_stats(struct tc_watch *w, struct tc_twin_stats *st);

/* ---- the report (app_report.c) ------------------------------------------------------------ */

/*
 * A report is an ordered list of sections, each rendering its own HTML into the one file. The
 * standard sections (summary, the α table, the plots, the deviations, the events) come from
 * tc_report_add_standard(); other parts add theirs (issue 7's diagnosis) with
 * tc_report_add_section() before or after them. Every section gets the session and the report's
 * helpers (escaping, tables, plots from the session's data).
 */
struct tc_report;

typedef int (*tc_report_render_fn)(struct tc_report *rep, FILE *out, void *ctx);

int tc_report_create(struct tc_report **rep, const char *session_path);
const struct tc_session *tc_report_session(const struct tc_report *rep);
const struct tc_config *tc_report_config(const struct tc_report *rep); /* NULL if unreadable */
int tc_report_add_section(struct tc_report *rep, const char *id, const char *title,
			  tc_report_render_fn fn, void *ctx);
int tc_report_add_standard(struct tc_report *rep);
/* Writes the whole self-contained HTML file (scripts and data inlined). */
int tc_report_write(struct tc_report *rep, const char *out_path);
void tc_report_free(struct tc_report *rep);
/* Helpers for sections. */
void tc_report_escape(FILE *out, const char *text);
void tc_report_table_begin(FILE *out, const char *id, const char *const *headers, int n);
void tc_report_table_end(FILE *out);

/* The end-of-test α of each strain channel, from the measured or the twin's values of a
 * session, as in RIG.md Table 3 (ε and T averaged over the baseline before cooling and over
 * the last baseline seconds). */
struct tc_session_alpha {
	int ok;
	double alpha[TC_MAX_CH]; /* per strain channel */
	double alpha_free, alpha_comp, R;
	double T0, T1; /* the cooling interval, °C (from the program) */
};
int tc_session_alpha(const struct tc_session *s, const struct tc_config *cfg, int twin,
		     struct tc_session_alpha *out);

/* A session's monitor rows (the layout above), as `tcrig monitor` shows them; cfg (the session's
 * configuration, may be NULL) gives the program and the twin's α. *rows is malloc'd. */
int tc_session_rows(const struct tc_session *s, const struct tc_config *cfg,
		    struct tc_monitor_layout *lay, double **rows, size_t *n);

/* ---- commands ----------------------------------------------------------------------------- */

int tc_cmd_monitor(int argc, char **argv);
int tc_cmd_report(int argc, char **argv);

#endif
