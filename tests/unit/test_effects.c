/*
 * test_effects.c - every effect of twin/effects/ against what its physics says in closed form,
 * through the registry as the twin calls it: the standard linear solid's relaxation under a held
 * strain and its spectrum against the continuous box spectrum's, the bilinear softening of the
 * bond, the ice's expansion and latent heat, the gravel's contraction, a gauge's thermal output
 * and drift, a sensor's first-order lag, the film's coefficient; and the registry's own
 * promises (names, bounds around the defaults, hooks set).
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "tc_assert.h"
#include <gsl/gsl_sf_expint.h>
#include <math.h>
#include <string.h>

#include "../../twin/twin_effects.h"

static const double *defaults(const struct tc_effect_ops *o, double *p)
{
	for (int k = 0; k < o->nparam; k++)
		p[k] = o->param[k].def;
	return p;
}

static int param_index(const struct tc_effect_ops *o, const char *name)
{
	for (int k = 0; k < o->nparam; k++)
		if (strcmp(o->param[k].name, name) == 0)
			return k;
	fail_msg("%s has no parameter %s", o->name, name);
	return -1;
}

static void every_effect_is_registered_with_sane_parameters(void **state)
{
	static const char *const names[] = {"alpha_T",	  "bond_softening",	"film",
					    "gauge_drift", "gauge_thermal",	"gravel_contraction",
					    "pore_freeze", "relaxation",	"sensor_lag"};
	(void)state;
	for (size_t i = 0; i < TC_ARRAY_SIZE(names); i++) {
		const struct tc_effect_ops *o = tc_effect_find(names[i]);

		assert_non_null(o);
		assert_string_equal(o->name, names[i]);
		assert_true(o->hooks != 0);
		assert_true(o->nparam > 0 && o->nparam <= TC_EFFECT_MAX_PARAMS);
		assert_true(o->nfit >= 0 && o->nfit <= o->nparam);
		for (int k = 0; k < o->nparam; k++) {
			assert_true(o->param[k].lo < o->param[k].hi);
			assert_true(o->param[k].def >= o->param[k].lo);
			assert_true(o->param[k].def <= o->param[k].hi);
		}
	}
	assert_null(tc_effect_find("no_such_effect"));
	assert_non_null(strstr(tc_err_msg(), "relaxation"));
}

/* A zone held at a strain ε from t = 0: σ(t) = E ε ((1 − g) + g e^(−t/τ)) for the standard
 * linear solid; through the hook's eigenstrain, σ = E (ε − ε_v). */
static void relaxation_follows_the_standard_linear_solid(void **state)
{
	const struct tc_effect_ops *o = tc_effect_find("relaxation");
	double p[TC_EFFECT_MAX_PARAMS], st[6] = {0}, E = 7.5e9, eps = 100e-6, ev = 0;
	double tau;
	struct tc_zone_ctx z = {.E_Pa = 7.5e9, .nu = 0.25, .dt_s = 10, .state = st};

	(void)state;
	defaults(o, p);
	p[param_index(o, "g")] = 0.4;
	p[param_index(o, "log10_tau_s")] = 3.0;
	z.T_C = p[param_index(o, "Tref_C")]; /* at the reference: τ = 10^3 s */
	tau = 1000.0;
	for (int s = 0; s < 300; s++) {
		double d[6] = {0};

		memset(z.sig, 0, sizeof(z.sig));
		z.sig[0] = E * (eps - ev);
		o->stress_update(p, &z, d);
		ev += d[0];
	}
	/* after 3000 s; the explicit use of the last stress lags by at most one 10 s step */
	{
		double t = 3000, g = 0.4;
		double sig_exact = E * eps * ((1 - g) + g * exp(-t / tau));
		assert_near(E * (eps - ev), sig_exact, 0.01 * E * eps);
	}
	/* stable and exact at a held strain whatever the step: g 0.75, steps of 10 τ */
	{
		double st3[6] = {0}, ev3 = 0;
		struct tc_zone_ctx z3 = z;

		z3.state = st3;
		z3.dt_s = 10 * tau;
		p[param_index(o, "g")] = 0.75;
		for (int s = 0; s < 50; s++) {
			double d[6] = {0};

			memset(z3.sig, 0, sizeof(z3.sig));
			z3.sig[0] = E * (eps - ev3);
			o->stress_update(p, &z3, d);
			ev3 += d[0];
		}
		assert_near(E * (eps - ev3), 0.25 * E * eps, 1e-6 * E * eps);
		p[param_index(o, "g")] = 0.4;
	}
	/* colder: slower (Arrhenius), no relaxation at g = 0 */
	{
		double st2[6] = {0}, d[6] = {0};
		struct tc_zone_ctx z2 = z;

		z2.state = st2;
		z2.T_C -= 10;
		z2.sig[0] = E * eps;
		o->stress_update(p, &z2, d);
		assert_true(d[0] > 0 && d[0] < 1e-3 * eps);
		p[param_index(o, "g")] = 0;
		memset(st2, 0, sizeof(st2));
		o->stress_update(p, &z2, d);
		assert_near(d[0], 0, 1e-30);
	}
}

/* The spectrum: a zone held at ε, with `decades` w, relaxes as the continuous box spectrum of
 * relaxation times over w decades centred on τ does, in closed form (Tobolsky's box):
 * σ(t)/(E ε) = (1 − g) + g/(w ln 10) [E₁(t/τ_max) − E₁(t/τ_min)], E₁ from GSL; the effect's
 * discrete arms meet it within 1 % of g at every time from 10⁻² τ_min to 10² τ_max. At 10 °C
 * colder the whole spectrum is slower by the Arrhenius shift: the stress at t equals the
 * reference temperature's at t / a_T. */
static double held_stress_ratio(const struct tc_effect_ops *o, const double *p, double T_C,
				double dt, int nstep)
{
	double st[6 * 12] = {0}, E = 7.5e9, eps = 100e-6, ev = 0;
	struct tc_zone_ctx z = {.E_Pa = 7.5e9, .nu = 0.25, .dt_s = dt, .state = st, .T_C = T_C};

	assert_true(o->nstate <= (int)TC_ARRAY_SIZE(st));
	for (int s = 0; s < nstep; s++) {
		double d[6] = {0};

		memset(z.sig, 0, sizeof(z.sig));
		z.sig[0] = E * (eps - ev);
		o->stress_update(p, &z, d);
		ev += d[0];
	}
	return (eps - ev) / eps;
}

/* E₁(x), 0 where GSL would underflow (e^-x below 1e-300) */
static double expint_e1(double x)
{
	return x > 650 ? 0 : gsl_sf_expint_E1(x);
}

static void relaxation_spectrum_is_the_box_in_closed_form(void **state)
{
	const struct tc_effect_ops *o = tc_effect_find("relaxation");
	double p[TC_EFFECT_MAX_PARAMS], g = 0.7, tref = -10;
	const double widths[] = {1.0, 2.5, 4.0, 7.0, 11.0};

	(void)state;
	defaults(o, p);
	p[param_index(o, "g")] = g;
	p[param_index(o, "log10_tau_s")] = 3.0;
	p[param_index(o, "Tref_C")] = tref;
	for (size_t k = 0; k < TC_ARRAY_SIZE(widths); k++) {
		double w = widths[k], lmin = 3.0 - w / 2, lmax = 3.0 + w / 2;

		p[param_index(o, "decades")] = w;
		for (double lt = lmin - 2; lt <= lmax + 2; lt += 0.25) {
			double t = pow(10.0, lt);
			double box = (1 - g) + g / (w * log(10.0)) *
					       (expint_e1(t / pow(10.0, lmax)) -
						expint_e1(t / pow(10.0, lmin)));
			/* one step: exact at a held strain whatever its length */
			double got = held_stress_ratio(o, p, tref, t, 1);

			if (fabs(got - box) > 0.01 * g)
				fail_msg("decades %.1f, t 10^%.2f s: %.4f, the box %.4f", w,
					 lt, got, box);
		}
	}
	/* colder by 10 °C: the same curve at t / a_T (log10 a_T = Ea/(2.303 R)(1/T - 1/Tref)) */
	{
		double Ea = p[param_index(o, "Ea_kJ_mol")], Rg = 8.314462618e-3;
		double inv = 1 / (tref - 10 + 273.15) - 1 / (tref + 273.15);
		double la = Ea / (log(10.0) * Rg) * inv;
		double t = 1e4;

		p[param_index(o, "decades")] = 4.0;
		assert_true(la > 1.5 && la < 2.5); /* some two decades for 10 °C at 261 kJ/mol */
		assert_near(held_stress_ratio(o, p, tref - 10, t, 1),
			    held_stress_ratio(o, p, tref, t / pow(10.0, la), 1), 1e-9);
	}
	/* 0 decades is the standard linear solid above: one arm of time τ */
	p[param_index(o, "decades")] = 0;
	assert_near(held_stress_ratio(o, p, tref, 1000, 1), (1 - g) + g * exp(-1.0), 1e-12);
}

static void bond_softening_is_bilinear_and_irreversible(void **state)
{
	const struct tc_effect_ops *o = tc_effect_find("bond_softening");
	double p[TC_EFFECT_MAX_PARAMS];
	struct tc_bond_ctx b;

	(void)state;
	defaults(o, p);
	p[param_index(o, "log10_kept")] = -2;
	p[param_index(o, "onset_um")] = 1.0;
	b = (struct tc_bond_ctx){.max_shear_m = 0.5e-6, .ks_scale = 1, .kn_scale = 1,
				 .strength_scale = 1};
	o->interlayer(p, &b);
	assert_near(b.ks_scale, 1, 1e-12); /* below the onset: intact */
	b = (struct tc_bond_ctx){.max_shear_m = 1.5e-6, .ks_scale = 1, .kn_scale = 1,
				 .strength_scale = 1};
	o->interlayer(p, &b);
	assert_near(b.ks_scale, 1 - 0.99 * 0.5, 1e-12); /* half way down */
	b = (struct tc_bond_ctx){.shear_disp_m = 0, .max_shear_m = 5e-6, .ks_scale = 1,
				 .kn_scale = 1, .strength_scale = 1};
	o->interlayer(p, &b);
	assert_near(b.ks_scale, 0.01, 1e-12); /* softened, and stays so unloaded */
	assert_near(b.kn_scale, 1, 1e-12);
}

static void pore_water_expands_and_releases_latent_heat_below_freezing(void **state)
{
	const struct tc_effect_ops *o = tc_effect_find("pore_freeze");
	double p[TC_EFFECT_MAX_PARAMS], heat = 0;

	(void)state;
	defaults(o, p);
	p[param_index(o, "water")] = 0.03;
	p[param_index(o, "expansion")] = 0.2;
	p[param_index(o, "Tf_C")] = -0.5;
	assert_near(o->gravel_strain(p, 5, 10, 0), 0, 1e-12);
	/* all frozen: 9 % of 3 % of the volume, a fifth of it kept, a third per direction */
	assert_near(o->gravel_strain(p, -30, 10, 0), 1e6 * 0.09 * 0.03 * 0.2 / 3, 0.01);
	/* the latent heat over the freezing is L ρ_w w: 334 kJ/kg × 1000 kg/m³ × 0.03 */
	for (double T = 1; T > -40; T -= 0.001)
		heat += o->gravel_heat(p, T) * 0.001;
	assert_near(heat, 334e3 * 1000 * 0.03, 0.002 * 334e3 * 1000 * 0.03);
	assert_near(o->gravel_heat(p, 2), 0, 1e-12);
}

static void gravel_contracts_at_its_coefficient(void **state)
{
	const struct tc_effect_ops *o = tc_effect_find("gravel_contraction");
	double p[TC_EFFECT_MAX_PARAMS];

	(void)state;
	defaults(o, p);
	p[0] = 6.8;
	assert_near(o->gravel_strain(p, -20, 10, 0), -6.8 * 30, 1e-9);
}

static double measured(const char *name, const char *param, double v, struct tc_reading_ctx r)
{
	const struct tc_effect_ops *o = tc_effect_find(name);
	double p[TC_EFFECT_MAX_PARAMS];

	defaults(o, p);
	p[param_index(o, param)] = v;
	o->measured(p, &r);
	return r.value;
}

static void gauges_add_thermal_output_and_drift(void **state)
{
	struct tc_reading_ctx r = {.is_strain = 1, .channel = 2, .t_s = 7200, .T_C = -20,
				   .T0_C = 10, .value = -1000};

	(void)state;
	/* e = β ΔT: −2.5 µε/°C over −30 °C reads +75 µε more */
	assert_near(measured("gauge_thermal", "beta_ue_C", -2.5, r), -1000 + 75, 1e-9);
	/* drift of channel 2 at 3 µε/h, two hours in */
	assert_near(measured("gauge_drift", "rate_2", 3.0, r), -1000 + 6, 1e-9);
	assert_near(measured("gauge_drift", "rate_1", 3.0, r), -1000, 1e-9);
	r.is_strain = 0;
	r.value = 5;
	assert_near(measured("gauge_thermal", "beta_ue_C", -2.5, r), 5, 1e-12);
}

static void a_sensor_lags_as_a_first_order_system(void **state)
{
	const struct tc_effect_ops *o = tc_effect_find("sensor_lag");
	double p[TC_EFFECT_MAX_PARAMS], st[4] = {0}, v = 0, tau = 120, rate = -10.0 / 3600;

	(void)state;
	defaults(o, p);
	p[param_index(o, "tau_s")] = tau;
	/* a ramp of −10 °C/h: after many τ the sensor reads rate × τ behind */
	for (int i = 0; i <= 3600; i++) {
		struct tc_reading_ctx r = {.is_strain = 0, .t_s = i, .dt_s = i ? 1 : 0,
					   .T_C = rate * i, .T0_C = 0, .value = rate * i,
					   .state = st};
		o->measured(p, &r);
		v = r.value - rate * i;
	}
	assert_near(v, -rate * tau, 0.01);
}

static void the_film_sets_the_exposed_faces_coefficient(void **state)
{
	const struct tc_effect_ops *o = tc_effect_find("film");
	double p[TC_EFFECT_MAX_PARAMS];
	struct tc_thermal_bc bc = {{INFINITY, INFINITY, 50}};

	(void)state;
	defaults(o, p);
	p[0] = 60; /* m²·K/kW: h = 1000/60 W/(m²·K) */
	o->boundary(p, &bc);
	assert_near(bc.h_W_m2K[TC_FACE_EXPOSED], 1000.0 / 60, 1e-9);
	assert_near(bc.h_W_m2K[TC_FACE_MOULD], 50, 1e-12);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(every_effect_is_registered_with_sane_parameters),
		cmocka_unit_test(relaxation_follows_the_standard_linear_solid),
		cmocka_unit_test(relaxation_spectrum_is_the_box_in_closed_form),
		cmocka_unit_test(bond_softening_is_bilinear_and_irreversible),
		cmocka_unit_test(pore_water_expands_and_releases_latent_heat_below_freezing),
		cmocka_unit_test(gravel_contracts_at_its_coefficient),
		cmocka_unit_test(gauges_add_thermal_output_and_drift),
		cmocka_unit_test(a_sensor_lags_as_a_first_order_system),
		cmocka_unit_test(the_film_sets_the_exposed_faces_coefficient),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
