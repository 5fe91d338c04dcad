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

void tc_diag_prewhiten(const double *x, double *out, size_t n, size_t block_len, double rho)
{
	double s = sqrt(1 - rho * rho);

	if (block_len == 0)
		block_len = n;
	/* backwards, so that out may be x */
	for (size_t i = n; i-- > 0;) {
		if (i % block_len == 0)
			out[i] = x[i] * s;
		else
			out[i] = x[i] - rho * x[i - 1];
	}
}

/* Rows usable: r finite and every column finite. */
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

/* x = M⁻¹ b for a small symmetric positive semi-definite M, by SVD (pseudo-inverse). */
static void small_solve(gsl_matrix *M, const gsl_vector *b, gsl_vector *x)
{
	size_t q = M->size1;
	gsl_matrix *V = gsl_matrix_alloc(q, q);
	gsl_vector *S = gsl_vector_alloc(q), *work = gsl_vector_alloc(q);
	double smax;

	gsl_linalg_SV_decomp(M, V, S, work);
	smax = gsl_vector_get(S, 0);
	for (size_t i = 0; i < q; i++)
		if (gsl_vector_get(S, i) < smax * 1e-12)
			gsl_vector_set(S, i, 0.0);
	gsl_linalg_SV_solve(M, V, S, b, x);
	gsl_vector_free(work);
	gsl_vector_free(S);
	gsl_matrix_free(V);
}

int tc_diag_score(const double *r, size_t n, const double *Jt, int p, const double *Jp, int q,
		  double sigma2, struct tc_score *out)
{
	size_t *rows, m;
	gsl_matrix *T = NULL, *U, *UtU;
	gsl_vector *g, *x, *col, *beta, *res;
	double nJp = 0, nU = 0, rr = 0, best_cos = 0;
	int rc = 0;

	memset(out, 0, sizeof(*out));
	out->confounded_with = -1;
	if (q < 1 || q > 8 || p < 0)
		return -EINVAL;
	rows = malloc(n * sizeof(*rows));
	if (!rows)
		return -ENOMEM;
	m = usable_rows(r, n, Jt, p, Jp, q, rows);
	if (m <= (size_t)(p + q)) {
		free(rows);
		return -EDOM;
	}
	U = gsl_matrix_alloc(m, (size_t)q);
	UtU = gsl_matrix_alloc((size_t)q, (size_t)q);
	g = gsl_vector_alloc((size_t)q);
	x = gsl_vector_alloc((size_t)q);
	col = gsl_vector_alloc(m);
	res = gsl_vector_alloc(m);
	if (p > 0) {
		T = gsl_matrix_alloc(m, (size_t)p);
		for (size_t i = 0; i < m; i++)
			for (int j = 0; j < p; j++)
				gsl_matrix_set(T, i, (size_t)j, Jt[(size_t)j * n + rows[i]]);
	}
	beta = gsl_vector_alloc(p > 0 ? (size_t)p : 1);
	/* U: each candidate column minus its least-squares projection on the baseline columns */
	for (int k = 0; k < q; k++) {
		for (size_t i = 0; i < m; i++)
			gsl_vector_set(col, i, Jp[(size_t)k * n + rows[i]]);
		for (size_t i = 0; i < m; i++)
			nJp += gsl_vector_get(col, i) * gsl_vector_get(col, i);
		if (p > 0) {
			gsl_matrix *cov = gsl_matrix_alloc((size_t)p, (size_t)p);
			gsl_multifit_linear_workspace *ws = gsl_multifit_linear_alloc(m, (size_t)p);
			double chisq;

			gsl_multifit_linear(T, col, beta, cov, &chisq, ws);
			gsl_multifit_linear_residuals(T, col, beta, res);
			gsl_multifit_linear_free(ws);
			gsl_matrix_free(cov);
			/* which baseline column does this candidate resemble most? */
			for (int j = 0; j < p; j++) {
				double dot = 0, nt = 0, nc = 0;
				for (size_t i = 0; i < m; i++) {
					double a = gsl_matrix_get(T, i, (size_t)j), b = gsl_vector_get(col, i);
					dot += a * b, nt += a * a, nc += b * b;
				}
				double c = nt > 0 && nc > 0 ? fabs(dot) / sqrt(nt * nc) : 0;
				if (c > best_cos) {
					best_cos = c;
					out->confounded_with = j;
				}
			}
		} else {
			gsl_vector_memcpy(res, col);
		}
		gsl_matrix_set_col(U, (size_t)k, res);
	}
	for (size_t i = 0; i < m; i++)
		for (int k = 0; k < q; k++)
			nU += gsl_matrix_get(U, i, (size_t)k) * gsl_matrix_get(U, i, (size_t)k);
	out->kappa = nJp > 0 ? sqrt(nU / nJp) : 0;
	if (nU <= 0 || !(sigma2 > 0)) {
		rc = -EDOM;
		goto done;
	}
	/* g = Uᵀ r, UᵀU */
	for (int k = 0; k < q; k++) {
		double s = 0;
		for (size_t i = 0; i < m; i++)
			s += gsl_matrix_get(U, i, (size_t)k) * r[rows[i]];
		gsl_vector_set(g, (size_t)k, s);
	}
	gsl_blas_dgemm(CblasTrans, CblasNoTrans, 1.0, U, U, 0.0, UtU);
	small_solve(UtU, g, x);
	{
		double lm = 0;
		for (int k = 0; k < q; k++) {
			out->step[k] = gsl_vector_get(x, (size_t)k);
			lm += gsl_vector_get(g, (size_t)k) * out->step[k];
		}
		for (size_t i = 0; i < m; i++)
			rr += r[rows[i]] * r[rows[i]];
		out->lm = lm / sigma2;
		out->explained = rr > 0 ? lm / rr : 0;
	}
done:
	gsl_vector_free(beta);
	if (T)
		gsl_matrix_free(T);
	gsl_vector_free(res);
	gsl_vector_free(col);
	gsl_vector_free(x);
	gsl_vector_free(g);
	gsl_matrix_free(UtU);
	gsl_matrix_free(U);
	free(rows);
	return rc;
}

double tc_diag_delta_bic(double ssr0, double ssr1, int q, double n_eff)
{
	if (!(ssr0 > 0) || !(ssr1 > 0))
		return NAN;
	return n_eff * log(ssr1 / ssr0) + q * log(n_eff);
}
