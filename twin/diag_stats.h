/*
 * diag_stats.h - the statistics of naming a missing effect (EFFECTS.md §2): the residual's AR(1)
 * coefficient and the effective sample size it leaves, the least-squares step on finite-difference
 * sensitivities (the linearised screening of a candidate), and the Bayesian information
 * criterion that makes extra parameters pay.
 *
 * Matrices are column-major arrays of n rows: column j of J is J[j * n .. j * n + n - 1]. Rows
 * whose residual is NaN are skipped everywhere.
 */
#ifndef TC_TWIN_DIAG_STATS_H
#define TC_TWIN_DIAG_STATS_H

#include <stddef.h>

/* Lag-1 autocorrelation of r (pairs with a NaN skipped), clamped to [0, 0.999]. */
double tc_diag_ar1(const double *r, size_t n);
/* Effective sample size n (1 − ρ)/(1 + ρ) of n correlated residuals. */
double tc_diag_n_eff(size_t n, double rho);
/* ΔBIC of a refit with q more parameters: n_eff ln(SSR1/SSR0) + q ln n_eff. Below −6: strong. */
double tc_diag_delta_bic(double ssr0, double ssr1, int q, double n_eff);

/* Least squares fit of r on the columns of X (n × k): coefficients beta (k), returns SSR of the
 * fit (NaN on failure). */
double tc_diag_lsq(const double *r, size_t n, const double *X, int k, double *beta);

#endif
