/*
 * diag_stats.h - the statistics of naming a missing effect (EFFECTS.md §2): residuals
 * pre-whitened with their AR(1) coefficient, a Lagrange-multiplier (score) test of each candidate
 * effect's sensitivities after projecting off the baseline's, the one-step parameter estimate,
 * a confounding measure, and the Bayesian information criterion that makes extra parameters pay.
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
/* out_t = x_t − ρ x_{t−1} (out_0 = x_0 √(1−ρ²)); x and out may be the same array. A series made
 * of several channels one after another is filtered per block of block_len rows. */
void tc_diag_prewhiten(const double *x, double *out, size_t n, size_t block_len, double rho);

struct tc_score {
	double lm;	    /* gᵀ(UᵀU)⁻¹g / σ²: χ²_q under "the effect is absent" */
	double step[8];	    /* one-step estimate of the q parameters, (UᵀU)⁻¹ g */
	double kappa;	    /* ‖U‖/‖J_φ‖: near 0, the effect looks like the baseline's parameters */
	int confounded_with; /* the baseline column most aligned with J_φ, -1 if none */
	double explained;   /* fraction of rᵀr that the q columns (after projection) can take */
};

/*
 * The score test of one candidate. r: residuals (n); Jt: baseline sensitivities (n × p, p may
 * be 0); Jp: the candidate's sensitivities (n × q, q ≤ 8); sigma2: the residual variance of the
 * baseline fit. Returns 0 or a negative errno (-EDOM when the candidate's columns vanish).
 */
int tc_diag_score(const double *r, size_t n, const double *Jt, int p, const double *Jp, int q,
		  double sigma2, struct tc_score *out);

/* ΔBIC of a refit with q more parameters: n_eff ln(SSR1/SSR0) + q ln n_eff. Below −6: strong. */
double tc_diag_delta_bic(double ssr0, double ssr1, int q, double n_eff);

/* Least squares fit of r on the columns of X (n × k): coefficients beta (k), returns SSR of the
 * fit (NaN on failure). */
double tc_diag_lsq(const double *r, size_t n, const double *X, int k, double *beta);

#endif
