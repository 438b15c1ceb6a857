"""Hydraulics: chamber pressure dynamics (eq. 4) and the valve's orifice flow (eq. 5).

Sign conventions: ``u > 0`` connects supply to the cap side (chamber a) and the rod side
(chamber b) to tank, and extends the cylinder; ``Q_a`` is the flow into chamber a and
``Q_b`` the flow out of chamber b.  Arrays are shape (n,) over joints.
"""

from __future__ import annotations

import numpy as np

from hydrolog.compiled import jitable

#: Pa: below this land pressure drop the orifice law is made laminar (linear), so that
#: the flow stays smooth through zero (a real orifice turns laminar at small drops).
P_LAMINAR = 2.0e4


def orifice_flow(kqu, dp, p_lam: float = P_LAMINAR):
    """One metering land of eq. 5: flow ``Q = kqu sign(dp) sqrt(|dp|)`` (laminar, linear, below
    ``p_lam``) and its conductance ``g = |dQ/d dp|``, m^3/s and m^3/(s Pa).

    Written as ``kqu dp / sqrt(max(|dp|, p_lam))``; works elementwise on arrays and on floats
    (the plant's compiled substep, hydrolog.sim.fast, calls it on floats).

    kqu : kq u, m^3/(s sqrt(Pa)) (valve gain times spool position);  dp : Pa, the land's drop
    """
    r = np.sqrt(np.maximum(np.abs(dp), p_lam))
    # d/d dp of dp / sqrt(|dp|) is 1/2 of 1/r above p_lam, 1/r below (a select written as
    # arithmetic so that it compiles to a float, not an array, in the substep)
    return kqu * dp / r, np.abs(kqu) * (1.0 - 0.5 * (r > np.sqrt(p_lam))) / r


def signed_sqrt(dp, p_lam: float = P_LAMINAR):
    """sign(dp) sqrt(|dp|), linear for |dp| < p_lam (continuous at p_lam): eq. 5's root."""
    return orifice_flow(1.0, np.asarray(dp, dtype=float), p_lam)[0]


@jitable
def land_drops(u, pa, pb, ps, pt):
    """The drops across the two metering lands, eq. 5 (dP_1, dP_2), Pa.

    u >= 0: dP_1 = ps - pa, dP_2 = pb - pt;  u < 0: dP_1 = pa - pt, dP_2 = ps - pb.
    Works elementwise on arrays and on floats (the select ``pos a + (1 - pos) b`` is exact for
    the finite drops, and compiles to a float in the substep).
    """
    pos = u >= 0
    neg = 1 - pos
    return pos * (ps - pa) + neg * (pa - pt), pos * (pb - pt) + neg * (ps - pb)


@jitable
def spool_opening(s, db):
    """The spool's opening past its residual overlap ``db`` (V, >= 0): ``s - db`` above it,
    ``s + db`` below ``-db``, 0 inside (the lands still covered: no flow), V.  Works elementwise
    on arrays and on floats (the select written as arithmetic, as :func:`land_drops`, so that
    the plant's compiled substep calls it on floats)."""
    return (s > db) * (s - db) + (s < -db) * (s + db)


def valve_flows(u, pa, pb, ps, pt, kq):
    """Orifice flows of the valve (eq. 5 before the load-flow lumping), m^3/s.

    Parameters
    ----------
    u : ndarray, shape (n,), V (spool position in volts)
    pa, pb : ndarray, shape (n,), Pa; ps, pt : Pa (scalars or (n,))
    kq : ndarray, shape (n,), m^3/(s V sqrt(Pa))

    Returns
    -------
    Q_a : flow into chamber a; Q_b : flow out of chamber b (both m^3/s).
    """
    dp1, dp2 = land_drops(np.asarray(u), pa, pb, ps, pt)
    kqu = kq * u
    return orifice_flow(kqu, dp1)[0], orifice_flow(kqu, dp2)[0]


def pressure_rates(Q_a, Q_b, xdot, pa, pb, V_a, V_b, A_a, A_b, beta, leakage):
    """Chamber pressure derivatives, Pa/s (the per-chamber form behind eq. 4).

    pa_dot = beta / V_a (Q_a - A_a xdot - C_l (pa - pb))
    pb_dot = beta / V_b (-Q_b + A_b xdot + C_l (pa - pb))
    """
    q_leak = leakage * (pa - pb)
    return (beta / V_a * (Q_a - A_a * xdot - q_leak),
            beta / V_b * (-Q_b + A_b * xdot + q_leak))


def chamber_step(pa, pb, Q_a, Q_b, g_a, g_b, V_a, V_b, beta, leakage, dt):
    """Eq. 4 per chamber over a step ``dt``, linearly implicit in the orifice and the piston.

    The orifice flow falls as the chamber pressure rises (dQ_a/dpa = -g_a, d(-Q_b)/dpb = -g_b),
    stiff in a small chamber, so it is taken at the end of the step:
    ``pa' = pa + dt Ka (Q_a - g_a (pa' - pa) - C_l (pa - pb) - A_a xdot')``, i.e. the stiffness
    ``Ka = beta/V_a`` becomes ``Ka / (1 + dt Ka g_a)`` (likewise b).  Returns the explicit parts
    and the stiffnesses, so that ``pa' = pa_e - dt Ka A_a xdot'`` and ``pb' = pb_e + dt Kb A_b xdot'``
    once the piston velocity xdot' of the step is known.  Elementwise on arrays or floats.

    Returns
    -------
    pa_e, pb_e : Pa;  Ka, Kb : Pa/m^3
    """
    leak = leakage * (pa - pb)
    Ka = beta / V_a
    Kb = beta / V_b
    Ka = Ka / (1.0 + dt * Ka * g_a)
    Kb = Kb / (1.0 + dt * Kb * g_b)
    return pa + dt * Ka * (Q_a - leak), pb + dt * Kb * (leak - Q_b), Ka, Kb


@jitable
def chamber_volumes(x, dead_a, dead_b, area_a, area_b, stroke):
    """Chamber volumes (V_a, V_b), m^3, at piston position ``x`` (m): dead volume plus the swept part."""
    return dead_a + area_a * x, dead_b + area_b * (stroke - x)


def load_flow(Q_a, Q_b, V_a, V_b, A_a, A_b):
    """Load flow of eq. 4-5: Q_L = (A_a/V_a) Q_a + (A_b/V_b) Q_b, m^3/s x m^2/m^3 = m^2/s.

    With constant beta, eq. 4 reads beta^-1 dF_L/dt = -A_O mu qdot + Q_L, where
    A_O = A_a^2/V_a + A_b^2/V_b (see :func:`a_o`).
    """
    return A_a / V_a * Q_a + A_b / V_b * Q_b


@jitable
def a_o(V_a, V_b, A_a, A_b):
    """A_O of eq. 4: A_a^2/V_a + A_b^2/V_b, m."""
    return A_a**2 / V_a + A_b**2 / V_b


@jitable
def load_flow_gain(u_sign, pa, pb, ps, pt, kq, V_a, V_b, A_a, A_b, k_v=1.0):
    """The bracket of eq. 5: Q_L = U_v k_v [(A_1/V_1) k_Q1 sqrt(dP_1) + (A_2/V_2) k_Q2 sqrt(dP_2)].

    Returns the gain dQ_L/dU for the valve side selected by ``u_sign`` (>= 0 or < 0).
    Negative drops (a chamber above supply) are clipped to 0, as the map is only used
    where the valve can deliver the flow.
    """
    dp1, dp2 = land_drops(u_sign, pa, pb, ps, pt)
    s1 = np.sqrt(np.maximum(dp1, 0.0))
    s2 = np.sqrt(np.maximum(dp2, 0.0))
    return k_v * kq * (A_a / V_a * s1 + A_b / V_b * s2)


@jitable
def valve_voltage(Q_L, pa, pb, ps, pt, kq, V_a, V_b, A_a, A_b, u_max=None, k_v=1.0,
                  gain_min=1e-12):
    """Inverse of eq. 5: the valve voltage that delivers load flow ``Q_L``.

    The sign of U equals the sign of Q_L (the bracket is positive), so the land drops
    are chosen by sign(Q_L) first and then U = Q_L / gain.  Saturated at +-u_max.
    """
    # the land drops are chosen by Q_L >= 0 itself (land_drops): Q_L (an array or a float; the
    # DIARC law, hydrolog.control.law, calls this on floats) stands in for its sign
    g = load_flow_gain(Q_L, pa, pb, ps, pt, kq, V_a, V_b, A_a, A_b, k_v)
    u = Q_L / np.maximum(g, gain_min)
    if u_max is not None:
        u = np.clip(u, -u_max, u_max)
    return u


def bulk_modulus_cg(p, a: float = 6.53e-10, b: float = -1.19e-18):
    """Pressure-dependent effective bulk modulus, Pa (Cardona and Geradin 1990):
    beta(p) = (1 + a p + b p^2) / (a + 2 b p)."""
    p = np.asarray(p, dtype=float)
    return (1 + a * p + b * p**2) / (a + 2 * b * p)
