/*
 * twin_sparse.c - sparse symmetric positive definite solves for the twin's quasi-static
 * mechanics, with CHOLMOD (SuiteSparse): a matrix is assembled once from triplets, analysed and
 * factored once (supernodal), and then solved many times (one solve per equilibrium iteration);
 * changes of diagonal values (supports coming into or out of contact) are a low-rank update of
 * the factor, kept simplicial for that, and a copy of it as factored to go back to exactly.
 */
#include "twin_internal.h"

#include <dlfcn.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

/* OpenBLAS starts one thread per core; the twin runs its specimens on its own threads, so
 * each BLAS call stays on its caller's thread. Once per process (the specimens are built on
 * two threads at once: blas_once). */
static pthread_once_t blas_once = PTHREAD_ONCE_INIT;
static pthread_mutex_t analyse_lock = PTHREAD_MUTEX_INITIALIZER;

static void blas_one_thread(void)
{
	void (*set)(int);

	*(void **)&set = dlsym(RTLD_DEFAULT, "openblas_set_num_threads");
	if (set)
		set(1);
	*(void **)&set = dlsym(RTLD_DEFAULT, "omp_set_num_threads");
	if (set)
		set(1);
}

/*
 * The orderings the analysis tries, keeping the one of the fewest flops: AMD, METIS, and
 * nested dissection down to parts of 4 without CAMD on them. CHOLMOD's default tries METIS only
 * where AMD's factor is dense; for the composite (beam on the gravel block, 4872 equations) the
 * last gives a factor of 0.90 M entries against AMD's 1.01 M, and mc's solves, nearly all its
 * time, scale with it: the −20 °C program's mechanics 1.39 s against 1.69 s.
 */
static void choose_orderings(cholmod_common *cm)
{
	cm->nmethods = 3;
	cm->method[0].ordering = CHOLMOD_AMD;
	cm->method[1].ordering = CHOLMOD_METIS;
	cm->method[2].ordering = CHOLMOD_NESDIS;
	cm->method[2].nd_small = 4;
	cm->method[2].nd_camd = 0;
}

/* CHOLMOD's analysis of A, one at a time: METIS keeps its random state in a global, which it
 * seeds at each call; two at once (the specimens are built on two threads) drew from each
 * other's and ordered the composite differently from one run to the next (a factor of 899 103
 * or 899 401 entries, not 901 027), and the twin's answers with it. */
static cholmod_factor *analyse(struct tw_sparse *s)
{
	cholmod_factor *L;

	pthread_mutex_lock(&analyse_lock);
	L = cholmod_analyze(s->A, &s->cm);
	pthread_mutex_unlock(&analyse_lock);
	return L;
}

int tw_trip_add(struct tw_trip *t, int r, int c, double v)
{
	if (t->n == t->cap) {
		size_t cap = t->cap ? t->cap * 2 : 4096;
		int *nr = realloc(t->r, cap * sizeof(int)), *nc;
		double *nv;

		if (!nr)
			return -ENOMEM;
		t->r = nr;
		nc = realloc(t->c, cap * sizeof(int));
		if (!nc)
			return -ENOMEM;
		t->c = nc;
		nv = realloc(t->v, cap * sizeof(double));
		if (!nv)
			return -ENOMEM;
		t->v = nv;
		t->cap = cap;
	}
	if (r > c) {
		int s = r;
		r = c;
		c = s;
	}
	t->r[t->n] = r;
	t->c[t->n] = c;
	t->v[t->n] = v;
	t->n++;
	return 0;
}

void tw_trip_free(struct tw_trip *t)
{
	free(t->r);
	free(t->c);
	free(t->v);
	memset(t, 0, sizeof(*t));
}

int tw_sp_init(struct tw_sparse *s)
{
	memset(s, 0, sizeof(*s));
	pthread_once(&blas_once, blas_one_thread);
	if (!cholmod_start(&s->cm))
		return tc_err(-ENOMEM, "twin: cannot start CHOLMOD");
	s->cm.print = 0;
	s->cm.error_handler = NULL;
	s->started = 1;
	return 0;
}

int tw_sp_build(struct tw_sparse *s, int n, const int *r, const int *c, const double *v, size_t nz)
{
	cholmod_triplet *T = cholmod_allocate_triplet((size_t)n, (size_t)n, nz, 1, CHOLMOD_REAL,
						      &s->cm);

	if (!T)
		return tc_err(-ENOMEM, "twin: out of memory for a %d-equation system", n);
	memcpy(T->i, r, nz * sizeof(int));
	memcpy(T->j, c, nz * sizeof(int));
	memcpy(T->x, v, nz * sizeof(double));
	T->nnz = nz;
	if (s->A)
		cholmod_free_sparse(&s->A, &s->cm);
	s->A = cholmod_triplet_to_sparse(T, nz, &s->cm);
	cholmod_free_triplet(&T, &s->cm);
	if (!s->A)
		return tc_err(-ENOMEM, "twin: out of memory for a %d-equation system", n);
	s->n = n;
	if (s->L)
		cholmod_free_factor(&s->L, &s->cm);
	choose_orderings(&s->cm);
	s->L = analyse(s);
	if (!s->L)
		return tc_err(-ENOMEM, "twin: cannot analyse a %d-equation system", n);
	if (getenv("TCRIG_TWIN_DEBUG"))
		fprintf(stderr, "twin: sparse system: %d equations, %zu entries, factor %.0f entries, "
				"%.2g flops, ordering %d\n",
			n, (size_t)cholmod_nnz(s->A, &s->cm), s->cm.lnz, s->cm.fl,
			s->cm.selected);
	return 0;
}

double *tw_sp_diag(struct tw_sparse *s, int j)
{
	const int *p = s->A->p, *i = s->A->i;
	double *x = s->A->x;

	for (int k = p[j]; k < p[j + 1]; k++)
		if (i[k] == j)
			return &x[k];
	return NULL;
}

/* The snapshot tw_sp_restore goes back to: copies of the factor and the matrix's values. */
static int keep_factored(struct tw_sparse *s)
{
	size_t nz = cholmod_nnz(s->A, &s->cm);

	if (s->L0)
		cholmod_free_factor(&s->L0, &s->cm);
	free(s->Ax0);
	s->L0 = cholmod_copy_factor(s->L, &s->cm);
	s->Ax0 = malloc(nz * sizeof(double));
	if (!s->L0 || !s->Ax0)
		return tc_err(-ENOMEM, "twin: out of memory keeping a factor");
	memcpy(s->Ax0, s->A->x, nz * sizeof(double));
	s->updated = 0;
	return 0;
}

int tw_sp_factor(struct tw_sparse *s)
{
	if (s->converted) {
		/* a simplicial factor from a previous factorisation: back to the supernodal
		 * analysis, whose factorisation is the fast one */
		cholmod_free_factor(&s->L, &s->cm);
		s->L = analyse(s);
		s->converted = 0;
		if (!s->L)
			return tc_err(-ENOMEM, "twin: cannot analyse a %d-equation system", s->n);
	}
	if (!cholmod_factorize(s->A, s->L, &s->cm) || s->cm.status != CHOLMOD_OK)
		return tc_err(-EDOM, "twin: the stiffness matrix is not positive definite (a part "
				     "of the model is not held: status %d)",
			      s->cm.status);
	/* a factor that tw_sp_diag_update modifies: simplicial LDLᵀ, converted from the supernodal
	 * factorisation (six times faster than a simplicial one here; its solves are the faster) */
	if (s->simplicial) {
		if (!cholmod_change_factor(CHOLMOD_REAL, 0, 0, 1, 1, s->L, &s->cm))
			return tc_err(-ENOMEM, "twin: out of memory converting a factor");
		s->converted = 1;
		return keep_factored(s);
	}
	return 0;
}

int tw_sp_restore(struct tw_sparse *s)
{
	cholmod_factor *L;

	/* nothing to go back from: the diagonal's changes (tw_sp_diag) come with an update */
	if (!s->L0 || !s->updated)
		return 0;
	L = cholmod_copy_factor(s->L0, &s->cm);
	if (!L)
		return tc_err(-ENOMEM, "twin: out of memory restoring a factor");
	cholmod_free_factor(&s->L, &s->cm);
	s->L = L;
	memcpy(s->A->x, s->Ax0, cholmod_nnz(s->A, &s->cm) * sizeof(double));
	s->updated = 0;
	return 0;
}

int tw_sp_solve(struct tw_sparse *s, const double *b, double *x)
{
	if (!s->B) {
		s->B = cholmod_zeros((size_t)s->n, 1, CHOLMOD_REAL, &s->cm);
		if (!s->B)
			return tc_err(-ENOMEM, "twin: out of memory");
	}
	memcpy(s->B->x, b, (size_t)s->n * sizeof(double));
	if (!cholmod_solve2(CHOLMOD_A, s->L, s->B, NULL, &s->X, NULL, &s->Y, &s->E, &s->cm))
		return tc_err(-EDOM, "twin: solve failed");
	memcpy(x, s->X->x, (size_t)s->n * sizeof(double));
	return 0;
}

int tw_sp_subset(struct tw_sparse *s, const int *rows, int nrows)
{
	if (s->Bset)
		cholmod_free_sparse(&s->Bset, &s->cm);
	s->Bset = cholmod_allocate_sparse((size_t)s->n, 1, (size_t)nrows, 1, 1, 0, CHOLMOD_PATTERN,
					  &s->cm);
	if (!s->Bset)
		return tc_err(-ENOMEM, "twin: out of memory");
	memcpy(s->Bset->i, rows, (size_t)nrows * sizeof(int));
	((int *)s->Bset->p)[0] = 0;
	((int *)s->Bset->p)[1] = nrows;
	return 0;
}

int tw_sp_solve_subset(struct tw_sparse *s, const double *b, double *x)
{
	const int *xi;
	const double *xs;
	int nx;

	if (!s->Bset || s->L->is_super)
		return tw_sp_solve(s, b, x);
	if (!s->B) {
		s->B = cholmod_zeros((size_t)s->n, 1, CHOLMOD_REAL, &s->cm);
		if (!s->B)
			return tc_err(-ENOMEM, "twin: out of memory");
	}
	memcpy(s->B->x, b, (size_t)s->n * sizeof(double));
	if (!cholmod_solve2(CHOLMOD_A, s->L, s->B, s->Bset, &s->Xs, &s->Xset, &s->Ys, &s->Es,
			    &s->cm))
		return tc_err(-EDOM, "twin: solve failed");
	xi = s->Xset->i;
	nx = ((const int *)s->Xset->p)[1];
	xs = s->Xs->x;
	for (int k = 0; k < nx; k++)
		x[xi[k]] = xs[xi[k]];
	return 0;
}

/* s->iperm: the factor's row of each equation (made at the first update) */
static int ensure_iperm(struct tw_sparse *s)
{
	const int *P = s->L->Perm;

	if (s->iperm)
		return 0;
	s->iperm = malloc((size_t)s->n * sizeof(int));
	if (!s->iperm)
		return tc_err(-ENOMEM, "twin: out of memory");
	for (int k = 0; k < s->n; k++)
		s->iperm[P ? P[k] : k] = k;
	return 0;
}

int tw_sp_diag_update(struct tw_sparse *s, const int *j, int m, double k)
{
	cholmod_sparse *C;
	int ok;

	if (m <= 0)
		return 0;
	if (ensure_iperm(s) < 0)
		return -ENOMEM;
	/* C: one column e_j·√|k| per equation, in the factor's permuted order; CHOLMOD applies
	 * them in one call */
	C = cholmod_allocate_sparse((size_t)s->n, (size_t)m, (size_t)m, 1, 1, 0, CHOLMOD_REAL,
				    &s->cm);
	if (!C)
		return tc_err(-ENOMEM, "twin: out of memory");
	for (int c = 0; c < m; c++) {
		((int *)C->p)[c] = c;
		((int *)C->i)[c] = s->iperm[j[c]];
		((double *)C->x)[c] = sqrt(fabs(k));
	}
	((int *)C->p)[m] = m;
	s->updated = 1;
	ok = cholmod_updown(k > 0, C, s->L, &s->cm);
	cholmod_free_sparse(&C, &s->cm);
	if (!ok)
		return tc_err(-EDOM, "twin: factor update failed");
	return 0;
}

void tw_sp_matvec(const struct tw_sparse *s, const double *x, double *y)
{
	const int *p = s->A->p, *ri = s->A->i;
	const double *a = s->A->x;

	memset(y, 0, (size_t)s->n * sizeof(double));
	for (int j = 0; j < s->n; j++) {
		double xj = x[j], acc = 0;

		for (int k = p[j]; k < p[j + 1]; k++) {
			int i = ri[k];

			if (i == j) {
				acc += a[k] * xj;
			} else {
				acc += a[k] * x[i];
				y[i] += a[k] * xj;
			}
		}
		y[j] += acc;
	}
}

void tw_sp_free(struct tw_sparse *s)
{
	if (!s->started)
		return;
	cholmod_free_sparse(&s->A, &s->cm);
	cholmod_free_factor(&s->L, &s->cm);
	cholmod_free_factor(&s->L0, &s->cm);
	free(s->Ax0);
	s->Ax0 = NULL;
	cholmod_free_dense(&s->X, &s->cm);
	cholmod_free_dense(&s->B, &s->cm);
	cholmod_free_dense(&s->Y, &s->cm);
	cholmod_free_dense(&s->E, &s->cm);
	cholmod_free_dense(&s->Xs, &s->cm);
	cholmod_free_dense(&s->Ys, &s->cm);
	cholmod_free_dense(&s->Es, &s->cm);
	cholmod_free_sparse(&s->Bset, &s->cm);
	cholmod_free_sparse(&s->Xset, &s->cm);
	cholmod_finish(&s->cm);
	free(s->iperm);
	s->iperm = NULL;
	s->started = 0;
}
