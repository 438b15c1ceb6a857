"""The plant's substep: the one path the simulator, the rig emulator and :func:`plant_step` run.

Scalar code over the four joints, compiled by numba when it is installed
(:mod:`hydrolog.compiled`), plain Python otherwise: the same source either way.  It calls the
model's own laws on floats: the actuator geometry (:func:`hydrolog.model.actuators.cylinder_geometry`),
the orifice law and chamber step of eq. 4-5 (:mod:`hydrolog.model.hydraulics`) and the plant's
friction (:func:`friction_secant`).  Its rigid body (:func:`rigid_body`) is the kernel's closed form
(docs/kernel.md) summed over the bodies once per payload (:class:`hydrolog.sim.plant.Bodies`);
tests/sim/test_fast.py checks it against :class:`hydrolog.model.kernel.Kernel` on random states,
and the compiled path against plain Python.  The equations are in :mod:`hydrolog.sim.plant`.

Arrays (see :func:`pack`): ``pj`` (len(PJ), 4) per-joint parameters, rows named by :data:`PJ`;
``ps_`` (len(PS),) scalars named by :data:`PS`; ``bodies`` (len(BD),) the summed mass properties
(:data:`BD`); state ``x`` (21,) = q, qd, pa, pb, spool (4 each) and ps; ``diag`` (13,) named by
:data:`DIAG`; ``info`` (6,) the last substep's draw, relief and end-stop penetration.
"""

from __future__ import annotations

import numpy as np

from hydrolog.compiled import jit
from hydrolog.model.actuators import cylinder_geometry
from hydrolog.model.hydraulics import P_LAMINAR, chamber_step, chamber_volumes, land_drops, orifice_flow

#: rad/s: in ``ideal`` mode, s(qd) of the model friction is linear inside this band
IDEAL_SIGN_BAND = 1.0e-4

PJ = ("kq", "stroke", "rotary", "phi0", "ab", "ab2", "two_ab", "lever", "x_rot0", "l_retracted",
      "area_a", "area_b", "area_a2", "area_b2", "dead_a", "dead_b", "leakage", "Fc_cyl", "Fs_cyl",
      "Fv_cyl", "Fc", "Fv", "offset")
PS = ("deadband", "pt", "beta", "v_st", "v_s", "k_stop", "c_stop", "pump_flow", "relief_gain",
      "p_crack", "line_volume", "stribeck")
DIAG = ("max_draw", "over_demand_time", "min_ps", "max_ps", "pump_limited_time",
        "end_stop_time_1", "end_stop_time_2", "end_stop_time_3", "end_stop_time_4",
        "max_penetration_1", "max_penetration_2", "max_penetration_3", "max_penetration_4")
#: the summed body terms: A (3x3 row-major), a (3), P (3), E (3), J0, g, then m (5), r0 (5), c (5x3), mc (5x3)
BD_LEN = 9 + 3 + 3 + 3 + 1 + 1 + 5 + 5 + 15 + 15

_J = {k: i for i, k in enumerate(PJ)}
_S = {k: i for i, k in enumerate(PS)}
(J_KQ, J_STROKE, J_ROT, J_PHI0, J_AB, J_AB2, J_2AB, J_LEVER, J_X0, J_LRET, J_AA, J_AB_, J_AA2, J_AB2_,
 J_DA, J_DB, J_LEAK, J_FCC, J_FSC, J_FVC, J_FC, J_FV, J_OFF) = range(len(PJ))
(S_DB, S_PT, S_BETA, S_VST, S_VS, S_KSTOP, S_CSTOP, S_PUMP, S_RG, S_PC, S_LINE, S_STRIB) = range(len(PS))


def pack(p, bd):
    """The arrays the substep takes, from PlantParams ``p`` and Bodies ``bd``: (pj, ps_, bodies)."""
    pj = np.array([np.broadcast_to(np.asarray(getattr(p, k), float), (4,)) for k in PJ])
    ps_ = np.array([float(getattr(p, k)) for k in PS])
    return np.ascontiguousarray(pj), ps_, pack_bodies(bd)


def pack_bodies(bd):
    """Bodies as the flat float array :func:`rigid_body` reads (layout of BD_LEN)."""
    out = np.concatenate([np.ravel(bd.A), bd.a, bd.P, bd.E, [bd.J0, bd.g], bd.m, bd.r0,
                          np.ravel(bd.c), np.ravel(bd.mc)]).astype(float)
    assert out.shape == (BD_LEN,)
    return out


def friction_secant(qd, mu, stribeck, Fc_cyl, Fs_cyl, Fv_cyl, v_s, v_st, Fc, Fv, offset):
    """Friction torque of one joint as ``S qd + tau_0``: secant slope S >= 0 (N m s/rad) and
    offset tau_0 (N m); floats in, floats out.

    Plant law (``stribeck``; cylinder, Stribeck with stiction): tau_f = mu F(mu qd) with
    ``F(v) = (Fc + (Fs - Fc) exp(-(v/v_s)^2)) tanh(v/v_st) + Fv v``, so S = mu^2 F(v)/v.
    Model law (``ideal``): Fc s(qd) + Fv qd + offset, s linear inside +-IDEAL_SIGN_BAND.
    """
    if stribeck:
        v = mu * qd
        x = v / v_st
        th = (1.0 if abs(x) < 1e-8 else np.tanh(x) / x) / v_st  # tanh(v/v_st)/v
        level = Fc_cyl + (Fs_cyl - Fc_cyl) * np.exp(-(v / v_s) ** 2)
        return mu * mu * (level * th + Fv_cyl), 0.0
    aq = abs(qd)
    return Fc / (aq if aq > IDEAL_SIGN_BAND else IDEAL_SIGN_BAND) + Fv, offset


_geometry = jit(cylinder_geometry)
_orifice = jit(orifice_flow)
_drops = jit(land_drops)
_chamber = jit(chamber_step)
_volumes = jit(chamber_volumes)
_friction = jit(friction_secant)


@jit
def rigid_body(bd, q0, q1, q2, q3, w0, w1, w2, w3):
    """M(q) and h(q, qd) = C qd + G of eq. 1 for the summed bodies ``bd`` (pack_bodies), on floats.

    The kernel's closed form (hydrolog.model.kernel) in the link elevations phi = T q[1:]:
    ``M_phi,ij = A_ij cos(phi_i - phi_j) + delta_ij P_i``, ``J1 = sum m_b r_b^2 + J0 + sum_i E_i sin^2 phi_i``,
    ``h_phi,i = sum_j A_ij sin(phi_i - phi_j) phid_j^2 - 1/2 dJ1_i qd1^2 + g a_i cos phi_i``.

    Returns J1, the pitch block T^T M_phi T (x00, x01, x02, x11, x12, x22) and h (h0..h3).
    """
    A00, A01, A02, A10, A11, A12, A20, A21, A22 = bd[0], bd[1], bd[2], bd[3], bd[4], bd[5], bd[6], bd[7], bd[8]
    a0, a1, a2 = bd[9], bd[10], bd[11]
    P0, P1, P2 = bd[12], bd[13], bd[14]
    E0, E1, E2 = bd[15], bd[16], bd[17]
    J0, g = bd[18], bd[19]
    f1 = q1
    f2 = f1 + q2
    f3 = f2 + q3
    v1 = w1
    v2 = v1 + w2
    v3 = v2 + w3
    c1, c2, c3 = np.cos(f1), np.cos(f2), np.cos(f3)
    s1, s2, s3 = np.sin(f1), np.sin(f2), np.sin(f3)
    C12 = c1 * c2 + s1 * s2
    C13 = c1 * c3 + s1 * s3
    C23 = c2 * c3 + s2 * s3
    S12 = s1 * c2 - c1 * s2  # sin(phi1 - phi2)
    S13 = s1 * c3 - c1 * s3
    S23 = s2 * c3 - c2 * s3
    m00 = A00 + P0
    m11 = A11 + P1
    m22 = A22 + P2
    m01 = A01 * C12
    m02 = A02 * C13
    m12 = A12 * C23
    J1 = J0 + E0 * s1 * s1 + E1 * s2 * s2 + E2 * s3 * s3
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    for b in range(5):
        cb0, cb1, cb2 = bd[30 + 3 * b], bd[31 + 3 * b], bd[32 + 3 * b]
        r = bd[25 + b] + cb0 * c1 + cb1 * c2 + cb2 * c3
        J1 += bd[20 + b] * r * r
        t0 += bd[45 + 3 * b] * r
        t1 += bd[46 + 3 * b] * r
        t2 += bd[47 + 3 * b] * r
    d0 = -2.0 * s1 * t0 + 2.0 * s1 * c1 * E0
    d1 = -2.0 * s2 * t1 + 2.0 * s2 * c2 * E1
    d2 = -2.0 * s3 * t2 + 2.0 * s3 * c3 * E2
    u0 = w0 * w0
    w11, w22, w33 = v1 * v1, v2 * v2, v3 * v3
    h0 = A01 * S12 * w22 + A02 * S13 * w33 - 0.5 * d0 * u0 + g * a0 * c1
    h1 = -A10 * S12 * w11 + A12 * S23 * w33 - 0.5 * d1 * u0 + g * a1 * c2
    h2 = -A20 * S13 * w11 - A21 * S23 * w22 - 0.5 * d2 * u0 + g * a2 * c3
    # T^T X T: (k, l) entry = sum over i >= k, j >= l
    x22 = m22
    x12 = m12 + m22
    x11 = m11 + 2.0 * m12 + m22
    x02 = m02 + m12 + m22
    x01 = (m01 + m02) + (m11 + m12) + (m12 + m22)
    x00 = m00 + m11 + m22 + 2.0 * (m01 + m02 + m12)
    return (J1, x00, x01, x02, x11, x12, x22,
            (d0 * v1 + d1 * v2 + d2 * v3) * w0, h0 + h1 + h2, h1 + h2, h2)


@jit
def run_substeps(pj, ps_, bd, x, u, alpha, dt, n, diag, info):
    """Run ``n`` linearly implicit Euler substeps of ``dt`` under the held command ``u`` (4,).

    x : (21,) state, updated in place; alpha : (4,) the spool lag's 1 - exp(-dt/tau_v);
    diag : (13,) running diagnostics, updated (as :class:`hydrolog.sim.plant.PlantDiagnostics`);
    info : (6,) the last substep's draw (m^3/s), relief flow (m^3/s), |penetration| (4, m).
    """
    db = ps_[S_DB]
    pt = ps_[S_PT]
    beta = ps_[S_BETA]
    stribeck = ps_[S_STRIB] > 0.5
    v_st, v_s = ps_[S_VST], ps_[S_VS]
    k_stop, c_stop = ps_[S_KSTOP], ps_[S_CSTOP]
    pump, rg, pc = ps_[S_PUMP], ps_[S_RG], ps_[S_PC]
    cline = beta / ps_[S_LINE]
    dt2 = dt * dt
    mu = np.zeros(4)
    tau0 = np.zeros(4)
    pa_e = np.zeros(4)
    pb_e = np.zeros(4)
    KA = np.zeros(4)
    KB = np.zeros(4)
    dg = np.zeros(4)
    tau_h = np.zeros(4)
    pen = np.zeros(4)
    for _ in range(n):
        touching = False
        draw = 0.0
        g_draw = 0.0
        for i in range(4):
            # valve spool: first-order lag, exact over the step; deadband = residual spool overlap
            sp = x[16 + i] + alpha[i] * (u[i] - x[16 + i])
            x[16 + i] = sp
            if db > 0.0:
                uf = sp - db if sp > db else (sp + db if sp < -db else 0.0)
            else:
                uf = sp
            qi = x[i]
            mui, xi = _geometry(qi, pj[J_ROT, i], pj[J_PHI0, i], pj[J_AB, i], pj[J_AB2, i],
                                pj[J_2AB, i], pj[J_LEVER, i], pj[J_X0, i], pj[J_LRET, i])
            mu[i] = mui
            stroke = pj[J_STROKE, i]
            xc = 0.0 if xi < 0.0 else (stroke if xi > stroke else xi)
            Va, Vb = _volumes(xc, pj[J_DA, i], pj[J_DB, i], pj[J_AA, i], pj[J_AB_, i], stroke)
            pai, pbi = x[8 + i], x[12 + i]
            dp1, dp2 = _drops(uf, pai, pbi, x[20], pt)  # eq. 5
            kqu = pj[J_KQ, i] * uf
            Qa, ga = _orifice(kqu, dp1, P_LAMINAR)  # into chamber a
            Qb, gb = _orifice(kqu, dp2, P_LAMINAR)  # out of chamber b
            pae, pbe, Ka, Kb = _chamber(pai, pbi, Qa, Qb, ga, gb, Va, Vb, beta, pj[J_LEAK, i], dt)  # eq. 4
            KA[i] = Ka
            KB[i] = Kb
            pa_e[i] = pae
            pb_e[i] = pbe
            K = mui * mui * (Ka * pj[J_AA2, i] + Kb * pj[J_AB2_, i])  # hydraulic spring, N m/rad
            tau_h[i] = mui * (pae * pj[J_AA, i] - pbe * pj[J_AB_, i])  # eq. 2 with the step's flows
            Si, t0 = _friction(x[4 + i], mui, stribeck, pj[J_FCC, i], pj[J_FSC, i], pj[J_FVC, i], v_s, v_st,
                               pj[J_FC, i], pj[J_FV, i], pj[J_OFF, i])
            tau0[i] = t0
            dv = dt * Si + dt2 * K
            # end stops: penetration > 0 pushes out of the retracted stop, < 0 in from the extended one
            pe = (-xi if xi < 0.0 else 0.0) - (xi - stroke if xi > stroke else 0.0)
            if pe != 0.0:
                touching = True
                dv += dt * mui * mui * (c_stop + dt * k_stop)
                tau_h[i] += mui * k_stop * pe
            pen[i] = pe
            dg[i] = dv
            if uf >= 0.0:
                draw += Qa
                g_draw += ga
            else:
                draw -= Qb
                g_draw += gb
        # the velocity step: (M + dt (S + D) + dt^2 K) qd' = M qd + dt (tau_h + tau_stop - tau0 - h)
        J1, x00, x01, x02, x11, x12, x22, h0, h1, h2, h3 = rigid_body(
            bd, x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7])
        qd1, qd2, qd3 = x[5], x[6], x[7]
        r0 = J1 * x[4] + dt * (tau_h[0] - tau0[0] - h0)
        r1_ = x00 * qd1 + x01 * qd2 + x02 * qd3 + dt * (tau_h[1] - tau0[1] - h1)
        r2_ = x01 * qd1 + x11 * qd2 + x12 * qd3 + dt * (tau_h[2] - tau0[2] - h2)
        r3_ = x02 * qd1 + x12 * qd2 + x22 * qd3 + dt * (tau_h[3] - tau0[3] - h3)
        # block diagonal (1 + 3x3: the slew joint decouples, M_1j = 0): Cramer's rule on the 3x3
        a_, b_, c_ = x00 + dg[1], x01, x02
        d_, e_, f_ = x01, x11 + dg[2], x12
        g_, h_, i_ = x02, x12, x22 + dg[3]
        ei_fh, fg_di, dh_eg = e_ * i_ - f_ * h_, f_ * g_ - d_ * i_, d_ * h_ - e_ * g_
        det = a_ * ei_fh + b_ * fg_di + c_ * dh_eg
        y1 = (r1_ * ei_fh + b_ * (r3_ * f_ - r2_ * i_) + c_ * (r2_ * h_ - r3_ * e_)) / det
        y2 = (a_ * (r2_ * i_ - r3_ * f_) + r1_ * fg_di + c_ * (r3_ * d_ - r2_ * g_)) / det
        y3 = (a_ * (r3_ * e_ - r2_ * h_) + b_ * (r2_ * g_ - r3_ * d_) + r1_ * dh_eg) / det
        x[4] = r0 / (J1 + dg[0])
        x[5] = y1
        x[6] = y2
        x[7] = y3
        for i in range(4):
            x[i] = x[i] + dt * x[4 + i]
            xdot = mu[i] * x[4 + i]
            va = pa_e[i] - dt * KA[i] * pj[J_AA, i] * xdot
            vb = pb_e[i] + dt * KB[i] * pj[J_AB_, i] * xdot
            x[8 + i] = va if va > 0.0 else 0.0  # no tension in the oil
            x[12 + i] = vb if vb > 0.0 else 0.0
        # supply line: pump in, valves' draw and relief out; draw and relief taken implicitly in ps
        ps = x[20]
        num = ps + dt * cline * (pump - draw + g_draw * ps)
        den = 1.0 + dt * cline * g_draw
        ps_new = num / den
        relief = 0.0
        if ps_new > pc:
            ps_new = (num + dt * cline * rg * pc) / (den + dt * cline * rg)
            relief = rg * (ps_new - pc)
        ps = ps_new if ps_new > 0.0 else 0.0
        x[20] = ps
        # diagnostics (PlantDiagnostics)
        if draw > diag[0]:
            diag[0] = draw
        if draw > pump:
            diag[1] += dt
        if ps < diag[2]:
            diag[2] = ps
        if ps > diag[3]:
            diag[3] = ps
        if ps < pc:
            diag[4] += dt
        info[0] = draw
        info[1] = relief
        for i in range(4):
            ap = abs(pen[i]) if touching else 0.0
            info[2 + i] = ap
            if touching and pen[i] != 0.0:
                diag[5 + i] += dt
                if ap > diag[9 + i]:
                    diag[9 + i] = ap


@jit
def run_sample(pj, ps_, bd, x, u_cmd, u_max, alpha, dt, n, diag, margin, info):
    """One sample period of the plant: the command ``u_cmd`` (4,) saturated at ``u_max`` (4,)
    and held over :func:`run_substeps` (same arguments), then ``margin`` (4,) lowered to the
    pistons' distance from the nearer end (m, negative in contact) at the period's end."""
    u = np.empty(4)
    for i in range(4):
        u[i] = min(max(u_cmd[i], -u_max[i]), u_max[i])
    run_substeps(pj, ps_, bd, x, u, alpha, dt, n, diag, info)
    for i in range(4):
        _, xi = _geometry(x[i], pj[J_ROT, i], pj[J_PHI0, i], pj[J_AB, i], pj[J_AB2, i],
                          pj[J_2AB, i], pj[J_LEVER, i], pj[J_X0, i], pj[J_LRET, i])
        stroke = pj[J_STROKE, i]
        m = xi if xi < stroke - xi else stroke - xi
        if m < margin[i]:
            margin[i] = m
