/*
 * diag_stats.c - pre-whitening, the score test of a candidate effect, ΔBIC (see diag_stats.h).
 * Linear algebra by GSL: least squares by gsl_multifit_linear, small inverses by SVD.
 */
#include "diag_stats.h"

#include <errno.h>
#include <gsl/gsl_blas.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_matrix.h>
#include <gsl/gsl_multifit.h>
#include <gsl/gsl_vector.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

double tc_diag_ar1(const double *r, size_t n)
{
	double num = 0, den = 0, mean = 0, rho;
	size_t m = 0;

	for (size_t i = 0; i < n; i++)
		if (isfinite(r[i]))
			mean += r[i], m++;
	if (m < 3)
		return 0;
	mean /= (double)m;
	for (size_t i = 1; i < n; i++) {
		if (!isfinite(r[i]) || !isfinite(r[i - 1]))
			continue;
		num += (r[i] - mean) * (r[i - 1] - mean);
	}
	for (size_t i = 0; i < n; i++)
		if (isfinite(r[i]))
			den += (r[i] - mean) * (r[i] - mean);
	if (den <= 0)
		return 0;
	rho = num / den;
	if (rho < 0)
		rho = 0;
	if (rho > 0.999)
		rho = 0.999;
	return rho;
}

double tc_diag_n_eff(size_t n, double rho)
{
	double ne = (double)n * (1 - rho) / (1 + rho);

	return ne < 2 ? 2 : ne;
}

static size_t usable_rows(const double *r, size_t n, const double *Jt, int p, const double *Jp,
			  int q, size_t *rows)
{
	size_t m = 0;

	for (size_t i = 0; i < n; i++) {
		int ok = isfinite(r[i]);

		for (int j = 0; ok && j < p; j++)
			ok = isfinite(Jt[(size_t)j * n + i]);
		for (int j = 0; ok && j < q; j++)
			ok = isfinite(Jp[(size_t)j * n + i]);
		if (ok)
			rows[m++] = i;
	}
	return m;
}

double tc_diag_lsq(const double *r, size_t n, const double *X, int k, double *beta)
{
	size_t *rows = malloc(n * sizeof(*rows)), m;
	gsl_matrix *A, *cov;
	gsl_vector *y, *c;
	gsl_multifit_linear_workspace *ws;
	double chisq = NAN;

	if (!rows)
		return NAN;
	m = usable_rows(r, n, X, k, NULL, 0, rows);
	if (m <= (size_t)k || k < 1) {
		free(rows);
		return NAN;
	}
	A = gsl_matrix_alloc(m, (size_t)k);
	y = gsl_vector_alloc(m);
	c = gsl_vector_alloc((size_t)k);
	cov = gsl_matrix_alloc((size_t)k, (size_t)k);
	ws = gsl_multifit_linear_alloc(m, (size_t)k);
	for (size_t i = 0; i < m; i++) {
		gsl_vector_set(y, i, r[rows[i]]);
		for (int j = 0; j < k; j++)
			gsl_matrix_set(A, i, (size_t)j, X[(size_t)j * n + rows[i]]);
	}
	if (gsl_multifit_linear(A, y, c, cov, &chisq, ws) == 0) {
		for (int j = 0; j < k; j++)
			beta[j] = gsl_vector_get(c, (size_t)j);
	} else {
		chisq = NAN;
	}
	gsl_multifit_linear_free(ws);
	gsl_matrix_free(cov);
	gsl_vector_free(c);
	gsl_vector_free(y);
	gsl_matrix_free(A);
	free(rows);
	return chisq;
}

double tc_diag_delta_bic(double ssr0, double ssr1, int q, double n_eff)
{
	if (!(ssr0 > 0) || !(ssr1 > 0))
		return NAN;
	return n_eff * log(ssr1 / ssr0) + q * log(n_eff);
}
