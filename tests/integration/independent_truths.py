"""Hidden physics written into a recorded session after the fact, in forms the twin's effect files
do not have: the truths of the diagnosis's independent tests (issue 22).

A diagnosis that finds what its own effect file planted proves little: the candidate's shape is
then exactly the truth's. Every generator here starts from a session the twin simulated without
the effect (the clean run: the twin's own physics, its noise, its chamber history) and adds the
effect's signature to the recorded channels with code that shares nothing with twin/effects/:

- another model of the mechanism: the composite as a beam on two springs (plane sections, one
  spring at its bottom face for the coat, gravel and mould, one holding it from curling) instead
  of the twin's 3-D finite differences; the free beam's curl under its own weight in beam theory;
  a 1-D slab through the height instead of the twin's 3-D heat conduction;
- another constitutive law: a stretched-exponential (KWW) relaxation with a WLF shift instead
  of Prony arms with an Arrhenius shift; a restraint whose stiffness falls exponentially with
  the force it carried instead of a bilinear slip law per bond; a power-law freezing curve
  instead of an exponential one; a temperature-dependent gravel coefficient; a film coefficient
  that follows natural convection; a two-stage sensor; a gauge's thermal output as the cubic a
  maker's data sheet gives; a drift that settles as the square root of time; a contraction
  coefficient linear in temperature instead of a smoothed glass transition;
- driven by what the session recorded (its temperatures and the free beams' strains), not by the
  twin's internal fields.

The beam on springs (beam_on_spring). The composite's beam strains as a + b z through its depth;
its free strain th_a + th_b z is the free beam's, read off its two gauges; a spring k at its
bottom face pulls it toward the gravel's own strain (less the interface's slip), a spring kb
holds it from curling. k and kb are the two numbers a generator takes from the clean session:
those that make the model meet its two composite gauges best. What a generator adds to the
composite's gauges is the model with the effect minus the model without it, so the twin's clean
response stays as it was and only the effect's change is the generator's.

Everything here is numpy, by the test's own hand; nothing is imported from tcrig.
"""
import math

import h5py
import numpy as np

STRAIN = ("free-1/5", "free-3/5", "composite-1/5", "composite-3/5", "reference-1/2")
PARTNER_FREE = {"composite-1/5": "free-1/5", "composite-3/5": "free-3/5"}
GAUGE_SENSOR = {"free-1/5": "T-free", "free-3/5": "T-free", "composite-1/5": "T-composite",
                "composite-3/5": "T-composite", "reference-1/2": "T-free"}
DEPTH = {"free-1/5": 0.2, "free-3/5": 0.6, "composite-1/5": 0.2, "composite-3/5": 0.6,
         "reference-1/2": 0.5}
T_COOL_S = 3 * 3600.0       # the program: 3 h at +10 °C, then -10 °C/h
RAMP_C_PER_S = -10.0 / 3600.0
BEAM_L_M, BEAM_B_M, BEAM_H_M = 0.260, 0.100, 0.050   # the big beams (twin.conf beam_mm)
ASPHALT_DIFFUSIVITY = 1.36 / (2400.0 * 1080.0)   # SMA13: k / (rho c), m²/s
ASPHALT_RHO_C = 2400.0 * 1080.0


def smooth(v, width):
    """A centred moving average over `width` samples, the ends averaged over what there is:
    the recorded drivers without their scan-to-scan noise."""
    k = np.ones(width)
    num = np.convolve(v, k, mode="same")
    den = np.convolve(np.ones_like(v), k, mode="same")
    return num / den


class Session:
    """A session's recorded channels, to be changed in place and written back."""

    def __init__(self, path):
        self.path = path
        with h5py.File(path, "r") as f:
            self.t = f["acq/time"][:].astype(float)
            self.v = f["acq/values"][:].astype(float)
            self.names = [c.decode() if isinstance(c, bytes) else c
                          for c in f["acq/channels"]["name"]]
            self.final_C = float(f.attrs["final_C"])
        self.dt = float(np.median(np.diff(self.t)))
        self.clean = self.v.copy()
        self.width = max(3, int(round(120.0 / self.dt)) | 1)  # 2 minutes

    def col(self, name, clean=True):
        return (self.clean if clean else self.v)[:, self.names.index(name)]

    def add(self, name, delta):
        self.v[:, self.names.index(name)] += delta

    def smooth_clean(self, name):
        return smooth(self.col(name), self.width)

    def T0(self, name):
        """A channel's clean value over the initial hold (its zero, as the diagnosis takes it)."""
        c = self.col(name)
        return float(np.mean(c[self.t < T_COOL_S]))

    def ramp_end_s(self):
        return T_COOL_S + (10.0 - self.final_C) / 10.0 * 3600.0

    def restraint(self, gauge):
        """R at a composite gauge, from the clean session: the least-squares slope of its strain
        against the free beam's at the same depth, where the free beam has contracted."""
        c = self.col(gauge) - self.T0(gauge)
        fr = self.col(PARTNER_FREE[gauge]) - self.T0(PARTNER_FREE[gauge])
        sel = np.abs(fr) > 50.0
        return 1.0 - float(np.dot(c[sel], fr[sel]) / np.dot(fr[sel], fr[sel]))

    def write(self):
        with h5py.File(self.path, "r+") as f:
            f["acq/values"][...] = self.v


# ---- the lumped composite -----------------------------------------------------------------------

def kww_prony(beta, n=14, decades=(-4.0, 3.0)):
    """A Prony series (weights, times in units of tau) for the stretched exponential
    exp(-(t/tau)^beta), by non-negative least squares on a log-spaced time grid: the generator's
    own discretisation of a kernel the effect files do not have."""
    taus = np.logspace(decades[0], decades[1], n)
    x = np.logspace(decades[0] - 1, decades[1] + 1, 400)
    A = np.exp(-x[:, None] / taus[None, :])
    y = np.exp(-x ** beta)
    w = np.linalg.lstsq(A, y, rcond=None)[0]
    for _ in range(50):  # projected: no negative weight
        w = np.clip(w, 0, None)
        active = w > 0
        w2 = np.zeros_like(w)
        w2[active] = np.linalg.lstsq(A[:, active], y, rcond=None)[0]
        if np.all(w2 >= 0):
            w = w2
            break
        w = w2
    w = np.clip(w, 0, None)
    return w / w.sum(), taus


def wlf_shift(T, Tref, C1=19.0, C2=92.0):
    """log10 a_T by Williams-Landel-Ferry (the effect files shift by Arrhenius)."""
    return -C1 * (T - Tref) / (C2 + T - Tref)


def beam_on_spring(t, th_a, th_b, k, kb, *, relax=None, eps_g=None, creep=None, damage=None):
    """The composite's beam as a beam on a spring: plane sections, eps(z) = a + b z with z the
    depth from mid-height over the height (the bottom face at z = +1/2), its free strain
    th_a + th_b z (µε), restrained at its bottom face by a spring k (of the asphalt's axial
    stiffness) standing for the tack coat's shear, the gravel and the mould, and held from
    curling by a spring kb (the gravel bearing the beam as a foundation). It minimises
        1/2 (a - th_a)² + 1/24 (b - th_b)² + 1/2 k (a + b/2 - eps_g - s)² + 1/2 kb b²
    each step, the asphalt's two terms through its relaxation modulus when relax is given.
    Returns a, b (µε) at the times t.

    relax: (g, tau_s, beta, Tref, T) - E = 1 - g (1 - KWW) in reduced time (WLF at T);
    eps_g: the gravel's free strain (µε) the spring pulls toward;
    creep: (tau_s, Tref, T) - a Maxwell interface: ds/dt = F / (k tau), tau WLF-shifted;
    damage: (F0, kept) - the spring falls to k (kept + (1 - kept) exp(-x)),
            x = max(0, |F|max / F0 - 1), F the spring's force."""
    n = len(t)
    A_out, B_out = np.zeros(n), np.zeros(n)
    if relax is not None:
        g, tau, beta, Tref, T = relax
        w, tn = kww_prony(beta)
        taus, garm = tn * tau, g * w
    else:
        taus, garm = np.zeros(0), np.zeros(0)
    Einf = 1.0 - garm.sum()
    hN, hM = np.zeros(len(taus)), np.zeros(len(taus))
    eg = eps_g if eps_g is not None else np.zeros(n)
    s_slip, Fmax = 0.0, 0.0
    eN_prev = eM_prev = 0.0
    for i in range(n):
        dt = t[i] - t[i - 1] if i else 0.0
        if len(taus) and i:
            dxi = dt / 10.0 ** wlf_shift(T[i], Tref)
            x = dxi / taus
            aa = np.exp(-x)
            bb = np.where(x > 1e-12, (1 - aa) / np.maximum(x, 1e-300), 1.0)
            E = Einf + np.dot(garm, bb)              # the step's tangent modulus
            histN = aa * hN
            histM = aa * hM
            BN = histN.sum() - np.dot(garm, bb) * eN_prev
            BM = histM.sum() - np.dot(garm, bb) * eM_prev
        else:
            E, BN, BM = 1.0, 0.0, 0.0
        kk = k
        if damage is not None:
            F0, kept = damage
            kk = k * (kept + (1.0 - kept) * math.exp(-max(0.0, Fmax / F0 - 1.0)))
        C = kk
        if creep is not None and i:
            tc = creep[0] * 10.0 ** wlf_shift(creep[2][i], creep[1])
            C = kk / (1.0 + dt / tc)
        # stationary: E (a - th_a) + BN + C (a + b/2 - eg - s) = 0
        #             E (b - th_b)/12 + BM/12 + C/2 (a + b/2 - eg - s) + kb b = 0
        M = np.array([[E + C, C / 2], [C / 2, E / 12 + C / 4 + kb]])
        r = np.array([E * th_a[i] - BN + C * (eg[i] + s_slip),
                      E * th_b[i] / 12 - BM / 12 + C / 2 * (eg[i] + s_slip)])
        a_, b_ = np.linalg.solve(M, r)
        F = C * (a_ + b_ / 2 - eg[i] - s_slip)
        if creep is not None and i:
            s_slip += dt * F / (kk * tc)
        Fmax = max(Fmax, abs(F))
        if len(taus):
            eN, eM = a_ - th_a[i], b_ - th_b[i]
            if i:
                hN = histN + garm * bb * (eN - eN_prev)
                hM = histM + garm * bb * (eM - eM_prev)
            else:
                hN, hM = garm * eN, garm * eM
            eN_prev, eM_prev = eN, eM
        A_out[i], B_out[i] = a_, b_
    return A_out, B_out


def free_profile(sess):
    """The free strain through the depth, th_a + th_b z, from the free beam's two gauges
    (smoothed, from their zero)."""
    f1 = sess.smooth_clean("free-1/5") - sess.T0("free-1/5")
    f3 = sess.smooth_clean("free-3/5") - sess.T0("free-3/5")
    z1, z3 = 0.2 - 0.5, 0.6 - 0.5
    th_b = (f3 - f1) / (z3 - z1)
    return f1 - th_b * z1, th_b


def springs_of(sess):
    """The springs (k, kb) that make the beam on a spring meet the clean session's two composite
    gauges best (least squares on a grid in log k, log kb): the two numbers the generator takes
    from the clean run."""
    th_a, th_b = free_profile(sess)
    c1 = sess.smooth_clean("composite-1/5") - sess.T0("composite-1/5")
    c3 = sess.smooth_clean("composite-3/5") - sess.T0("composite-3/5")
    best = None
    for lk in np.linspace(-4, 1, 101):
        for lkb in np.linspace(-5, 1, 121):
            k, kb = 10.0 ** lk, 10.0 ** lkb
            # elastic and static: the same solve at every time, in closed form
            Minv = np.linalg.inv(np.array([[1 + k, k / 2], [k / 2, 1 / 12 + k / 4 + kb]]))
            a = Minv[0, 0] * th_a + Minv[0, 1] * th_b / 12
            b = Minv[1, 0] * th_a + Minv[1, 1] * th_b / 12
            err = np.sum((a - 0.3 * b - c1) ** 2 + (a + 0.1 * b - c3) ** 2)
            if best is None or err < best[0]:
                best = (err, k, kb)
    return best[1], best[2]


def composite_change(sess, **kw):
    """{gauge: added µε} of the beam on a spring with the effect against without it."""
    th_a, th_b = free_profile(sess)
    k, kb = springs_of(sess)
    kwg = {name: (v(k, kb) if callable(v) else v) for name, v in kw.items()}
    a0, b0 = beam_on_spring(sess.t, th_a, th_b, k, kb)
    a1, b1 = beam_on_spring(sess.t, th_a, th_b, k, kb, **kwg)
    return {"composite-1/5": (a1 - a0) - 0.3 * (b1 - b0),
            "composite-3/5": (a1 - a0) + 0.1 * (b1 - b0)}


# ---- the generators ------------------------------------------------------------------------------
# Each takes a Session and its parameters, changes the recorded values, and says in its docstring
# what makes it independent of the effect file of the same mechanism.

def bending_creep(t, m, T, relax):
    """The curvature of a beam under a bending moment m(t) = M / (E0 I) (1/m) whose asphalt
    relaxes as beam_on_spring's relax (g, tau, beta, Tref) at the temperature T: the Volterra
    equation m = E_inf kappa + sum_j h_j, h_j the arms' stresses, stepped as there."""
    g, tau, beta, Tref = relax
    w, tn = kww_prony(beta)
    taus, garm = tn * tau, g * w
    Einf = 1.0 - garm.sum()
    h = np.zeros(len(taus))
    kappa = np.zeros(len(t))
    kappa[0] = m[0]
    h[:] = garm * m[0]
    for i in range(1, len(t)):
        dxi = (t[i] - t[i - 1]) / 10.0 ** wlf_shift(T[i], Tref)
        x = dxi / taus
        a = np.exp(-x)
        b = np.where(x > 1e-12, (1 - a) / np.maximum(x, 1e-300), 1.0)
        hist = a * h
        A = Einf + np.dot(garm, b)
        k = (m[i] - hist.sum() + np.dot(garm, b) * kappa[i - 1]) / A
        h = hist + garm * b * (k - kappa[i - 1])
        kappa[i] = k
    return kappa


SELF_WEIGHT_N_M = 2400.0 * 9.81 * 0.100 * 0.050   # a big beam's weight per length
ASPHALT_E_PA = 7500e6                              # SMA13, -10 °C (materials/SMA13.conf)


def free_beam_curl_creep(sess, relax):
    """What relaxing does to a free beam: its coefficient differs through the depth (the gauges
    at 1/5 and 3/5 disagree), so cooling curls it; on its flat frictionless base a beam curled
    ends-up rests on its middle and its ends hang under their own weight, a hogging moment of
    up to w L² / 8 at mid-length where the gauges are (w L² / 8 once the curl exceeds the
    curvature that moment makes, in proportion below). The asphalt creeps under it: the gauges
    change by (kappa - kappa_elastic) z. Its own model: beam theory and a measured curl; the
    twin has none of this written down (it is in its 3-D contact with the base)."""
    fr1 = sess.smooth_clean("free-1/5") - sess.T0("free-1/5")
    fr3 = sess.smooth_clean("free-3/5") - sess.T0("free-3/5")
    curl = (fr3 - fr1) * 1e-6 / (0.4 * BEAM_H_M)        # > 0: the top contracts more
    I = BEAM_B_M * BEAM_H_M ** 3 / 12.0
    m_max = SELF_WEIGHT_N_M * BEAM_L_M ** 2 / 8.0 / (ASPHALT_E_PA * I)
    m = np.sign(curl) * m_max * np.minimum(1.0, np.abs(curl) / m_max)
    T = sess.smooth_clean("T-free")
    kappa = bending_creep(sess.t, m, T, relax)
    for gauge in ("free-1/5", "free-3/5"):
        z = (0.5 - DEPTH[gauge]) * BEAM_H_M                # above the centroid
        sess.add(gauge, 1e6 * (kappa - m) * z)


def relaxation_kww(sess, g=0.4, tau_s=2000.0, beta=0.45, Tref=-10.0):
    """The asphalt relaxing: a stretched exponential E(t) = E0 [1 - g (1 - exp(-(t/tau)^beta))],
    shifted in time by WLF (C1 19, C2 92) (relaxation.c: Prony arms with an Arrhenius shift, in
    every FD zone of the 3-D twin). Two parts, each in a model of its own: the restraint, in the
    lumped composite at the composite's recorded temperature; and the free beam's curl under
    its own weight (free_beam_curl_creep)."""
    T = sess.smooth_clean("T-composite")
    for gauge, d in composite_change(sess, relax=(g, tau_s, beta, Tref, T)).items():
        sess.add(gauge, d)
    free_beam_curl_creep(sess, (g, tau_s, beta, Tref))


def tack_creep(sess, tau_s=1800.0, Tref=-10.0):
    """The restraint fading as the tack coat's bitumen creeps (outside the library until an
    interlayer creep effect exists): a Maxwell interface in the lumped composite, its time
    constant shifted by WLF at the composite's recorded temperature."""
    T = sess.smooth_clean("T-composite")
    for gauge, d in composite_change(sess, creep=(tau_s, Tref, T)).items():
        sess.add(gauge, d)


def bond_damage(sess, onset_fraction=0.5, kept=0.01):
    """The interlayer letting go: the restraint's spring falls exponentially with the force it
    has carried beyond an onset (bond_softening.c: bilinear in each bond's slip). The onset is a
    fraction of the largest force the spring carries in the clean run."""
    th_a, th_b = free_profile(sess)

    def damage(k, kb):
        a, b = beam_on_spring(sess.t, th_a, th_b, k, kb)
        Fmax = float(np.max(np.abs(k * (a + b / 2))))
        return (onset_fraction * Fmax, kept)
    for gauge, d in composite_change(sess, damage=damage).items():
        sess.add(gauge, d)


def gravel_alpha_of_T(sess, alpha0=6.8, slope_per_C=0.01):
    """The gravel contracting with a coefficient that changes with temperature,
    alpha(T) = alpha0 (1 + slope (T - T0)), integrated along the recorded gravel temperature and
    pulled on the lumped composite (gravel_contraction.c: one constant alpha, in the twin's
    gravel continuum)."""
    T = sess.smooth_clean("T-gravel")
    T0 = sess.T0("T-gravel")
    dT = T - T0
    eg = alpha0 * (dT + 0.5 * slope_per_C * dT ** 2)
    for gauge, d in composite_change(sess, eps_g=eg).items():
        sess.add(gauge, d)


def pore_freeze_power_law(sess, water=0.03, expansion=0.2, Tf=-0.5, T1=0.5, b=1.2,
                          tau_g_s=None):
    """Pore water freezing by a power-law freezing curve (the unfrozen fraction
    (1 + (Tf - T)/T1)^-b, Anderson-Tice's form) with its latent heat in a lumped gravel: the
    gravel sensor's temperature found again from an energy balance with the apparent heat
    capacity, the driving temperature recovered from the clean record (T_env = T + tau dT/dt,
    tau from the clean ramp's lag behind the air). The ice's expansion pulls the lumped
    composite apart. (pore_freeze.c: an exponential curve, in the twin's 3-D heat and gravel.)"""
    Tg = sess.smooth_clean("T-gravel")
    air = sess.smooth_clean("T-air")
    t = sess.t
    ramp = (t > T_COOL_S + 1800) & (t < sess.ramp_end_s())
    if tau_g_s is None:
        tau_g_s = float(np.mean(Tg[ramp] - air[ramp])) / -RAMP_C_PER_S
    dTdt = np.gradient(Tg, t)
    T_env = Tg + tau_g_s * dTdt
    C_gravel = 2.0e6  # J/(m³ K), a wet gravel
    L = 334e3 * 1000.0 * water

    def frozen(T):
        return np.where(T < Tf, 1.0 - (1.0 + np.maximum(Tf - T, 0.0) / T1) ** (-b), 0.0)

    Tn = np.empty_like(Tg)
    Tn[0] = Tg[0]
    for i in range(1, len(t)):
        dt = t[i] - t[i - 1]
        T = Tn[i - 1]
        dphi = (frozen(np.array([T - 0.01]))[0] - frozen(np.array([T + 0.01]))[0]) / 0.02
        Ceff = C_gravel + L * dphi
        Tn[i] = T + dt * (T_env[i] - T) / (tau_g_s * Ceff / C_gravel)
    sess.add("T-gravel", Tn - Tg)
    eg = 1e6 * 0.09 * water * expansion * frozen(Tn) / 3.0
    for gauge, d in composite_change(sess, eps_g=eg).items():
        sess.add(gauge, d)


def slab_temperatures(t, air, h_of_dT, depths, nz=26):
    """A 1-D slab through a big beam's height (50 mm), its top face behind a film whose
    coefficient h(ΔT) is given, its bottom on the base plate at the air; returns the top's
    temperature and those at the depths (fractions from the top). h_of_dT None: the top at the
    air too. Explicit, stable (r <= 0.4)."""
    dz = BEAM_H_M / (nz - 1)
    n = len(t)
    T = np.full(nz, air[0])
    top = np.empty(n)
    at = np.empty((n, len(depths)))
    idx = [int(round(d * (nz - 1))) for d in depths]
    top[0] = T[0]
    at[0] = T[idx]
    for i in range(1, n):
        dt_total = t[i] - t[i - 1]
        sub = max(1, int(math.ceil(dt_total / (0.4 * dz * dz / ASPHALT_DIFFUSIVITY))))
        dt = dt_total / sub
        r = ASPHALT_DIFFUSIVITY * dt / (dz * dz)
        for _ in range(sub):
            new = T.copy()
            new[1:-1] = T[1:-1] + r * (T[2:] - 2 * T[1:-1] + T[:-2])
            new[-1] = air[i]
            if h_of_dT is None:
                new[0] = air[i]
            else:
                h = h_of_dT(abs(air[i] - T[0]))
                q = h * (air[i] - T[0])  # W/m² into the top
                new[0] = T[0] + 2 * r * (T[1] - T[0]) + 2 * dt * q / (ASPHALT_RHO_C * dz)
            T = new
        top[i] = T[0]
        at[i] = T[idx]
    return top, at


def film_natural_convection(sess, C=9.0, exponent=1.0 / 3.0, h_min=3.0):
    """A film whose coefficient follows turbulent natural convection, h = C |ΔT|^(1/3)
    (W/(m² K); 12-17 at the 2-5 °C a ramp's lag makes), on the top of a 1-D slab through the
    beam's height whose bottom lies on the base plate at the air (film.c: one constant h on
    every open face of the twin's 3-D heat model, top and sides). The top sensors and the
    gauges at their depths change by the slab's temperature with the film minus without it; a
    gauge's strain by its own measured coefficient times that, the composite's by (1 - R) of
    it."""
    air = sess.smooth_clean("T-air")
    depths = [0.2, 0.5, 0.6]
    top0, at0 = slab_temperatures(sess.t, air, None, depths)
    top1, at1 = slab_temperatures(sess.t, air, lambda d: max(h_min, C * d ** exponent), depths)
    dtop = top1 - top0
    dat = {d: at1[:, k] - at0[:, k] for k, d in enumerate(depths)}
    for s in ("T-free", "T-composite"):
        sess.add(s, dtop)
    for gauge in STRAIN:
        alpha = measured_alpha(sess, gauge)
        d = alpha * dat[DEPTH[gauge]]
        if gauge in PARTNER_FREE:
            d *= 1.0 - sess.restraint(gauge)
        sess.add(gauge, d)


def measured_alpha(sess, gauge):
    """A gauge's mean coefficient (µε/°C) over the clean test, against its partner sensor."""
    e = sess.col(gauge) - sess.T0(gauge)
    sensor = GAUGE_SENSOR[gauge]
    T = sess.col(sensor) - sess.T0(sensor)
    sel = sess.t > sess.t[-1] - 1800
    return float(np.mean(e[sel]) / np.mean(T[sel]))


def drift_sqrt(sess, rates=None):
    """Zero drift that settles, c sqrt(t / 1 h) per gauge (gauge_drift.c: linear in time)."""
    rates = rates or {"free-1/5": 2.0, "free-3/5": -1.5, "composite-1/5": 3.0,
                      "composite-3/5": 1.0, "reference-1/2": -2.0}
    for gauge, c in rates.items():
        sess.add(gauge, c * np.sqrt(sess.t / 3600.0))


def gauge_thermal_cubic(sess, coeffs=(0.0, -2.2, -0.012, 0.0002)):
    """A gauge's thermal output as the cubic a maker's data sheet gives,
    e = a0 + a1 T + a2 T² + a3 T³ in the gauge's temperature (°C), referred to its value at
    the start, read off the partner sensor's recorded temperature (gauge_thermal.c: one linear
    beta, with the twin's temperature at the gauge)."""
    a0, a1, a2, a3 = coeffs

    def poly(T):
        return a0 + a1 * T + a2 * T ** 2 + a3 * T ** 3

    for gauge in STRAIN:
        T = sess.smooth_clean(GAUGE_SENSOR[gauge])
        sess.add(gauge, poly(T) - poly(T[0]))


def sensor_two_stage(sess, tau1_s=60.0, tau2_s=60.0):
    """Each temperature sensor as two first-order stages in series (a sensor and its tape),
    applied to the recorded signal's smooth part and the scan-to-scan noise kept
    (sensor_lag.c: one stage)."""
    for s in ("T-free", "T-composite", "T-gravel", "T-air"):
        sm = sess.smooth_clean(s)
        y1 = np.empty_like(sm)
        y2 = np.empty_like(sm)
        y1[0] = y2[0] = sm[0]
        for i in range(1, len(sm)):
            dt = sess.t[i] - sess.t[i - 1]
            y1[i] = sm[i] + (y1[i - 1] - sm[i]) * math.exp(-dt / tau1_s)
            y2[i] = y1[i] + (y2[i - 1] - y1[i]) * math.exp(-dt / tau2_s)
        sess.add(s, y2 - sm)


def alpha_quadratic(sess, a1=-0.15):
    """The asphalt's coefficient changing linearly with temperature (its free strain quadratic),
    alpha(T) = alpha_measured + a1 (T - T0) in 10^-6/°C², on every gauge at its partner sensor's
    recorded temperature, the composite's by (1 - R) (alpha_T.c: a smoothed glass transition,
    by depth)."""
    for gauge in STRAIN:
        T = sess.smooth_clean(GAUGE_SENSOR[gauge])
        dT = T - T[0]
        d = 0.5 * a1 * dT ** 2
        if gauge in PARTNER_FREE:
            d *= 1.0 - sess.restraint(gauge)
        sess.add(gauge, d)


def physical_hardening(sess, A=12.0, tau_s=1800.0):
    """Physical hardening through the final hold (no effect file has it): every strain gauge
    contracts by -A ln(1 + t'/tau) from the hold's start."""
    dt = np.clip(sess.t - sess.ramp_end_s(), 0, None)
    for gauge in STRAIN:
        sess.add(gauge, -A * np.log1p(dt / tau_s))


GENERATORS = {
    "relaxation": relaxation_kww,
    "bond_softening": bond_damage,
    "gravel_contraction": gravel_alpha_of_T,
    "pore_freeze": pore_freeze_power_law,
    "film": film_natural_convection,
    "gauge_drift": drift_sqrt,
    "gauge_thermal": gauge_thermal_cubic,
    "sensor_lag": sensor_two_stage,
    "alpha_T": alpha_quadratic,
}
OUTSIDE = {
    "tack_creep": tack_creep,
    "physical_hardening": physical_hardening,
}


def hide(path, *names, **params):
    """Writes the named generators' physics into the session at path (params: {name: kwargs})."""
    sess = Session(path)
    for n in names:
        fn = GENERATORS.get(n) or OUTSIDE[n]
        fn(sess, **params.get(n, {}))
    sess.write()
    return sess
