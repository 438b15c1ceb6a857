"""DIARC's control law for one sample (section 3.1, eq. 10-29), the one source that
:class:`hydrolog.control.diarc.DiarcController` runs: compiled by numba when it imports, plain
Python otherwise (:func:`hydrolog.compiled.jit`, docs/kernel.md).

The pieces are elementwise functions of the paper's quantities (:func:`step_one`,
:func:`robust_gain`, :func:`virtual_force`, :func:`virtual_flow`, :func:`project_d`,
:func:`valve_command`): they take numpy arrays over the joints or floats, and
:func:`force_law` / :func:`diarc_law` call them per joint on floats with the one-state kernel
(:func:`hydrolog.model.scalar.terms`, the kernel's one scalar form), the actuator geometry and the hydraulics of eq. 4-5.  The
order of the arithmetic is the numpy form's, so the two agree to rounding (the dot products
phi_1m^T theta and ||phi_1m|| are summed in column order here; numpy's matmul and norm may
group them otherwise: ~1e-16 relative).

Arrays (see :func:`pack`): ``pj`` (len(PJ), 4) per-joint gains, bounds and actuator data, rows
named by :data:`PJ`; ``sc`` (len(SC),) scalars named by :data:`SC`; ``kc`` the kernel's
unit-mass bodies as that form takes them (``Kernel.kw``, :func:`hydrolog.model.scalar.fold`).  ``rd`` (3, 4) is the reference's rate,
acceleration and jerk (qd_d, qdd_d, qddd_d); ``diag`` (len(DIAG), 4) receives the step's
named quantities.
"""

from __future__ import annotations

import numpy as np

from hydrolog.compiled import jit
from hydrolog.model.actuators import GEOMETRY_ARGS, cylinder_geometry
from hydrolog.model.hydraulics import a_o, chamber_volumes, valve_voltage
from hydrolog.model.scalar import O_COL, OUT, WANT_COLUMNS, terms

#: rows of ``pj``: the gains (k3 as k3/theta2max), eq. 25 and 29's bounds, the valve and the actuators
PJ = ("k1", "k2", "k3_si", "gamma1", "gamma2", "d1_max", "d2_max", "nu1", "nu2", "omega12", "kq",
      "u_max", "leak_max", "leakage", "area_a", "area_b", "dead_a", "dead_b", "stroke", *GEOMETRY_ARGS)
#: entries of ``sc``
SC = ("theta_m_norm", "eta1", "eta2", "coulomb_velocity", "fd_step", "theta2", "theta2max",
      "deadband", "deadband_width")
#: rows of ``diag``
DIAG = ("Z1", "Z2", "Z3", "F_Ld", "F_L", "Q_Ld", "dF_Ldc", "k2s1", "k2s2", "F_Lda1", "qd_eq", "mu", "x")

(P_K1, P_K2, P_K3, P_G1, P_G2, P_D1, P_D2, P_NU1, P_NU2, P_W12, P_KQ, P_UMAX, P_LEAKMAX, P_LEAK,
 P_AA, P_AB, P_DA, P_DB, P_STROKE, P_ROT, P_PHI0, P_ABM, P_AB2, P_2AB, P_LEVER, P_X0, P_LRET) = range(len(PJ))
(S_TMN, S_ETA1, S_ETA2, S_CV, S_H, S_TH2, S_TH2MAX, S_DB, S_DBW) = range(len(SC))
(D_Z1, D_Z2, D_Z3, D_FLD, D_FL, D_QLD, D_DF, D_K2S1, D_K2S2, D_FLDA1, D_QDEQ, D_MU, D_X) = range(len(DIAG))
N = 4
_N_THETA = 17  # hydrolog.model.kernel.THETA: m_t, m_1..4, Fc_1..4, Fv_1..4, off_1..4


# ================================================================= the pieces, elementwise


def step_one(q, qref, qd_hat, qd_d, qdd_d, k1):
    """Step I errors (eq. 10-12), elementwise.

    q, qref : rad;  qd_hat, qd_d : rad/s;  qdd_d : rad/s^2;  k1 : 1/s (arrays (4,) or floats)

    Returns Z1 (rad), qd_eq (rad/s), Z2 (rad/s), qdd_eq (rad/s^2).
    """
    Z1 = q - qref  # eq. 10
    qd_eq = qd_d - k1 * Z1  # eq. 11
    Z2 = qd_hat - qd_eq  # eq. 11
    qdd_eq = qdd_d - k1 * (qd_hat - qd_d)  # eq. 12: d/dt qd_eq
    return Z1, qd_eq, Z2, qdd_eq


def robust_gain(d_max, theta_m_norm, phi_row_norms, nu, eta):
    """k_2s of eq. 29: (d_M + ||theta_M|| ||phi|| + nu)^2 / (4 eta), elementwise per joint."""
    return (d_max + theta_m_norm * phi_row_norms + nu) ** 2 / (4.0 * eta)


def virtual_force(Y_theta, mu, Z2, d1_hat, k2, k2s1):
    """F_Ld of eq. 15, 24, 29 (N), elementwise, from ``Y_theta`` = phi_1m^T theta_hat (N m);
    also its first part F_Lda1.

    F_Lda1 = mu^-1 phi_1m^T theta_hat, F_Lda2 = -mu^-1 d1_hat, F_Lds1 = -k2 mu^-1 Z2,
    F_Lds2 = -mu^-1 k2s1 Z2.
    """
    F_Lda1 = Y_theta / mu  # eq. 15
    F_Lda2 = -d1_hat / mu  # eq. 24
    F_Lds1 = -k2 * Z2 / mu  # eq. 15
    F_Lds2 = -k2s1 * Z2 / mu  # eq. 29
    return F_Lda1 + F_Lda2 + F_Lds1 + F_Lds2, F_Lda1


def virtual_flow(A_O, mu, qd, phi2m_theta, Z2, Z3, d2_hat, omega12, k3_si, k2s2):
    """Q_Ld of eq. 21, 24, 29 (m^2/s, the load flow of eq. 4-5), elementwise.

    Q_Lda1 = A_O mu qd - phi_2m^T theta_hat + Y_Q with Y_Q = -mu Z2 omega1/omega2;
    Q_Lda2 = -d2_hat;  Q_Lds1 = -(k3/theta2max) Z3 (= -k3_si Z3);  Q_Lds2 = -k2s2 Z3.
    """
    Y_Q = -mu * Z2 * omega12  # eq. 21
    Q_Lda1 = A_O * mu * qd - phi2m_theta + Y_Q  # eq. 21
    Q_Lda2 = -d2_hat  # eq. 24
    Q_Lds1 = -k3_si * Z3  # eq. 21
    Q_Lds2 = -k2s2 * Z3  # eq. 29
    return Q_Lda1 + Q_Lda2 + Q_Lds1 + Q_Lds2


def project_d(d_hat, rate, d_max, dt):
    """One sample of the discontinuous projection of eq. 25, elementwise per joint.

    d_hat' = 0 where |d_hat| >= d_M and d_hat rate > 0 (pushing outwards); else rate.
    Integrated over ``dt`` and kept inside [-d_M, d_M] (the discrete step may not cross it).

    d_hat, rate, d_max : arrays (4,) or floats (rate = gamma_i Z_{i+1}, d_hat's unit per s); dt : s.
    (The select is written as ``d + (1 - frozen) dt rate``, exact for finite values, so that it
    compiles to a float.)
    """
    frozen = (np.abs(d_hat) >= d_max) * (d_hat * rate > 0)  # eq. 25, first case
    new = d_hat + (1 - frozen) * (dt * rate)  # eq. 25, second case
    return np.minimum(np.maximum(new, -d_max), d_max)


def valve_command(Q_Ld, pa, pb, ps, pt, kq, V_a, V_b, A_a, A_b, u_max, deadband=0.0, width=0.02):
    """U_v from Q_Ld through the inverse of eq. 5 (V), saturated at +-u_max, elementwise.

    ``deadband`` (V, default 0: eq. 5 alone) adds the inverse of a valve deadband, smoothed
    over ``width`` V around zero: U + deadband tanh(U / width) (not in the paper; see
    recipes/controllers/diarc.toml).  ``u_max`` None: no saturation (arrays only).
    """
    u = valve_voltage(Q_Ld, pa, pb, ps, pt, kq, V_a, V_b, A_a, A_b)
    if deadband > 0:
        u = u + deadband * np.tanh(u / width)
    if u_max is None:
        return u
    return np.minimum(np.maximum(u, -u_max), u_max)


_step_one = jit(step_one)
_robust_gain = jit(robust_gain)
_virtual_force = jit(virtual_force)
_virtual_flow = jit(virtual_flow)
_project_d = jit(project_d)
_valve_command = jit(valve_command)


# ================================================================= one sample


def pack(ctrl) -> tuple[np.ndarray, np.ndarray]:
    """(pj, sc) of a :class:`hydrolog.control.diarc.DiarcController` (its gains, bounds,
    valve and actuators; rows :data:`PJ`, entries :data:`SC`)."""
    c = ctrl.config
    acts = ctrl.acts
    rows = {"k1": ctrl.k1, "k2": ctrl.k2, "k3_si": ctrl.k3_si, "gamma1": ctrl.gamma1,
            "gamma2": ctrl.gamma2, "d1_max": c.d1_max, "d2_max": c.d2_max, "nu1": c.nu1, "nu2": c.nu2,
            "omega12": ctrl.omega12, "kq": ctrl.kq, "u_max": ctrl.u_max, "leak_max": ctrl.leak_max,
            "leakage": acts.leakage, "area_a": acts.area_a, "area_b": acts.area_b,
            "dead_a": acts.dead_a, "dead_b": acts.dead_b, "stroke": acts.stroke, **acts.geometry_args()}
    pj = np.ascontiguousarray([np.broadcast_to(np.asarray(rows[k], float), (N,)) for k in PJ])
    scal = {"theta_m_norm": ctrl.theta_m_norm, "eta1": c.eta1, "eta2": c.eta2,
            "coulomb_velocity": c.coulomb_velocity, "fd_step": c.fd_step, "theta2": ctrl.theta2,
            "theta2max": ctrl.theta2max, "deadband": c.deadband_comp, "deadband_width": c.deadband_width}
    return pj, np.array([float(scal[k]) for k in SC])


@jit
def force_law(kc, pj, sc, q, qd, qref, qd_d, qdd_d, theta, d1_hat, out):
    """F_Ld at one (state, reference) pair with the current d1_hat (eq. 10-15, 24, 29).

    q, qref : (4,) rad; qd, qd_d : (4,) rad/s; qdd_d : (4,) rad/s^2; theta : (17,) theta_hat in
    THETA's order; d1_hat : (4,) N m.  ``out`` (len(DIAG), 4) receives Z1, Z2, F_Ld, k2s1,
    F_Lda1, qd_eq, mu and the piston position x in its DIAG rows.
    """
    cv = sc[S_CV]
    Z1 = np.empty(N)
    qd_eq = np.empty(N)
    Z2 = np.empty(N)
    qdd_eq = np.empty(N)
    for j in range(N):
        Z1[j], qd_eq[j], Z2[j], qdd_eq[j] = _step_one(q[j], qref[j], qd[j], qd_d[j], qdd_d[j], pj[P_K1, j])
    body = np.empty((5, OUT))
    terms(kc, q, qd, qdd_eq, qd_eq, WANT_COLUMNS, body)  # eq. 13: M qdd_eq + C(q, qd) qd_eq + G, per body
    cols = body[:, O_COL:O_COL + N]
    for j in range(N):
        # row j of phi_1m (eq. 13) in THETA's column order: m_t, m_1..4, then joint j's Fc, Fv, offset
        s_j = np.tanh(qd_eq[j] / cv)  # Fc s(qd), s = tanh(qd_eq / eps) (control/diarc.py notes)
        yt = cols[4, j] * theta[0]
        nn = cols[4, j] * cols[4, j]
        for b in range(4):
            yt += cols[b, j] * theta[1 + b]
            nn += cols[b, j] * cols[b, j]
        yt += s_j * theta[5 + j] + qd[j] * theta[9 + j] + theta[13 + j]
        nn += s_j * s_j + qd[j] * qd[j] + 1.0
        mu, x = cylinder_geometry(q[j], pj[P_ROT, j], pj[P_PHI0, j], pj[P_ABM, j], pj[P_AB2, j], pj[P_2AB, j],
                          pj[P_LEVER, j], pj[P_X0, j], pj[P_LRET, j])
        k2s1 = _robust_gain(pj[P_D1, j], sc[S_TMN], np.sqrt(nn), pj[P_NU1, j], sc[S_ETA1])  # eq. 29
        F, F1 = _virtual_force(yt, mu, Z2[j], d1_hat[j], pj[P_K2, j], k2s1)  # eq. 15, 24, 29
        out[D_Z1, j] = Z1[j]
        out[D_Z2, j] = Z2[j]
        out[D_FLD, j] = F
        out[D_K2S1, j] = k2s1
        out[D_FLDA1, j] = F1
        out[D_QDEQ, j] = qd_eq[j]
        out[D_MU, j] = mu
        out[D_X, j] = x


@jit
def diarc_law(kc, pj, sc, q, pa, pb, qref, qd_hat, qdd_hat, rd, theta, ps, pt, dt, d1_hat, d2_hat,
              u, diag):
    """One sample of DIARC (eq. 10-29): valve voltages into ``u`` (4,), V; d1_hat and d2_hat
    (4,) advanced by eq. 25 in place; the step's quantities into ``diag`` (DIAG rows).

    q, qref : (4,) rad; pa, pb : (4,) Pa; qd_hat, qdd_hat : (4,) the tracker's rate and
    acceleration; rd : (3, 4) qd_d, qdd_d, qddd_d; theta : (17,) the theta_hat of the control
    law; ps, pt : Pa; dt : s since the previous sample.
    """
    h = sc[S_H]
    # ---- step I (eq. 10-17) at the sample, and at +-h along the motion for eq. 19, the
    # reference moved along its own Taylor expansion (control/diarc.py notes)
    qs = np.empty(N)
    qds = np.empty(N)
    rs = np.empty(N)
    rds = np.empty(N)
    rdds = np.empty(N)
    fp = np.empty((len(DIAG), N))
    fm = np.empty((len(DIAG), N))
    for k in range(3):
        s = 0.0 if k == 0 else (h if k == 1 else -h)
        for j in range(N):
            qs[j] = q[j] + s * qd_hat[j]
            qds[j] = qd_hat[j] + s * qdd_hat[j]
            rs[j] = qref[j] + s * rd[0, j] + s * s / 2 * rd[1, j] + s**3 / 6 * rd[2, j]
            rds[j] = rd[0, j] + s * rd[1, j] + s * s / 2 * rd[2, j]
            rdds[j] = rd[1, j] + s * rd[2, j]
        force_law(kc, pj, sc, qs, qds, rs, rds, rdds, theta, d1_hat, diag if k == 0 else (fp if k == 1 else fm))
    # ---- step II (eq. 18-22)
    for j in range(N):
        dF = (fp[D_FLD, j] - fm[D_FLD, j]) / (2 * h)  # eq. 19
        Aa, Ab = pj[P_AA, j], pj[P_AB, j]
        F_L = pa[j] * Aa - pb[j] * Ab  # eq. 2
        Z3 = F_L - diag[D_FLD, j]  # eq. 16
        Va, Vb = chamber_volumes(diag[D_X, j], pj[P_DA, j], pj[P_DB, j], Aa, Ab, pj[P_STROKE, j])
        A_O = a_o(Va, Vb, Aa, Ab)  # eq. 4
        leak_col = -(Aa / Va + Ab / Vb) * (pa[j] - pb[j])
        phi2m_theta = leak_col * pj[P_LEAK, j] - sc[S_TH2] * dF  # eq. 8, 20
        # eq. 29 with ||theta_M|| ||phi_2m|| taken term by term (control/diarc.py notes)
        bound = np.abs(leak_col) * pj[P_LEAKMAX, j] + np.abs(dF) * sc[S_TH2MAX]
        k2s2 = _robust_gain(pj[P_D2, j], 1.0, bound, pj[P_NU2, j], sc[S_ETA2])  # eq. 29
        mu = diag[D_MU, j]
        Q_Ld = _virtual_flow(A_O, mu, qd_hat[j], phi2m_theta, diag[D_Z2, j], Z3, d2_hat[j],
                             pj[P_W12, j], pj[P_K3, j], k2s2)  # eq. 21
        u[j] = _valve_command(Q_Ld, pa[j], pb[j], ps, pt, pj[P_KQ, j], Va, Vb, Aa, Ab, pj[P_UMAX, j],
                              sc[S_DB], sc[S_DBW])  # inverse of eq. 5
        # ---- eq. 25: fast dynamic compensation, integrated over the sample time
        d1_hat[j] = _project_d(d1_hat[j], pj[P_G1, j] * diag[D_Z2, j], pj[P_D1, j], dt)
        d2_hat[j] = _project_d(d2_hat[j], pj[P_G2, j] * Z3, pj[P_D2, j], dt)
        diag[D_Z3, j] = Z3
        diag[D_FL, j] = F_L
        diag[D_QLD, j] = Q_Ld
        diag[D_DF, j] = dF
        diag[D_K2S2, j] = k2s2
