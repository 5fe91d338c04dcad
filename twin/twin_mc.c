/*
 * twin_mc.c - the Mohr–Coulomb continuum of the `mc` gravel model: the return of a trial stress
 * to the yield surface in principal stresses (FLAC3D's model: shear yield with friction φ and
 * cohesion c, non-associated with no dilation, and a tension cut-off), and the eigen-solution
 * of a symmetric 3 × 3 stress that it needs.
 */
#include "twin_internal.h"

#include <string.h>

/* Cyclic Jacobi: a = xx yy zz yz xz xy; w eigenvalues, v columns eigenvectors. */
void tw_eig_sym3(const double a[6], double w[3], double v[3][3])
{
	double A[3][3] = {{a[0], a[5], a[4]}, {a[5], a[1], a[3]}, {a[4], a[3], a[2]}};

	memset(v, 0, 9 * sizeof(double));
	v[0][0] = v[1][1] = v[2][2] = 1;
	for (int sweep = 0; sweep < 30; sweep++) {
		double off = A[0][1] * A[0][1] + A[0][2] * A[0][2] + A[1][2] * A[1][2];
		double scale = A[0][0] * A[0][0] + A[1][1] * A[1][1] + A[2][2] * A[2][2];

		if (off <= 1e-30 * (scale + 1e-300))
			break;
		for (int p = 0; p < 2; p++)
			for (int q = p + 1; q < 3; q++) {
				double th, t, c, s;

				if (A[p][q] == 0)
					continue;
				th = (A[q][q] - A[p][p]) / (2 * A[p][q]);
				t = (th >= 0 ? 1 : -1) / (fabs(th) + sqrt(th * th + 1));
				c = 1 / sqrt(t * t + 1);
				s = t * c;
				for (int k = 0; k < 3; k++) {
					double akp = A[k][p], akq = A[k][q];
					A[k][p] = c * akp - s * akq;
					A[k][q] = s * akp + c * akq;
				}
				for (int k = 0; k < 3; k++) {
					double apk = A[p][k], aqk = A[q][k];
					A[p][k] = c * apk - s * aqk;
					A[q][k] = s * apk + c * aqk;
				}
				for (int k = 0; k < 3; k++) {
					double vkp = v[k][p], vkq = v[k][q];
					v[k][p] = c * vkp - s * vkq;
					v[k][q] = s * vkp + c * vkq;
				}
			}
	}
	for (int i = 0; i < 3; i++)
		w[i] = A[i][i];
}

/* Principal return: p sorted descending (tension positive). Returns 1 if changed. */
static int principal_return(double p[3], double G, double K, double phi, double c, double tc)
{
	double sn = sin(phi), cs = cos(phi);
	int changed = 0;

	for (int it = 0; it < 50; it++) {
		double f, ft;
		int hi = 0, lo = 2, done = 1;

		/* order may change after a return */
		for (int i = 0; i < 3; i++) {
			if (p[i] > p[hi])
				hi = i;
			if (p[i] < p[lo])
				lo = i;
		}
		if (hi == lo)
			lo = (hi + 1) % 3;
		f = (p[hi] - p[lo]) + (p[hi] + p[lo]) * sn - 2 * c * cs;
		if (f > 1e-9 * (fabs(c) + fabs(p[hi]) + fabs(p[lo]) + 1)) {
			/* flow g = p_hi - p_lo (no dilation): Δp = λ 2G (1, -1) */
			double lam = f / (4 * G);
			double mid = p[3 - hi - lo];

			p[hi] -= 2 * G * lam;
			p[lo] += 2 * G * lam;
			/* overshoot past the middle stress: an edge of the pyramid; share it */
			if (p[hi] < mid || p[lo] > mid) {
				double s = (p[hi] + mid) / 2;
				if (p[hi] < mid) {
					p[hi] = s;
					p[3 - hi - lo] = s;
				} else {
					s = (p[lo] + mid) / 2;
					p[lo] = s;
					p[3 - hi - lo] = s;
				}
			}
			changed = 1;
			done = 0;
		}
		ft = p[hi] - tc;
		if (ft > 1e-9 * (fabs(tc) + fabs(p[hi]) + 1)) {
			/* tension flow along the largest: Δp = λ (K + 4G/3, K - 2G/3, K - 2G/3) */
			double a1 = K + 4 * G / 3, a2 = K - 2 * G / 3, lam = ft / a1;

			for (int i = 0; i < 3; i++)
				p[i] -= lam * (i == hi ? a1 : a2);
			changed = 1;
			done = 0;
		}
		if (done)
			break;
	}
	return changed;
}

int tw_mc_return(double sig[6], double G, double K, double phi, double c, double t_cut)
{
	double w[3], v[3][3], p[3];

	tw_eig_sym3(sig, w, v);
	memcpy(p, w, sizeof(p));
	if (!principal_return(p, G, K, phi, c, t_cut))
		return 0;
	/* back to xyz: σ = V diag(p) Vᵀ */
	sig[0] = sig[1] = sig[2] = sig[3] = sig[4] = sig[5] = 0;
	for (int k = 0; k < 3; k++) {
		sig[0] += p[k] * v[0][k] * v[0][k];
		sig[1] += p[k] * v[1][k] * v[1][k];
		sig[2] += p[k] * v[2][k] * v[2][k];
		sig[3] += p[k] * v[1][k] * v[2][k];
		sig[4] += p[k] * v[0][k] * v[2][k];
		sig[5] += p[k] * v[0][k] * v[1][k];
	}
	return 1;
}
