/*
 * twin_triaxial.c - a check of the DEM gravel against the lab, as the study made it: a
 * simulated triaxial test of a sample of the shipped packing's material (the same gradation,
 * size cut, contact model and micro-parameters as twin.conf gives the layer) at the confining
 * stresses 27.6, 68.9 and 103.4 kPa. The sample is a cube of spheres made dense as the layer
 * is (twin_dem_pack.c, tw_pack_dense: frictionless radius expansion and compaction to the
 * compaction stress, then friction on) and brought to the confining stress; then the four
 * side walls are servoed to the confining stress (their largest and rms relative error over
 * the shear are reported) and the frictionless top platen moves down, slowly from rest
 * through the elastic stage, then faster, to 8 % axial strain at most (past 5 %, as soon
 * as the peak is passed). At 10⁻³ axial strain the
 * platen backs off 10⁻⁴ and comes back: the unload-reload cycle at the strain level the
 * composite puts on the gravel. Quasi-static: the inertial number I = ε̇ d √(ρ/p) (d the mean
 * diameter, ρ the particles' real density, p the mean stress) is recorded at every step and its
 * largest value over the shear reported.
 * Reported per test: the curve, the elastic-stage slope, E50, the peak deviator, the
 * unload-reload modulus; over the three: the Mohr–Coulomb envelope of the peaks.
 */
#include "twin_internal.h"
#include "twin_triaxial.h"

#include <gsl/gsl_fit.h>
#include <gsl/gsl_rng.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double wall_stress(const struct tw_dem *d, int k)
{
	int ax = k >> 1, a = (ax + 1) % 3, b = (ax + 2) % 3;
	double area = (d->hi[a] - d->lo[a]) * (d->hi[b] - d->lo[b]);

	return d->wall_force[k] / area;
}

/* Side walls (x, y) follow the confining stress: each moves by step × its relative stress
 * error (clamped to ±1) a step, and, given integ (one sum per wall), by step × SERVO_KI × the
 * sum of its errors so far. A proportional servo alone lags a wall that must keep moving (the
 * sample dilating) by its speed over step: at 2e-4 of the smallest radius the shear's σ3 stood
 * 3 % off (7 % at 2.5 times the rate), and a step five times larger, which held 0.6 % at
 * 103.4 kPa, made the walls oscillate at 27.6 kPa (the error is relative to σ3: the same step
 * is a larger gain at a lower σ3). The integral takes the lag away at the stable step. The
 * calibrated, bonded sample is stiffer: at 2e-4 at every σ3 its walls rang at 27.6 kPa (a wall
 * 49 % off σ3 before the peak, on the 13.2 mm cut), and 1e-4 everywhere let a regular packing's
 * sudden sliding leave σ3 3 % behind; the shear's step is therefore 2e-4 at 100 kPa and in
 * proportion to σ3 (shear_servo_step). Returns the largest relative error before the move. */
#define SERVO_KI   1e-3
#define SERVO_GAIN 2e-4	/* the shear's step, of the smallest radius, at SERVO_REF_PA ... */
#define SERVO_REF_PA 100e3 /* ... and in proportion to σ3: a step per stress error, not per
			    * relative error, so that the loop's gain does not grow as σ3 falls */
static double shear_servo_step(double rmin, double s3)
{
	return SERVO_GAIN * rmin * s3 / SERVO_REF_PA;
}

static double servo(struct tw_dem *d, double s3, double step, double *integ)
{
	double worst = 0;

	for (int k = 0; k < 4; k++) {
		double s = wall_stress(d, k), e = (s - s3) / s3, mv;

		e = e > 1 ? 1 : e < -1 ? -1 : e;
		mv = step * e;
		if (integ) {
			integ[k] += e;
			mv += step * SERVO_KI * integ[k];
		}
		if (k & 1)
			d->hi[k >> 1] += mv;
		else
			d->lo[k >> 1] -= mv;
		if (fabs(e) > worst)
			worst = fabs(e);
	}
	return worst;
}

#define MAX_SHEAR_STEPS 1000000
#define RECORD_EVERY	10
#define MAX_RECORDS	(MAX_SHEAR_STEPS / RECORD_EVERY)
/* The platen's speed is set by the inertial number it gives at σ3 (the lowest mean stress of
 * the shear, where I is largest): I_FAST on the fast stage, a quarter of that speed on the
 * slow one. A speed fixed per step instead gave I 9.0e-4 at 27.6 kPa and 4.8e-4 at 103.4 kPa
 * at a contact modulus of 300 MPa, and would give 1.5e-3 (not quasi-static) at 2.75 times that
 * modulus, the time step falling as 1/√E: a calibration moves the modulus. */
#define I_FAST		 8e-4
#define SLOW_FRACTION	 0.25
#define SLOW_UNTIL	 2e-3  /* the slow stage up to here, then a smooth change over as much */
#define START_STEPS	 400   /* the platen speeds up from rest over these steps */
#define END_STRAIN	 0.08  /* the shear stops here at the latest ... */
#define MIN_STRAIN	 0.05  /* ... and, past this, as soon as the peak is passed: */
#define PAST_PEAK_DROP	 0.05  /* the smoothed curve 5 % below its peak, */
#define PAST_PEAK_STRAIN 0.02  /* or no new peak over 2 % of strain */
#define UR_AT		 1e-3  /* the unload-reload cycle starts at this axial strain ... */
#define UR_AMP		 1e-4  /* ... and backs off this much */
#define UR_TURN		 100   /* steps over which the platen reverses, linearly */
#define UR_POINTS	 20000 /* room for the reload branch (UR_AMP / slow step + UR_TURN) */
#define ELASTIC_UPTO	 0.3   /* the elastic stage: the curve up to this fraction of the peak */

/* The platen's two speeds, axial strain a step. */
struct platen {
	double slow, fast;
};

/* The platen's axial strain a step on the monotonic path. Moved at the fast rate from the
 * start, the platen sends a stress wave through the sample: the deviator jumps by tens of kPa
 * within 10⁻⁴ of strain, an inertial transient that an E50 at the lowest confinement was read
 * from (568 MPa against ~100 at the others). Slow, and started from rest, the sample stays in
 * equilibrium over the range E50 is read in. */
static double platen_step(const struct platen *pl, int it, double strain)
{
	double v = pl->slow;

	if (strain > 2 * SLOW_UNTIL)
		v = pl->fast;
	else if (strain > SLOW_UNTIL) {
		double u = (strain - SLOW_UNTIL) / SLOW_UNTIL;

		v = pl->slow + (pl->fast - pl->slow) * u * u * (3 - 2 * u);
	}
	if (it < START_STEPS)
		v *= (double)(it + 1) / START_STEPS;
	return v;
}

/* The unload-reload cycle, a small state machine on the platen's step: 0 before, 1 reversing to
 * unload, 2 unloading, 3 reversing to reload, 4 reloading to the cycle's start, 5 done. */
struct ur_cycle {
	int phase, k;
	double e0, emin, qmin, last;
	double speed; /* the platen's slow speed, strain a step */
	/* the reload branch, every step, for its least-squares slope */
	int n;
	double e[UR_POINTS], q[UR_POINTS];
	double Eur;
};

/* The platen's strain a step while the cycle runs (positive: down), and the cycle's next phase. */
static double ur_step(struct ur_cycle *u, double strain)
{
	double v = u->speed;

	switch (u->phase) {
	case 1:
		v = u->speed * (1 - 2.0 * u->k / UR_TURN);
		if (++u->k >= UR_TURN)
			u->phase = 2;
		return v;
	case 2:
		if (strain <= u->e0 - UR_AMP) {
			u->phase = 3;
			u->k = 0;
		}
		return -u->speed;
	case 3:
		v = -u->speed * (1 - 2.0 * u->k / UR_TURN);
		if (++u->k >= UR_TURN)
			u->phase = 4;
		return v;
	default:
		return u->speed;
	}
}

/* Follows the cycle: its turning point and the reload branch (every step the strain rises
 * after the turn); back at the cycle's start strain, the reload branch's least-squares slope
 * is Eur. */
static void ur_track(struct ur_cycle *u, double strain, double q)
{
	if (u->phase < 1 || u->phase > 4)
		return;
	if (strain < u->emin) {
		u->emin = strain;
		u->qmin = q;
	}
	if (u->phase >= 3 && strain > u->last && u->n < UR_POINTS) {
		u->e[u->n] = strain;
		u->q[u->n] = q;
		u->n++;
	}
	u->last = strain;
	if (u->phase == 4 && strain >= u->e0) {
		double c0, c1, v00, v01, v11, ss;

		u->Eur = NAN;
		if (u->n >= 3 && gsl_fit_linear(u->e, 1, u->q, 1, (size_t)u->n, &c0, &c1, &v00,
						&v01, &v11, &ss) == 0)
			u->Eur = c1;
		u->phase = 5;
	}
}

/* The platen's strain at step it of the shear (the cycle started when strain reaches UR_AT). */
static double platen_next(struct ur_cycle *u, const struct platen *pl, int it, double strain)
{
	if (u->phase == 0 && strain >= UR_AT) {
		u->phase = 1;
		u->k = 0;
		u->e0 = u->emin = u->last = strain;
		u->n = 0;
	}
	return u->phase >= 1 && u->phase <= 4 ? ur_step(u, strain) : platen_step(pl, it, strain);
}

int tw_triaxial_platen_path(const struct tw_triaxial_params *p, double *de,
			    unsigned char *in_cycle, int max)
{
	struct ur_cycle *u = calloc(1, sizeof(*u));
	struct platen pl = {p->platen_slow, p->platen_fast};
	double strain = 0;
	int it;

	if (!u)
		return -ENOMEM;
	u->speed = pl.slow;
	for (it = 0; it < max && it < MAX_SHEAR_STEPS && !(strain > p->end_strain); it++) {
		de[it] = platen_next(u, &pl, it, strain);
		strain += de[it];
		ur_track(u, strain, 0);
		in_cycle[it] = u->phase >= 1 && u->phase <= 4;
	}
	free(u);
	return it;
}

/* The running mean over W records: the sampled deviator carries the packing's small jumps. */
enum { SMOOTH_W = 8 };

static double smoothed_peak(const double *q, const double *ea, int n, double *at)
{
	double sum = 0, best = 0;

	*at = NAN;
	for (int k = 0; k < n; k++) {
		sum += q[k] - (k >= SMOOTH_W ? q[k - SMOOTH_W] : 0);
		if (k >= SMOOTH_W - 1 && sum / SMOOTH_W > best) {
			best = sum / SMOOTH_W;
			*at = ea[k - SMOOTH_W / 2];
		}
	}
	return best;
}

/* The first record where the smoothed curve reaches frac of the peak (n if never). */
static int first_reaching(const double *q, int n, double level)
{
	double sum = 0;

	for (int k = 0; k < n; k++) {
		sum += q[k] - (k >= SMOOTH_W ? q[k - SMOOTH_W] : 0);
		if (k >= SMOOTH_W - 1 && sum / SMOOTH_W >= level)
			return k;
	}
	return n;
}

/* E50: the secant from the origin to the smoothed curve where it reaches half the peak. */
static double secant_at_half_peak(const double *q, const double *ea, int n, double qpeak)
{
	int k = first_reaching(q, n, qpeak / 2);
	double qs = 0, es = 0;

	if (k >= n)
		return NAN;
	for (int j = k - SMOOTH_W + 1; j <= k; j++) {
		qs += q[j];
		es += ea[j];
	}
	return qs / es;
}

/* The elastic stage's slope: the least-squares line through the curve from the start to where
 * it first reaches ELASTIC_UPTO of the peak. */
static double elastic_slope(const double *q, const double *ea, int n, double qpeak)
{
	int k = first_reaching(q, n, ELASTIC_UPTO * qpeak);
	double c0, c1, v00, v01, v11, ss;

	if (k < 3 || k >= n)
		return NAN;
	if (gsl_fit_linear(ea, 1, q, 1, (size_t)k + 1, &c0, &c1, &v00, &v01, &v11, &ss) != 0)
		return NAN;
	return c1;
}

static double box_volume(const struct tw_dem *d)
{
	return (d->hi[0] - d->lo[0]) * (d->hi[1] - d->lo[1]) * (d->hi[2] - d->lo[2]);
}

/* All six walls by servo to an isotropic σ3, until the sample is at rest there. */
static void servo_isotropic(struct tw_dem *d, double rmin, double s3)
{
	for (int it = 0; it < 20000; it++) {
		double e = servo(d, s3, 2e-4 * rmin, NULL), ezz;
		ezz = (wall_stress(d, 5) - s3) / s3;
		d->hi[2] += 2e-4 * rmin * (ezz > 1 ? 1 : ezz < -1 ? -1 : ezz);
		if (tw_dem_step(d) < 1e-4 && e < 0.01 && fabs(ezz) < 0.01 && it > 500)
			break;
	}
}

/* The shear's records, before they are read into figures; the running smoothed peak (the
 * mean of the last SMOOTH_W records, as smoothed_peak reads it) for the stop past the peak. */
struct shear_log {
	int n;
	double q[MAX_RECORDS], ea[MAX_RECORDS], ev[MAX_RECORDS];
	double servo_max, servo_ss, servo_mean_max, servo_mean_ss, Imax, strain;
	long servo_n;
	double qsum, qbest, best_at;
	double peak_servo_max, peak_servo_mean_rms; /* the servo's errors up to the peak */
	struct ur_cycle ur;
};

/* Side walls' servo error after the step: the largest relative one of a wall (into *ss its
 * squares), and of their mean (the sample's σ3) into *mean. */
static double side_error(const struct tw_dem *d, double s3, double *ss, double *mean)
{
	double worst = 0, sum = 0;

	for (int k = 0; k < 4; k++) {
		double e = fabs(wall_stress(d, k) - s3) / s3;
		sum += wall_stress(d, k) / 4;
		*ss += e * e;
		if (e > worst)
			worst = e;
	}
	*mean = fabs(sum - s3) / s3;
	return worst;
}

/* A record of the monotonic path; 1 when the shear may stop there: past min_strain and the
 * peak passed (the smoothed curve PAST_PEAK_DROP below its peak, or no new peak over
 * PAST_PEAK_STRAIN of strain). */
static int record(struct shear_log *L, double q, double strain, double ev, double min_strain)
{
	double mean;

	if (L->n >= MAX_RECORDS)
		return 0;
	L->q[L->n] = q;
	L->ea[L->n] = strain;
	L->ev[L->n] = ev;
	L->qsum += q - (L->n >= SMOOTH_W ? L->q[L->n - SMOOTH_W] : 0);
	L->n++;
	if (L->n < SMOOTH_W)
		return 0;
	mean = L->qsum / SMOOTH_W;
	if (mean > L->qbest) {
		L->qbest = mean;
		L->best_at = strain;
		/* the servo's errors up to here: the figures read up to the peak rest on these */
		L->peak_servo_max = L->servo_max;
		L->peak_servo_mean_rms =
		    L->servo_n ? sqrt(4 * L->servo_mean_ss / (double)L->servo_n) : NAN;
	}
	return strain >= min_strain && L->qbest > 0 &&
	       (mean < (1 - PAST_PEAK_DROP) * L->qbest || strain - L->best_at >= PAST_PEAK_STRAIN);
}

/* The platen's speeds for this sample: I_FAST at σ3 on the fast stage. */
static struct platen platen_speeds(const struct tw_dem *d, double s3, double dmean, double rho)
{
	struct platen pl;

	pl.fast = I_FAST * d->dt / (dmean * sqrt(rho / s3));
	pl.slow = SLOW_FRACTION * pl.fast;
	return pl;
}

/* Friction on, the platen down to end_strain (or past the peak beyond min_strain) with the
 * cycle at UR_AT; records every RECORD_EVERY steps of the monotonic path. */
static void shear(struct tw_dem *d, double s3, double dmean, double rho, double rmin,
		  double end_strain, double min_strain, struct shear_log *L)
{
	double H0 = d->hi[2] - d->lo[2], V0 = box_volume(d);
	struct ur_cycle *u = &L->ur;
	struct platen pl = platen_speeds(d, s3, dmean, rho);
	double integ[4] = {0, 0, 0, 0};

	u->phase = 0;
	u->Eur = NAN;
	u->speed = pl.slow;
	for (int it = 0; it < MAX_SHEAR_STEPS; it++) {
		double strain = (H0 - (d->hi[2] - d->lo[2])) / H0, s1, q, de, p, I;

		de = platen_next(u, &pl, it, strain);
		servo(d, s3, shear_servo_step(rmin, s3), integ);
		d->hi[2] -= de * H0;
		tw_dem_step(d);
		strain = (H0 - (d->hi[2] - d->lo[2])) / H0;
		s1 = 0.5 * (wall_stress(d, 4) + wall_stress(d, 5));
		q = s1 - s3;
		ur_track(u, strain, q);
		if (it >= START_STEPS) {
			double m, w = side_error(d, s3, &L->servo_ss, &m);
			if (w > L->servo_max)
				L->servo_max = w;
			if (m > L->servo_mean_max)
				L->servo_mean_max = m;
			L->servo_mean_ss += m * m;
			L->servo_n += 4;
		}
		p = (s1 + 2 * s3) / 3;
		I = fabs(de) / d->dt * dmean * sqrt(rho / (p > s3 ? p : s3));
		if (I > L->Imax)
			L->Imax = I;
		L->strain = strain;
		if (it % RECORD_EVERY == 0 && (u->phase == 0 || u->phase == 5) &&
		    record(L, q, strain, (V0 - box_volume(d)) / V0, min_strain))
			break;
		if (strain > end_strain)
			break;
	}
}

/* The curve into at most TC_TRIAX_POINTS points, every stride-th record and the last. */
static void keep_curve(const struct shear_log *L, struct tc_triaxial_test *t)
{
	int stride = (L->n + TC_TRIAX_POINTS - 2) / (TC_TRIAX_POINTS - 1), m = 0;

	if (stride < 1)
		stride = 1;
	for (int k = 0; k < L->n && m < TC_TRIAX_POINTS; k += stride, m++) {
		t->strain[m] = L->ea[k];
		t->deviator_kPa[m] = L->q[k] / 1e3;
		t->volumetric[m] = L->ev[k];
	}
	if (L->n > 0 && m > 0 && t->strain[m - 1] != L->ea[L->n - 1] && m < TC_TRIAX_POINTS) {
		t->strain[m] = L->ea[L->n - 1];
		t->deviator_kPa[m] = L->q[L->n - 1] / 1e3;
		t->volumetric[m] = L->ev[L->n - 1];
		m++;
	}
	t->npoints = m;
}

static void read_figures(const struct shear_log *L, struct tc_triaxial_test *t)
{
	double qpeak = smoothed_peak(L->q, L->ea, L->n, &t->peak_strain);

	t->peak_deviator_kPa = qpeak / 1e3;
	t->E50_MPa = secant_at_half_peak(L->q, L->ea, L->n, qpeak) / 1e6;
	t->elastic_MPa = elastic_slope(L->q, L->ea, L->n, qpeak) / 1e6;
	t->Eur_MPa = L->ur.phase == 5 ? L->ur.Eur / 1e6 : NAN;
	t->ur_strain = L->ur.e0;
	t->ur_amplitude = L->ur.e0 - L->ur.emin;
	t->servo_max = L->servo_max;
	t->servo_rms = L->servo_n ? sqrt(L->servo_ss / (double)L->servo_n) : NAN;
	t->servo_mean_max = L->servo_mean_max;
	t->servo_mean_rms = L->servo_n ? sqrt(4 * L->servo_mean_ss / (double)L->servo_n) : NAN;
	t->servo_peak_max = L->peak_servo_max;
	t->servo_peak_mean_rms = L->peak_servo_mean_rms;
	t->inertial_max = L->Imax;
	t->max_strain = L->strain;
	keep_curve(L, t);
}

/* The figures of a consolidated sample sheared: porosity, the touching pairs bonded (when the
 * law has bonds), the shear with the rolling resistance d->roll_mu, its records read. */
static int shear_sample(struct tw_dem *d, double density, double friction, double s3,
			double end_strain, double min_strain, struct tc_triaxial_test *t)
{
	struct shear_log *L = calloc(1, sizeof(*L));
	double vs = 0, dmean = 0, rmin = INFINITY, w0 = tc_wall_now();
	int rc;

	if (!L)
		return tc_err(-ENOMEM, "triaxial: out of memory for the shear's records");
	rc = tw_dem_bond_contacts(d);
	if (rc < 0) {
		free(L);
		return rc;
	}
	t->bonds = rc;
	for (int i = 0; i < d->n; i++) {
		rmin = d->r[i] < rmin ? d->r[i] : rmin;
		vs += 4.0 / 3 * M_PI * d->r[i] * d->r[i] * d->r[i];
		dmean += 2 * d->r[i] / d->n;
	}
	t->porosity = 1 - vs / box_volume(d);
	d->mu = friction;
	shear(d, s3, dmean, density, rmin, end_strain, min_strain, L);
	t->bonds_intact = tw_dem_count_bonds(d);
	t->confining_kPa = s3 / 1e3;
	t->particles = d->n;
	read_figures(L, t);
	t->shear_s = tc_wall_now() - w0;
	free(L);
	return 0;
}

static double smallest_radius(const struct tw_dem *d)
{
	double rmin = INFINITY;

	for (int i = 0; i < d->n; i++)
		rmin = d->r[i] < rmin ? d->r[i] : rmin;
	return rmin;
}

int tw_triaxial_test_sample(struct tw_dem *d, double density, double friction, double s3,
			    double end_strain, struct tc_triaxial_test *t)
{
	double roll_mu = d->roll_mu;

	d->roll_mu = 0; /* the rolling resistance comes on with the shear, as the bonds do */
	servo_isotropic(d, smallest_radius(d), s3);
	d->roll_mu = roll_mu;
	return shear_sample(d, density, friction, s3, end_strain, end_strain, t);
}

/* What shapes a consolidated sample: the sample's size and σ3, the gradation, its fines cut and
 * its seed, and the contact law as it acts while the sample is made (tw_pack_dense: the contact
 * modulus, kn/ks, damping, the spheres' density, the compaction stress and the friction it is
 * compacted with). The rolling resistance and the bonds come on at the shear: not in it. */
static int consolidation_key(const struct tw_cfg *c, double side, double s3, double *key)
{
	int n = 0;

	key[n++] = side;
	key[n++] = s3;
	key[n++] = c->contact_modulus;
	key[n++] = c->kn_ks;
	key[n++] = c->damping;
	key[n++] = tw_sphere_density(c);
	key[n++] = c->compaction;
	key[n++] = c->friction;
	key[n++] = c->fines;
	key[n++] = (double)c->seed;
	key[n++] = c->size_cut;
	key[n++] = c->dmax;
	key[n++] = c->nsieve;
	for (int k = 0; k < c->nsieve; k++) {
		key[n++] = c->sieve[k];
		key[n++] = c->passing[k];
	}
	return n;
}

static void sample_clear(struct tw_triax_sample *s)
{
	free(s->x);
	free(s->r);
	memset(s, 0, sizeof(*s));
}

void tw_triax_cache_free(struct tw_triax_cache *cache)
{
	for (int i = 0; i < 3; i++)
		sample_clear(&cache->s[i]);
}

/* The skeleton's porosity in the sample's interior: a band of one mean diameter left out along
 * every wall (the walls order the spheres next to them), as the layer's is measured. */
static double interior_porosity(const struct tw_dem *d)
{
	double dmean = 0, lo[3], hi[3];

	for (int i = 0; i < d->n; i++)
		dmean += 2 * d->r[i] / d->n;
	for (int k = 0; k < 3; k++) {
		lo[k] = d->lo[k] + dmean;
		hi[k] = d->hi[k] - dmean;
	}
	return 1 - tw_solid_in_box(d->x, d->r, d->n, lo, hi) /
		       ((hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]));
}

/* The sample made as the layer is (tw_pack_dense: at full size the spheres fill half of the
 * cube they start in; all six walls compact them to the compaction stress, frictionless, then
 * with the friction on; the walls stay frictionless), brought to s3 and kept in s: positions,
 * radii, the walls, the interior porosity. */
static int consolidate(const struct tw_cfg *c, double side, double s3, int threads,
		       struct tw_triax_sample *s)
{
	struct tw_pack_spec ps = {tw_sphere_density(c), c->compaction, 0x3f, c->friction, 0, 0};
	double *rf = NULL, w0 = tc_wall_now(), lo[3] = {0, 0, 0}, hi[3];
	struct tw_dem d;
	int n, rc;

	rc = tw_gradation_radii(c, 0.62 * side * side * side, c->seed + 11, &rf, &n);
	if (rc < 0)
		return rc;
	rc = tw_dem_alloc(&d, n, threads);
	if (rc < 0) {
		free(rf);
		return rc;
	}
	for (int k = 0; k < 3; k++) {
		d.lo[k] = lo[k] = 0;
		d.hi[k] = hi[k] = side * cbrt(0.62 / 0.5);
		d.wall_on[2 * k] = d.wall_on[2 * k + 1] = 1;
	}
	rc = tw_pack_place(&d, rf, PACK_PLACE_SCALE, lo, hi, c->seed + 12);
	if (rc < 0)
		goto out;
	d.E = c->contact_modulus;
	d.kn_ks = c->kn_ks;
	d.damp = c->damping;
	if (tw_pack_dense(&d, rf, &ps) < 0) {
		rc = tc_err(-EIO, "triaxial: the sample at %.1f kPa could not be compacted",
			    s3 / 1e3);
		goto out;
	}
	servo_isotropic(&d, smallest_radius(&d), s3);
	sample_clear(s);
	s->x = malloc(3 * (size_t)n * sizeof(double));
	s->r = malloc((size_t)n * sizeof(double));
	if (!s->x || !s->r) {
		sample_clear(s);
		rc = tc_err(-ENOMEM, "triaxial: out of memory for the consolidated sample");
		goto out;
	}
	s->n = n;
	memcpy(s->x, d.x, 3 * (size_t)n * sizeof(double));
	memcpy(s->r, d.r, (size_t)n * sizeof(double));
	memcpy(s->lo, d.lo, sizeof(s->lo));
	memcpy(s->hi, d.hi, sizeof(s->hi));
	s->rmax = rf[n - 1];
	s->porosity_interior = interior_porosity(&d);
	s->nkey = consolidation_key(c, side, s3, s->key);
	s->wall_s = tc_wall_now() - w0;
out:
	tw_dem_free(&d);
	free(rf);
	return rc;
}

/* A kernel on the consolidated sample s, with the contact law of c, brought to rest at s3 with
 * the friction on (the copy keeps positions, not the contacts' tangential springs: the servo
 * settles what they carried). Every test shears such a copy, a consolidation kept or one just
 * made alike: the figures do not depend on whether the consolidation was reused. */
static int restore(const struct tw_cfg *c, const struct tw_triax_sample *s, double s3,
		   int threads, struct tw_dem *d)
{
	int rc = tw_dem_alloc(d, s->n, threads);

	if (rc < 0)
		return rc;
	memcpy(d->x, s->x, 3 * (size_t)s->n * sizeof(double));
	memcpy(d->r, s->r, (size_t)s->n * sizeof(double));
	memcpy(d->lo, s->lo, sizeof(d->lo));
	memcpy(d->hi, s->hi, sizeof(d->hi));
	for (int k = 0; k < 6; k++)
		d->wall_on[k] = 1;
	d->E = c->contact_modulus;
	d->kn_ks = c->kn_ks;
	d->damp = c->damping;
	d->mu = c->friction;
	d->mu_wall = 0;
	d->g = 0;
	d->roll_mu = 0;
	d->skin = 0.2 * s->rmax;
	tw_dem_masses(d, tw_sphere_density(c), 1);
	rc = tw_dem_neighbours(d);
	if (rc < 0) {
		tw_dem_free(d);
		return rc;
	}
	servo_isotropic(d, smallest_radius(d), s3);
	d->roll_mu = c->roll_mu; /* for the shear (twin.conf's dem block), and the bonds */
	d->bond_sn = c->bond_sn;
	d->bond_ss = c->bond_ss;
	return 0;
}

/* This thread's CPU time, s: the figure a shared machine's load leaves alone. */
static double thread_cpu_s(void)
{
	struct timespec ts;

	return clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) == 0 ? ts.tv_sec + 1e-9 * ts.tv_nsec
								: NAN;
}

/* What the shear of the sample d will do, for --export-sample: its servo, platen and reading. */
static struct tw_triaxial_params shear_params(const struct tw_dem *d, double s3, double rho)
{
	struct tw_triaxial_params p = {.end_strain = END_STRAIN, .servo_ki = SERVO_KI};
	double dmean = 0;
	struct platen pl;

	for (int i = 0; i < d->n; i++)
		dmean += 2 * d->r[i] / d->n;
	pl = platen_speeds(d, s3, dmean, rho);
	p.servo_step = shear_servo_step(smallest_radius(d), s3);
	p.platen_slow = pl.slow;
	p.platen_fast = pl.fast;
	p.density = rho;
	p.record_every = RECORD_EVERY;
	p.smooth_w = SMOOTH_W;
	p.elastic_upto = ELASTIC_UPTO;
	return p;
}

static int one_test(const struct tw_cfg *c, double side, double s3, int threads,
		    const char *export_dir, struct tw_triax_sample *s, struct tc_triaxial_test *t,
		    FILE *log)
{
	double rho = tw_sphere_density(c);
	double key[TW_TRIAX_KEYS], w0 = tc_wall_now(), c0 = thread_cpu_s();
	int nkey = consolidation_key(c, side, s3, key), rc;
	struct tw_dem d;

	t->reused =
	    s->n > 0 && s->nkey == nkey && memcmp(s->key, key, sizeof(double) * (size_t)nkey) == 0;
	if (!t->reused) {
		rc = consolidate(c, side, s3, threads, s);
		if (rc < 0)
			return rc;
	}
	t->consolidate_s = t->reused ? 0 : s->wall_s;
	t->porosity_interior = s->porosity_interior;
	rc = restore(c, s, s3, threads, &d);
	if (rc < 0)
		return rc;
	if (export_dir) { /* the consolidated sample, before the bonds */
		struct tw_triaxial_params p = shear_params(&d, s3, rho);

		rc = tw_triaxial_export(&d, c, s3, &p, export_dir);
		if (rc < 0) {
			tw_dem_free(&d);
			return rc;
		}
	}
	rc = shear_sample(&d, rho, c->friction, s3, END_STRAIN, MIN_STRAIN, t);
	tw_dem_free(&d);
	if (rc < 0)
		return rc;
	t->wall_s = tc_wall_now() - w0;
	t->cpu_s = thread_cpu_s() - c0;
	if (log)
		fprintf(
		    log,
		    "tcrig: twin: triaxial at %.1f kPa: %d particles, porosity %.3f (the "
		    "skeleton's interior as compacted %.3f), peak deviator %.1f kPa at %.2f %%, "
		    "elastic %.1f MPa, E50 %.1f MPa, Eur %.1f MPa, servo within %.2f %%, "
		    "I <= %.1e, bonds %d (%d intact at the end), to %.1f %% strain, %.1f s "
		    "(consolidation %s)\n",
		    s3 / 1e3, s->n, t->porosity, t->porosity_interior, t->peak_deviator_kPa,
		    100 * t->peak_strain, t->elastic_MPa, t->E50_MPa, t->Eur_MPa,
		    100 * t->servo_max, t->inertial_max, t->bonds, t->bonds_intact,
		    100 * t->max_strain, t->wall_s, t->reused ? "reused" : "made");
	return s->n;
}

int tc_mohr_coulomb_fit(const double *s3, const double *q, int n, double *phi_deg, double *c_Pa,
			double *rms_Pa)
{
	double x[16], y[16], c0, c1, v00, v01, v11, ss;
	int distinct = 0;

	if (n < 2 || n > 16)
		return tc_err(-EINVAL, "Mohr-Coulomb fit: %d peaks (2 to 16)", n);
	for (int i = 0; i < n; i++) {
		x[i] = s3[i];
		y[i] = s3[i] + q[i];
		distinct += s3[i] != s3[0];
	}
	if (!distinct)
		return tc_err(-EINVAL, "Mohr-Coulomb fit: every peak at the same confining stress");
	gsl_fit_linear(x, 1, y, 1, (size_t)n, &c0, &c1, &v00, &v01, &v11, &ss);
	if (!(c1 > 0))
		return tc_err(-EDOM,
			      "Mohr-Coulomb fit: the peaks give sigma1 falling with sigma3 "
			      "(slope %g): no envelope",
			      c1);
	/* σ1 = N σ3 + 2 c √N */
	*phi_deg = asin((c1 - 1) / (c1 + 1)) * 180 / M_PI;
	*c_Pa = c0 / (2 * sqrt(c1));
	*rms_Pa = sqrt(ss / n);
	return 0;
}

static double median3(double a, double b, double c)
{
	return a > b ? (b > c ? b : (a > c ? c : a)) : (a > c ? a : (b > c ? c : b));
}

/* One of the three tests, on a thread of its own. */
struct triax_job {
	const struct tw_cfg *c;
	double side, s3;
	int threads;
	struct tw_triax_sample *s;
	struct tc_triaxial_test *t;
	const char *export_dir;
	FILE *log;
	int rc;
	char err[512];
};

static void *triax_job_run(void *arg)
{
	struct triax_job *j = arg;

	j->rc = one_test(j->c, j->side, j->s3, j->threads, j->export_dir, j->s, j->t, j->log);
	if (j->rc < 0)
		tc_strlcpy(j->err, tc_err_msg(), sizeof(j->err));
	return NULL;
}

/* The three tests: on three threads at once when the twin has two (each test's kernel on one
 * thread: the samples are too small for the kernel's own split), else one after the other
 * on the kernel's threads. */
static int run_three(const struct tw_cfg *c, struct tw_triax_cache *cache, const char *export_dir,
		     struct tc_triaxial_result *res, FILE *log)
{
	static const double s3[3] = {27.6e3, 68.9e3, 103.4e3};
	struct triax_job j[3];
	pthread_t th[3];
	int started[3] = {0, 0, 0}, parallel = c->threads > 1;

	for (int i = 0; i < 3; i++) {
		/* a cube four of the largest particles wide */
		j[i] = (struct triax_job){.c = c,
					  .side = 4 * c->dmax,
					  .s3 = s3[i],
					  .threads = parallel ? 1 : c->threads,
					  .s = &cache->s[i],
					  .t = &res->t[i],
					  .export_dir = export_dir,
					  .log = log};
		if (parallel && pthread_create(&th[i], NULL, triax_job_run, &j[i]) == 0)
			started[i] = 1;
		else
			triax_job_run(&j[i]);
	}
	for (int i = 0; i < 3; i++)
		if (started[i])
			pthread_join(th[i], NULL);
	for (int i = 0; i < 3; i++)
		if (j[i].rc < 0)
			return tc_err(j[i].rc, "%s", j[i].err);
	res->particles = j[0].rc;
	return 0;
}

int tw_triaxial_run(const struct tw_cfg *c, struct tw_triax_cache *cache, const char *export_dir,
		    struct tc_triaxial_result *res, FILE *log)
{
	struct tw_triax_cache own;
	double w0 = tc_wall_now(), x[3], q[3], cPa;
	int rc;

	memset(&own, 0, sizeof(own));
	res->n = 3;
	rc = run_three(c, cache ? cache : &own, export_dir, res, log);
	tw_triax_cache_free(&own);
	if (rc < 0)
		return rc;
	for (int i = 0; i < 3; i++) {
		x[i] = res->t[i].confining_kPa * 1e3;
		q[i] = res->t[i].peak_deviator_kPa * 1e3;
	}
	/* the median: the lowest confinement's secant is the noisiest */
	res->E_mean_MPa = median3(res->t[0].E50_MPa, res->t[1].E50_MPa, res->t[2].E50_MPa);
	res->elastic_median_MPa =
	    median3(res->t[0].elastic_MPa, res->t[1].elastic_MPa, res->t[2].elastic_MPa);
	rc = tc_mohr_coulomb_fit(x, q, 3, &res->friction_deg, &cPa, &res->fit_rms_kPa);
	if (rc < 0)
		return rc;
	res->cohesion_kPa = cPa / 1e3;
	res->fit_rms_kPa /= 1e3;
	res->wall_s = tc_wall_now() - w0;
	return 0;
}

int tc_twin_triaxial(const struct tc_config *rig, const struct tc_twin_opts *o,
		     struct tc_triaxial_result *res, FILE *log)
{
	struct tw_cfg c;
	int rc = tw_cfg_load(&c, rig, o);

	memset(res, 0, sizeof(*res));
	if (rc < 0)
		return rc;
	res->lab_E_MPa = rig->gravel.E_MPa;
	res->lab_friction_deg = rig->gravel.friction_deg;
	res->lab_cohesion_kPa = rig->gravel.cohesion_kPa;
	return tw_triaxial_run(&c, NULL, o->export_sample_dir, res, log);
}
