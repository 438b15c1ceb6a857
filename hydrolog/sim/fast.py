"""The plant's substep: the one path the simulator, the rig emulator and :func:`plant_step` run.

Scalar code over the four joints, compiled by numba when it is installed
(:mod:`hydrolog.compiled`), plain Python otherwise: the same source either way.  It calls the
model's own laws on floats: the actuator geometry (:func:`hydrolog.model.actuators.cylinder_geometry`),
the orifice law and chamber step of eq. 4-5 (:mod:`hydrolog.model.hydraulics`) and the plant's
friction (:func:`friction_secant`), and the rigid body of the kernel's one scalar form
(:func:`hydrolog.model.scalar.terms`, docs/kernel.md).  tests/sim/test_fast.py checks the
compiled path against plain Python.  The equations are in :mod:`hydrolog.sim.plant`.

Arrays (see :func:`pack`): ``pj`` (len(PJ), 4) per-joint parameters, rows named by :data:`PJ`;
``ps_`` (len(PS),) scalars named by :data:`PS`; ``kw`` the bodies with their masses as the
kernel's scalar form takes them (:func:`hydrolog.model.scalar.fold`); state ``x`` (21,) = q, qd, pa, pb, spool (4 each) and ps; ``diag`` (13,) named by
:data:`DIAG`; ``info`` (6,) the last substep's draw, relief and end-stop penetration.
"""

from __future__ import annotations

import numpy as np

from hydrolog.compiled import jit
from hydrolog.model.actuators import GEOMETRY_ARGS, cylinder_geometry
from hydrolog.model.hydraulics import (P_LAMINAR, chamber_step, chamber_volumes, land_drops, orifice_flow,
                                       spool_opening)
from hydrolog.model.scalar import O_COL, O_J1, O_X, OUT, WANT_COLUMNS, terms

#: rad/s: in ``ideal`` mode, s(qd) of the model friction is linear inside this band
IDEAL_SIGN_BAND = 1.0e-4

PJ = ("kq", "stroke", *GEOMETRY_ARGS, "area_a", "area_b", "area_a2", "area_b2", "dead_a", "dead_b", "leakage",
      "Fc_cyl", "Fs_cyl", "Fv_cyl", "Fc", "Fv", "offset")
PS = ("deadband", "pt", "beta", "v_st", "v_s", "k_stop", "c_stop", "pump_flow", "relief_gain",
      "p_crack", "line_volume", "stribeck")
DIAG = ("max_draw", "over_demand_time", "min_ps", "max_ps", "pump_limited_time",
        "end_stop_time_1", "end_stop_time_2", "end_stop_time_3", "end_stop_time_4",
        "max_penetration_1", "max_penetration_2", "max_penetration_3", "max_penetration_4")
_J = {k: i for i, k in enumerate(PJ)}
_S = {k: i for i, k in enumerate(PS)}
(J_KQ, J_STROKE, J_ROT, J_PHI0, J_AB, J_AB2, J_2AB, J_LEVER, J_X0, J_LRET, J_AA, J_AB_, J_AA2, J_AB2_,
 J_DA, J_DB, J_LEAK, J_FCC, J_FSC, J_FVC, J_FC, J_FV, J_OFF) = range(len(PJ))
(S_DB, S_PT, S_BETA, S_VST, S_VS, S_KSTOP, S_CSTOP, S_PUMP, S_RG, S_PC, S_LINE, S_STRIB) = range(len(PS))


def pack(p, bd):
    """The arrays the substep takes, from PlantParams ``p`` and Bodies ``bd``: (pj, ps_, kw)
    (``kw`` the bodies with their masses as the kernel's scalar form takes them: ``Bodies.kw``)."""
    pj = np.array([np.broadcast_to(np.asarray(getattr(p, k), float), (4,)) for k in PJ])
    ps_ = np.array([float(getattr(p, k)) for k in PS])
    return np.ascontiguousarray(pj), ps_, bd.kw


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
_opening = jit(spool_opening)
_chamber = jit(chamber_step)
_volumes = jit(chamber_volumes)
_friction = jit(friction_secant)


@jit
def run_substeps(pj, ps_, kw, x, u, alpha, dt, n, diag, info):
    """Run ``n`` linearly implicit Euler substeps of ``dt`` under the held command ``u`` (4,).

    kw : the bodies with their masses, folded (:func:`hydrolog.model.scalar.fold`, one weight set);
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
    rb = np.zeros((1, OUT))  # the rigid body (hydrolog.model.scalar.terms)
    zero = np.zeros(4)
    for _ in range(n):
        touching = False
        draw = 0.0
        g_draw = 0.0
        for i in range(4):
            # valve spool: first-order lag, exact over the step; deadband = residual spool overlap
            sp = x[16 + i] + alpha[i] * (u[i] - x[16 + i])
            x[16 + i] = sp
            uf = _opening(sp, db)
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
        terms(kw, x[0:4], x[4:8], zero, x[4:8], WANT_COLUMNS, rb)  # M and h = C qd + G (qdd = 0)
        J1 = rb[0, O_J1]
        x00, x01, x02, x11, x12, x22 = rb[0, O_X], rb[0, O_X + 1], rb[0, O_X + 2], rb[0, O_X + 3], rb[0, O_X + 4], rb[0, O_X + 5]
        h0, h1, h2, h3 = rb[0, O_COL], rb[0, O_COL + 1], rb[0, O_COL + 2], rb[0, O_COL + 3]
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
def run_sample(pj, ps_, kw, x, u_cmd, u_max, alpha, dt, n, diag, margin, info):
    """One sample period of the plant: the command ``u_cmd`` (4,) saturated at ``u_max`` (4,)
    and held over :func:`run_substeps` (same arguments), then ``margin`` (4,) lowered to the
    pistons' distance from the nearer end (m, negative in contact) at the period's end."""
    u = np.empty(4)
    for i in range(4):
        u[i] = min(max(u_cmd[i], -u_max[i]), u_max[i])
    run_substeps(pj, ps_, kw, x, u, alpha, dt, n, diag, info)
    for i in range(4):
        _, xi = _geometry(x[i], pj[J_ROT, i], pj[J_PHI0, i], pj[J_AB, i], pj[J_AB2, i],
                          pj[J_2AB, i], pj[J_LEVER, i], pj[J_X0, i], pj[J_LRET, i])
        stroke = pj[J_STROKE, i]
        m = xi if xi < stroke - xi else stroke - xi
        if m < margin[i]:
            margin[i] = m
