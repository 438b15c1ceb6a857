"""Hydraulics: chamber pressure dynamics (eq. 4) and the valve's orifice flow (eq. 5).

Sign conventions: ``u > 0`` connects supply to the cap side (chamber a) and the rod side
(chamber b) to tank, and extends the cylinder; ``Q_a`` is the flow into chamber a and
``Q_b`` the flow out of chamber b.  Arrays are shape (n,) over joints.
"""

from __future__ import annotations

import numpy as np

#: Pa: below this land pressure drop the orifice law is made laminar (linear), so that
#: the flow stays smooth through zero (a real orifice turns laminar at small drops).
P_LAMINAR = 2.0e4


def signed_sqrt(dp, p_lam: float = P_LAMINAR):
    """sign(dp) sqrt(|dp|), linear for |dp| < p_lam (continuous at p_lam)."""
    dp = np.asarray(dp, dtype=float)
    a = np.abs(dp)
    return np.where(a >= p_lam, np.sign(dp) * np.sqrt(a), dp / np.sqrt(p_lam))


def land_drops(u, pa, pb, ps, pt):
    """The drops across the two metering lands, eq. 5 (dP_1, dP_2), Pa.

    u >= 0: dP_1 = ps - pa, dP_2 = pb - pt;  u < 0: dP_1 = pa - pt, dP_2 = ps - pb.
    """
    pos = np.asarray(u) >= 0
    dp1 = np.where(pos, ps - pa, pa - pt)
    dp2 = np.where(pos, pb - pt, ps - pb)
    return dp1, dp2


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
    dp1, dp2 = land_drops(u, pa, pb, ps, pt)
    return kq * u * signed_sqrt(dp1), kq * u * signed_sqrt(dp2)


def pressure_rates(Q_a, Q_b, xdot, pa, pb, V_a, V_b, A_a, A_b, beta, leakage):
    """Chamber pressure derivatives, Pa/s (the per-chamber form behind eq. 4).

    pa_dot = beta / V_a (Q_a - A_a xdot - C_l (pa - pb))
    pb_dot = beta / V_b (-Q_b + A_b xdot + C_l (pa - pb))
    """
    q_leak = leakage * (pa - pb)
    return (beta / V_a * (Q_a - A_a * xdot - q_leak),
            beta / V_b * (-Q_b + A_b * xdot + q_leak))


def load_flow(Q_a, Q_b, V_a, V_b, A_a, A_b):
    """Load flow of eq. 4-5: Q_L = (A_a/V_a) Q_a + (A_b/V_b) Q_b, m^3/s x m^2/m^3 = m^2/s.

    With constant beta, eq. 4 reads beta^-1 dF_L/dt = -A_O mu qdot + Q_L, where
    A_O = A_a^2/V_a + A_b^2/V_b (see :func:`a_o`).
    """
    return A_a / V_a * Q_a + A_b / V_b * Q_b


def a_o(V_a, V_b, A_a, A_b):
    """A_O of eq. 4: A_a^2/V_a + A_b^2/V_b, m."""
    return A_a**2 / V_a + A_b**2 / V_b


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


def valve_voltage(Q_L, pa, pb, ps, pt, kq, V_a, V_b, A_a, A_b, u_max=None, k_v=1.0,
                  gain_min=1e-12):
    """Inverse of eq. 5: the valve voltage that delivers load flow ``Q_L``.

    The sign of U equals the sign of Q_L (the bracket is positive), so the land drops
    are chosen by sign(Q_L) first and then U = Q_L / gain.  Saturated at +-u_max.
    """
    Q_L = np.asarray(Q_L, dtype=float)
    g = load_flow_gain(np.where(Q_L >= 0, 1.0, -1.0), pa, pb, ps, pt, kq, V_a, V_b, A_a, A_b, k_v)
    u = Q_L / np.maximum(g, gain_min)
    if u_max is not None:
        u = np.clip(u, -u_max, u_max)
    return u


def bulk_modulus_cg(p, a: float = 6.53e-10, b: float = -1.19e-18):
    """Pressure-dependent effective bulk modulus, Pa (Cardona and Geradin 1990):
    beta(p) = (1 + a p + b p^2) / (a + 2 b p)."""
    p = np.asarray(p, dtype=float)
    return (1 + a * p + b * p**2) / (a + 2 * b * p)
