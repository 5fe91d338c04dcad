/*
 * twin_thermal.c - transient heat conduction through a specimen: a node-centred finite-volume
 * grid over one quarter of the specimen (its two vertical mid-planes are planes of symmetry of
 * the heat problem, for every gravel model), advanced by the Douglas ADI scheme with θ = 1/2
 * (second order in time, unconditionally stable): each step is three sweeps of tridiagonal
 * solves, whose factors are computed once.
 *
 * Faces: at the air temperature (Dirichlet nodes), losing heat to the air through a film or
 * contact coefficient h (Robin), or insulated; the mid-planes carry no flux. A node on the
 * boundary of two faces of which one is at the air is at the air.
 */
#include "twin_internal.h"

#include <stdlib.h>
#include <string.h>

#define IDX(th, i, j, k) ((i) + (th)->nx * ((j) + (th)->ny * (k)))

static double face_h(const struct tc_thermal_bc *bc, int group)
{
	return group < 0 ? 0.0 : bc->h_W_m2K[group];
}

void tw_thermal_free(struct tw_thermal *th)
{
	free(th->T);
	free(th->cap);
	free(th->T_old);
	free(th->gx);
	free(th->gy);
	free(th->gz);
	free(th->hA);
	free(th->fixed);
	free(th->cell_mat);
	for (int d = 0; d < 3; d++)
		for (int q = 0; q < 2; q++)
			free(th->lu[d][q]);
	free(th->w1);
	free(th->w2);
	free(th->au);
	memset(th, 0, sizeof(*th));
}

/* Adds a boundary face share of area a with group g to node n. */
static void add_face(struct tw_thermal *th, const struct tc_thermal_bc *bc, int n, int g, double a)
{
	double h = face_h(bc, g);

	if (isinf(h))
		th->fixed[n] = 1;
	else if (h > 0)
		th->hA[n] += h * a;
}

/* Thomas factors of (I − θ dt A_d) along direction d for every line: lu[d][0] = c', lu[d][1] =
 * 1/pivot; the sub-diagonal is recomputed from the conductances when solving. */
static void factor_lines(struct tw_thermal *th, int d)
{
	const double theta = 0.5, dt = th->dt;
	int n0 = d == 0 ? th->nx : d == 1 ? th->ny : th->nz;
	int stride = d == 0 ? 1 : d == 1 ? th->nx : th->nx * th->ny;
	const double *g = d == 0 ? th->gx : d == 1 ? th->gy : th->gz;
	int total = th->nx * th->ny * th->nz;

	for (int base = 0; base < total; base++) {
		int pos = d == 0 ? base % th->nx : d == 1 ? (base / th->nx) % th->ny
							 : base / (th->nx * th->ny);
		double cprev = 0;

		if (pos != 0)
			continue; /* start of a line */
		for (int s = 0; s < n0; s++) {
			int n = base + s * stride;
			double a = 0, b = 1, c = 0, piv;

			if (!th->fixed[n]) {
				double gl = s > 0 ? g[n - stride] : 0, gr = s < n0 - 1 ? g[n] : 0;
				double hA = d == 2 ? th->hA[n] : 0; /* Robin faces go with z */
				double f = theta * dt / th->cap[n];

				a = -f * gl;
				c = -f * gr;
				b = 1 + f * (gl + gr + hA);
			}
			piv = b - a * cprev;
			th->lu[d][1][n] = 1.0 / piv;
			th->lu[d][0][n] = c / piv;
			cprev = th->lu[d][0][n];
		}
	}
}

int tw_thermal_init(struct tw_thermal *th, int nx, int ny, int nz, double dx, double dy, double dz,
		    const int *cell_mat, const struct tw_thermal_mat *mats, int nmat,
		    const struct tw_box_faces *fc, const struct tc_thermal_bc *bc, double dt,
		    double T0)
{
	size_t N = (size_t)nx * ny * nz;

	memset(th, 0, sizeof(*th));
	th->nx = nx, th->ny = ny, th->nz = nz;
	th->dx = dx, th->dy = dy, th->dz = dz;
	th->dt = dt;
	for (int i = 0; i < nmat && i < 2; i++)
		th->mat[i] = mats[i];
	th->T = calloc(N, sizeof(double));
	th->cap = calloc(N, sizeof(double));
	th->gx = calloc(N, sizeof(double));
	th->gy = calloc(N, sizeof(double));
	th->gz = calloc(N, sizeof(double));
	th->hA = calloc(N, sizeof(double));
	th->fixed = calloc(N, 1);
	th->cell_mat = calloc((size_t)nz, sizeof(int));
	th->w1 = calloc(N, sizeof(double));
	th->w2 = calloc(N, sizeof(double));
	th->au = calloc(N, sizeof(double));
	for (int d = 0; d < 3; d++)
		for (int q = 0; q < 2; q++)
			th->lu[d][q] = calloc(N, sizeof(double));
	if (!th->T || !th->cap || !th->gx || !th->gy || !th->gz || !th->hA || !th->fixed ||
	    !th->cell_mat || !th->w1 || !th->w2 || !th->au || !th->lu[2][1]) {
		tw_thermal_free(th);
		return tc_err(-ENOMEM, "twin: out of memory for the heat grid");
	}
	memcpy(th->cell_mat, cell_mat, (size_t)(nz - 1) * sizeof(int));

	/* capacities and conductances, cell by cell */
	for (int k = 0; k + 1 < nz; k++) {
		const struct tw_thermal_mat *m = &th->mat[cell_mat[k]];
		double cv = m->rho_c * dx * dy * dz / 8;
		double cxx = m->k * (dy / 2) * (dz / 2) / dx;
		double cyy = m->k * (dx / 2) * (dz / 2) / dy;
		double czz = m->k * (dx / 2) * (dy / 2) / dz;

		for (int j = 0; j + 1 < ny; j++) {
			for (int i = 0; i + 1 < nx; i++) {
				for (int c = 0; c < 8; c++) {
					int a = c & 1, b = (c >> 1) & 1, e = c >> 2;
					int n = IDX(th, i + a, j + b, k + e);

					th->cap[n] += cv;
					if (a == 0)
						th->gx[n] += cxx;
					if (b == 0)
						th->gy[n] += cyy;
					if (e == 0)
						th->gz[n] += czz;
				}
			}
		}
	}
	/* boundary faces: quarter-face shares */
	for (int k = 0; k + 1 < nz; k++) {
		int side = k < fc->side_gravel_below ? TC_FACE_MOULD : TC_FACE_EXPOSED;
		int gx_lo = fc->xlo < 0 ? -1 : side, gx_hi = fc->xhi < 0 ? -1 : side;
		int gy_lo = fc->ylo < 0 ? -1 : side, gy_hi = fc->yhi < 0 ? -1 : side;

		for (int j = 0; j + 1 < ny; j++)
			for (int e = 0; e < 2; e++)
				for (int b = 0; b < 2; b++) {
					add_face(th, bc, IDX(th, 0, j + b, k + e), gx_lo,
						 dy * dz / 4);
					add_face(th, bc, IDX(th, nx - 1, j + b, k + e), gx_hi,
						 dy * dz / 4);
				}
		for (int i = 0; i + 1 < nx; i++)
			for (int e = 0; e < 2; e++)
				for (int a = 0; a < 2; a++) {
					add_face(th, bc, IDX(th, i + a, 0, k + e), gy_lo,
						 dx * dz / 4);
					add_face(th, bc, IDX(th, i + a, ny - 1, k + e), gy_hi,
						 dx * dz / 4);
				}
	}
	for (int j = 0; j + 1 < ny; j++)
		for (int i = 0; i + 1 < nx; i++)
			for (int c = 0; c < 4; c++) {
				int a = c & 1, b = c >> 1;

				add_face(th, bc, IDX(th, i + a, j + b, 0), fc->zlo, dx * dy / 4);
				add_face(th, bc, IDX(th, i + a, j + b, nz - 1), fc->zhi,
					 dx * dy / 4);
			}
	for (int d = 0; d < 3; d++)
		factor_lines(th, d);
	tw_thermal_reset(th, T0);
	return 0;
}

void tw_thermal_reset(struct tw_thermal *th, double T0)
{
	size_t N = (size_t)th->nx * th->ny * th->nz;

	for (size_t n = 0; n < N; n++)
		th->T[n] = T0;
	th->air = T0;
	th->t = 0;
}

/* x := (I − θ dt A_d)⁻¹ x along direction d (in place). */
static void solve_lines(struct tw_thermal *th, int d, double *x)
{
	const double theta = 0.5, dt = th->dt;
	int n0 = d == 0 ? th->nx : d == 1 ? th->ny : th->nz;
	int stride = d == 0 ? 1 : d == 1 ? th->nx : th->nx * th->ny;
	const double *g = d == 0 ? th->gx : d == 1 ? th->gy : th->gz;
	const double *cp = th->lu[d][0], *ip = th->lu[d][1];
	int nlines = th->nx * th->ny * th->nz / n0;

	for (int l = 0; l < nlines; l++) {
		int base;

		if (d == 0)
			base = l * th->nx;
		else if (d == 1)
			base = (l % th->nx) + (l / th->nx) * th->nx * th->ny;
		else
			base = l;
		/* forward */
		for (int s = 0; s < n0; s++) {
			int n = base + s * stride;
			double a = 0;

			if (s > 0 && !th->fixed[n])
				a = -theta * dt / th->cap[n] * g[n - stride];
			x[n] = (x[n] - (s > 0 ? a * x[n - stride] : 0)) * ip[n];
		}
		for (int s = n0 - 2; s >= 0; s--) {
			int n = base + s * stride;

			x[n] -= cp[n] * x[n + stride];
		}
	}
}

void tw_thermal_step(struct tw_thermal *th, double air)
{
	int nx = th->nx, ny = th->ny, nz = th->nz;
	double *r = th->w1, air_mid = 0.5 * (th->air + air), dair = air - th->air;

	/* r = dt (A Tⁿ + f) on free nodes, Δair on nodes at the air */
	for (int k = 0; k < nz; k++)
		for (int j = 0; j < ny; j++)
			for (int i = 0; i < nx; i++) {
				int n = IDX(th, i, j, k);
				const double *T = th->T;
				double q = 0;

				if (th->fixed[n]) {
					r[n] = dair;
					continue;
				}
				if (i > 0)
					q += th->gx[n - 1] * (T[n - 1] - T[n]);
				if (i < nx - 1)
					q += th->gx[n] * (T[n + 1] - T[n]);
				if (j > 0)
					q += th->gy[n - nx] * (T[n - nx] - T[n]);
				if (j < ny - 1)
					q += th->gy[n] * (T[n + nx] - T[n]);
				if (k > 0)
					q += th->gz[n - nx * ny] * (T[n - nx * ny] - T[n]);
				if (k < nz - 1)
					q += th->gz[n] * (T[n + nx * ny] - T[n]);
				q += th->hA[n] * (air_mid - T[n]);
				r[n] = th->dt * q / th->cap[n];
			}
	solve_lines(th, 0, r);
	solve_lines(th, 1, r);
	solve_lines(th, 2, r);
	for (int n = 0; n < nx * ny * nz; n++)
		th->T[n] = th->fixed[n] ? air : th->T[n] + r[n];
	th->air = air;
	th->t += th->dt;
}

/* The gravel's share of node n's volume (m³): its z layer touches cells k-1 and k. */
static double node_gravel_volume(const struct tw_thermal *th, int n)
{
	int nxy = th->nx * th->ny, k = n / nxy, r = n % nxy, i = r % th->nx, j = r / th->nx;
	double ax = (i == 0 || i == th->nx - 1) ? 0.5 : 1.0;
	double ay = (j == 0 || j == th->ny - 1) ? 0.5 : 1.0;
	double v = 0, half = th->dx * ax * th->dy * ay * th->dz / 2;

	if (k > 0 && th->cell_mat[k - 1] == 1)
		v += half;
	if (k < th->nz - 1 && th->cell_mat[k] == 1)
		v += half;
	return v;
}

void tw_thermal_step_latent(struct tw_thermal *th, double air, double (*cx)(void *, double),
			    void *arg)
{
	size_t N = (size_t)th->nx * th->ny * th->nz;

	if (!th->T_old && !(th->T_old = malloc(N * sizeof(double)))) {
		tw_thermal_step(th, air); /* out of memory: no latent heat rather than no heat */
		return;
	}
	memcpy(th->T_old, th->T, N * sizeof(double));
	tw_thermal_step(th, air);
	for (size_t n = 0; n < N; n++) {
		double vg, x;

		if (th->fixed[n] || !(vg = node_gravel_volume(th, (int)n)))
			continue;
		x = vg * cx(arg, 0.5 * (th->T[n] + th->T_old[n]));
		if (x > 0)
			th->T[n] = th->T_old[n] + (th->T[n] - th->T_old[n]) * th->cap[n] /
							(th->cap[n] + x);
	}
}

double tw_thermal_at(const struct tw_thermal *th, int i, int j, int k)
{
	return th->T[IDX(th, i, j, k)];
}
