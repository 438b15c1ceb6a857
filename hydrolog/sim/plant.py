"""The closed-loop plant: rigid-body arm, valve-controlled cylinders, supply line and pump.

What the plant integrates (state ``q, qd, pa, pb, spool, ps``; SI units):

- the arm (eq. 1) with the payload as a point mass that may carry its own rotational
  inertia (a sphere of radius R: 2/5 m R^2), link inertias scaled by the physical rig's
  ``inertia_scale``.  M(q) and C(q, qd) qd + G(q) come from a closed form of the
  Lagrangian of this yaw + three-pitch chain (:func:`rigid_body`), checked against
  ``rig.arm`` (itself checked against Pinocchio) in tests/sim/test_plant.py;
- per actuator the two chamber pressures (eq. 4 per chamber:
  :func:`hydrolog.model.hydraulics.pressure_rates` with the orifice flows of eq. 5,
  :func:`hydrolog.model.hydraulics.valve_flows`), the spool as a first-order lag of the
  command with a deadband (residual overlap);
- the supply line: a fixed-displacement pump of ``pump_flow`` into ``line_volume``, a relief
  valve of gain ``relief_gain`` above ``supply_pressure``; when the valves ask for more than
  the pump gives, the supply pressure sags;
- cylinder end stops as stiff spring-dampers outside ``[0, stroke]``;
- friction at the cylinder (physical rig): Stribeck with stiction,
  ``F(v) = (Fc + (Fs - Fc) exp(-(v/v_s)^2)) tanh(v/v_st) + Fv v`` with the joint's model
  friction moved to the cylinder by the moment arm at a reference pose (mid-range):
  ``Fc = Fc_joint / mu_ref``, ``Fv = Fv_joint / mu_ref^2``, ``Fs = stribeck_ratio Fc``;
  ``--ideal`` uses the model's joint friction ``Fc s(qd) + Fv qd + offset`` instead.

Integration (:func:`plant_step`): a linearly implicit Euler step of ``dt`` (<= 1 ms) on the
velocity.  The stiff couplings are taken at the end of the step: the hydraulic spring
(chamber pressure change from the piston motion, eq. 4's ``-A_O mu qd``), the orifice flow's
fall with the chamber pressure (stiff when a chamber is down to its dead volume), the friction (its
secant slope F(v)/v, which is >= 0, so friction never injects energy and sticks stably near
zero velocity), the end-stop spring and damper, and the supply line's relief and valve draw.
The orifice flows and the rigid-body terms are explicit.  Against a 20x finer step the 1 ms
step moves the joints by < 0.01 deg and the pressures by < 1 bar over 10 s of paper_p2p; it
damps the hydraulic resonance (hundreds of rad/s) more than the oil would.  :class:`Plant`
runs the same step on Python floats (:mod:`hydrolog.sim.fast`), about 3x faster.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hydrolog.model.hydraulics import P_LAMINAR
from hydrolog.model.kinematics import Geometry
from hydrolog.rig import Rig
from hydrolog.sim.perturb import PhysicalRig, nominal_rig

#: N/m and N s/m: end stop spring and damper (steel stop behind an oil cushion)
END_STOP_STIFFNESS = 5.0e7
END_STOP_DAMPING = 5.0e4
#: rad/s: in ``ideal`` mode, s(qd) of the model friction is linear inside this band
IDEAL_SIGN_BAND = 1.0e-4
#: s: the default integration step of the plant
DEFAULT_DT = 1.0e-3

_T = np.tril(np.ones((3, 3)))  # phi = T q[1:]: elevations of links 2..4 (kinematics.elevations)
_TT = np.ascontiguousarray(_T.T)
_D3 = np.diag_indices(3)
_D4 = np.diag_indices(4)
_SQRT_PLAM = math.sqrt(P_LAMINAR)
_ZERO4 = np.zeros(4)
_ZERO4.setflags(write=False)


# ====================================================================== rigid body


@dataclass(frozen=True)
class Bodies:
    """Mass properties of the 5 bodies (links 1..4, payload) for a given payload mass.

    m : ndarray, shape (5,), kg
    Ia, Ip : ndarray, shape (5,), kg m^2: inertia about the link axis / perpendicular to it, at the centroid
    r0, c : shape (5,), (5, 3), m: r_b = r0_b + sum_i c_bi cos(phi_i), z_b = h + sum_i c_bi sin(phi_i)
    A : shape (3, 3), kg m^2: A_ij = sum_b m_b c_bi c_bj;  a : shape (3,), kg m: sum_b m_b c_bi
    P : shape (3,): sum of Ip over the bodies on pitch link i;  E : shape (3,): sum of Ia - Ip there
    J0 : float, kg m^2: sum_b Ip_b;  g : m/s^2;  h : m (base height)
    """

    m: np.ndarray
    Ia: np.ndarray
    Ip: np.ndarray
    r0: np.ndarray
    c: np.ndarray
    A: np.ndarray
    a: np.ndarray
    P: np.ndarray
    E: np.ndarray
    J0: float
    g: float
    h: float
    mc: np.ndarray = field(repr=False)


def make_bodies(geom: Geometry, link_masses, link_radii, inertia_scale, load_mass, payload_radius,
                gravity) -> Bodies:
    """Build :class:`Bodies` from the links (uniform solid rods, section 2.1) and the payload.

    Parameters
    ----------
    geom : Geometry (rig.arm.geom)
    link_masses, link_radii, inertia_scale : array_like, shape (4,), kg, m, 1
    load_mass : kg;  payload_radius : m (0: a point mass, as the model has it)
    gravity : m/s^2
    """
    L = geom.lengths
    m_l = np.asarray(link_masses, float)
    r = np.asarray(link_radii, float)
    s = np.asarray(inertia_scale, float)
    m = np.append(m_l, float(load_mass))
    Ia = np.append(s * m_l * r**2 / 2, 0.4 * load_mass * payload_radius**2)
    Ip = np.append(s * m_l * (3 * r**2 + L**2) / 12, 0.4 * load_mass * payload_radius**2)
    r0, c, _ = geom.coeffs
    link = geom.body_link
    P = np.array([Ip[link == i + 1].sum() for i in range(3)])
    E = np.array([(Ia - Ip)[link == i + 1].sum() for i in range(3)])
    mc = m[:, None] * c
    return Bodies(m=m, Ia=Ia, Ip=Ip, r0=np.asarray(r0, float), c=c, A=c.T @ mc, a=mc.sum(0), P=P,
                  E=E, J0=float(Ip.sum()), g=float(gravity), h=float(geom.base_height), mc=mc)


def rigid_body(bd: Bodies, q, qd):
    """M(q) and h(q, qd) = C(q, qd) qd + G(q) of eq. 1 for the bodies ``bd``.

    From the Lagrangian ``T = 1/2 J1(q) qd1^2 + 1/2 phid^T M_phi(q) phid``, ``V = g sum m_b z_b``
    with ``phi = T q[1:]`` the link elevations:
    ``M_phi,ij = A_ij cos(phi_i - phi_j) + delta_ij P_i``,
    ``J1 = sum m_b r_b^2 + sum Ip_b + sum_i E_i sin^2 phi_i``.

    Parameters
    ----------
    q, qd : ndarray, shape (4,), rad, rad/s

    Returns
    -------
    M : ndarray, shape (4, 4), kg m^2;  h : ndarray, shape (4,), N m
    """
    phi = np.cumsum(q[1:])
    phid = np.cumsum(qd[1:])
    cp, sp = np.cos(phi), np.sin(phi)
    cc, ss = cp[:, None], sp[:, None]
    cos_ij = cc * cp + ss * sp  # cos(phi_i - phi_j)
    sin_ij = ss * cp - cc * sp  # sin(phi_i - phi_j)
    Mphi = bd.A * cos_ij
    Mphi[_D3] += bd.P
    r = bd.r0 + bd.c @ cp  # radial distance of every body from the slew axis
    J1 = bd.m @ (r * r) + bd.J0 + bd.E @ (sp * sp)
    dJ1 = -2.0 * sp * (r @ bd.mc) + 2.0 * sp * cp * bd.E  # dJ1/dphi_i
    h_phi = (bd.A * sin_ij) @ (phid * phid) - 0.5 * dJ1 * qd[0] ** 2 + bd.g * bd.a * cp
    M = np.zeros((4, 4))
    M[0, 0] = J1
    M[1:, 1:] = _TT @ Mphi @ _T
    h = np.empty(4)
    h[0] = (dJ1 @ phid) * qd[0]
    h[1:] = _TT @ h_phi
    return M, h


def mechanical_energy(bd: Bodies, q, qd) -> float:
    """Kinetic plus potential energy of the arm, J: 1/2 qd^T M(q) qd + g sum_b m_b z_b."""
    M, _ = rigid_body(bd, np.asarray(q, float), np.zeros(4))
    phi = np.cumsum(np.asarray(q, float)[1:])
    z = bd.h + bd.c @ np.sin(phi)
    return float(0.5 * qd @ M @ qd + bd.g * bd.m @ z)


def arm_rates(bd: Bodies, q, qd, tau):
    """qdd = M^-1 (tau - C qd - G), shape (4,), rad/s^2 (eq. 1 without friction)."""
    M, h = rigid_body(bd, np.asarray(q, float), np.asarray(qd, float))
    return np.linalg.solve(M, np.asarray(tau, float) - h)


# ====================================================================== parameters and state


@dataclass(frozen=True)
class PlantParams:
    """Everything :func:`plant_step` needs, as arrays of shape (4,) over joints (SI).

    Actuators: mu_fn/x_fn are the physical rig's ActuatorSet; area_a, area_b (m^2), stroke (m),
    dead_a, dead_b (m^3), leakage (m^3/(s Pa)).  Valves: kq (m^3/(s V sqrt(Pa))), tau_v (s),
    u_max (V), deadband (V).  Supply: beta (Pa), p_crack (Pa), pt (Pa), pump_flow (m^3/s),
    relief_gain (m^3/(s Pa)), line_volume (m^3).  Friction: ``stribeck`` selects the plant law
    (cylinder Fc_cyl, Fs_cyl (N), Fv_cyl (N s/m), v_s, v_st (m/s)) or the model's joint law
    (Fc (N m), Fv (N m s/rad), offset (N m)).
    """

    actuators: object
    area_a: np.ndarray
    area_b: np.ndarray
    stroke: np.ndarray
    dead_a: np.ndarray
    dead_b: np.ndarray
    leakage: np.ndarray
    kq: np.ndarray
    tau_v: np.ndarray
    u_max: np.ndarray
    deadband: float
    beta: float
    p_crack: float
    pt: float
    pump_flow: float
    relief_gain: float
    line_volume: float
    stribeck: bool
    Fc_cyl: np.ndarray
    Fs_cyl: np.ndarray
    Fv_cyl: np.ndarray
    v_s: float
    v_st: float
    Fc: np.ndarray
    Fv: np.ndarray
    offset: np.ndarray
    # actuator geometry for the hot path (see actuator_geometry)
    rotary: np.ndarray = None
    phi0: np.ndarray = None
    ab: np.ndarray = None
    ab2: np.ndarray = None
    two_ab: np.ndarray = None
    lever: np.ndarray = None
    l_retracted: np.ndarray = None
    x_rot0: np.ndarray = None
    area_a2: np.ndarray = None
    area_b2: np.ndarray = None
    k_stop: float = END_STOP_STIFFNESS
    c_stop: float = END_STOP_DAMPING


def plant_params(physical: PhysicalRig, ideal: bool = False) -> PlantParams:
    """The plant's parameters for a physical rig; ``ideal`` drops deadband and Stribeck friction."""
    rig = physical.rig
    acts = rig.actuators
    js = rig.joints
    hyd = rig.hydraulics
    q_ref = np.array([(j.q_min + j.q_max) / 2 for j in js])  # reference pose of the friction map
    mu_ref = acts.mu(q_ref)
    Fc = np.array([j.friction.coulomb for j in js])
    Fv = np.array([j.friction.viscous for j in js])
    Fc_cyl = Fc / mu_ref
    return PlantParams(
        actuators=acts, area_a=acts.area_a, area_b=acts.area_b, stroke=acts.stroke,
        dead_a=acts.dead_a, dead_b=acts.dead_b, leakage=acts.leakage,
        kq=np.array([j.valve.kq for j in js]), tau_v=np.array([j.valve.time_constant for j in js]),
        u_max=np.array([j.valve.u_max for j in js]),
        deadband=0.0 if ideal else rig.plant.valve_deadband,
        beta=hyd.bulk_modulus, p_crack=hyd.supply_pressure, pt=hyd.tank_pressure,
        pump_flow=hyd.pump_flow, relief_gain=hyd.relief_gain, line_volume=hyd.line_volume,
        stribeck=not ideal, Fc_cyl=Fc_cyl, Fs_cyl=rig.plant.stribeck_ratio * Fc_cyl,
        Fv_cyl=Fv / mu_ref**2, v_s=rig.plant.stribeck_velocity, v_st=rig.plant.stiction_velocity,
        Fc=Fc, Fv=Fv, offset=np.array([j.friction.offset for j in js]),
        rotary=acts.rotary, phi0=acts.phi0, ab=np.where(acts.rotary, 0.5, acts.a * acts.b),
        # a rotary actuator gets a dummy triangle (a = 1, b = 0.5) so that no NaN appears
        ab2=np.where(acts.rotary, 1.25, acts.a**2 + acts.b**2),
        two_ab=np.where(acts.rotary, 1.0, 2 * acts.a * acts.b), lever=acts.lever,
        l_retracted=acts.l_retracted, x_rot0=acts.stroke / 2, area_a2=acts.area_a**2,
        area_b2=acts.area_b**2,
    )


@dataclass(frozen=True)
class PlantState:
    """t : s;  q, qd : shape (4,), rad, rad/s;  pa, pb : shape (4,), Pa;  spool : shape (4,), V;  ps : Pa."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    pa: np.ndarray
    pb: np.ndarray
    spool: np.ndarray
    ps: float


@dataclass(frozen=True)
class StepInfo:
    """What one substep saw: supply draw (m^3/s, all valves), pump flow over the relief
    (m^3/s), end-stop penetration per joint (m, >0 in contact), flow per valve (m^3/s)."""

    draw: float
    relief: float
    penetration: np.ndarray


def friction_secant(p: PlantParams, qd, mu):
    """Friction torque as ``S qd + tau_0``: secant slope S >= 0 (N m s/rad) and offset tau_0 (N m).

    Plant law (cylinder, Stribeck with stiction): tau_f = mu F(mu qd), S = mu^2 F(v)/v.
    Model law (``ideal``): Fc s(qd) + Fv qd + offset, s linear inside +-IDEAL_SIGN_BAND.

    qd, mu : ndarray, shape (4,), rad/s and m/rad
    """
    if p.stribeck:
        v = mu * qd
        x = v / p.v_st
        small = np.abs(x) < 1e-8
        th_over_v = np.where(small, 1.0, np.tanh(x) / np.where(small, 1.0, x)) / p.v_st  # tanh(v/v_st)/v
        level = p.Fc_cyl + (p.Fs_cyl - p.Fc_cyl) * np.exp(-(v / p.v_s) ** 2)
        return mu * mu * (level * th_over_v + p.Fv_cyl), 0.0
    return p.Fc / np.maximum(np.abs(qd), IDEAL_SIGN_BAND) + p.Fv, p.offset


def actuator_geometry(p: PlantParams, q):
    """Moment arm mu(q) (m/rad) and piston position x(q) (m), shape (4,) each: the same as
    ActuatorSet.mu and .piston_position, in fewer operations (the substep's hot path)."""
    psi = q + p.phi0
    l_cyl = np.sqrt(p.ab2 - p.two_ab * np.cos(psi))
    mu = np.where(p.rotary, p.lever, p.ab * np.sin(psi) / l_cyl)
    x = np.where(p.rotary, p.x_rot0 + p.lever * q, l_cyl - p.l_retracted)
    return mu, x


def _solve_block(A, b):
    """Solve A y = b for the 4x4 A of the velocity step, block diagonal (1 + 3x3, the slew joint
    decouples from the pitch joints: M_1j = 0), by Cramer's rule on floats."""
    (a, b1, c), (d, e, f), (g, h, i) = A[1:, 1:].tolist()
    r0, r1, r2, r3 = b.tolist()
    ei_fh, fg_di, dh_eg = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * ei_fh + b1 * fg_di + c * dh_eg
    y1 = (r1 * ei_fh + b1 * (r3 * f - r2 * i) + c * (r2 * h - r3 * e)) / det
    y2 = (a * (r2 * i - r3 * f) + r1 * fg_di + c * (r3 * d - r2 * g)) / det
    y3 = (a * (r3 * e - r2 * h) + b1 * (r2 * g - r3 * d) + r1 * dh_eg) / det
    return np.array([r0 / A[0, 0], y1, y2, y3])


def plant_step(p: PlantParams, bd: Bodies, s: PlantState, u, dt: float):
    """Advance the plant by one linearly implicit Euler step of ``dt`` under valve command ``u``.

    Parameters
    ----------
    p : PlantParams;  bd : Bodies (with the current payload)
    s : PlantState
    u : ndarray, shape (4,), V: the command held over the step (zero-order hold)
    dt : float, s (<= 1 ms)

    Returns
    -------
    PlantState at ``s.t + dt``, StepInfo
    """
    # valve spool: first-order lag, exact over the step; deadband = residual spool overlap
    spool = s.spool + (1.0 - np.exp(-dt / p.tau_v)) * (u - s.spool)
    uf = np.sign(spool) * np.maximum(np.abs(spool) - p.deadband, 0.0) if p.deadband > 0 else spool
    q, qd, pa, pb, ps = s.q, s.qd, s.pa, s.pb, s.ps
    mu, x = actuator_geometry(p, q)
    xc = np.clip(x, 0.0, p.stroke)
    Va = p.dead_a + p.area_a * xc
    Vb = p.dead_b + p.area_b * (p.stroke - xc)
    # orifice flows of eq. 5 (Q_a into chamber a, Q_b out of chamber b); signed_sqrt(dp) written
    # as dp / sqrt(max(|dp|, P_LAMINAR)) (the same function: laminar below P_LAMINAR)
    pos = uf >= 0
    dp1 = np.where(pos, ps - pa, pa - p.pt)
    dp2 = np.where(pos, pb - p.pt, ps - pb)
    r1 = np.sqrt(np.maximum(np.abs(dp1), P_LAMINAR))
    r2 = np.sqrt(np.maximum(np.abs(dp2), P_LAMINAR))
    kqu = p.kq * uf
    Qa = kqu * dp1 / r1
    Qb = kqu * dp2 / r2
    leak = p.leakage * (pa - pb)
    # eq. 4 per chamber.  The orifice flow falls as the chamber pressure rises (dQ_a/dpa = -g_a,
    # d(-Q_b)/dpb = -g_b, g >= 0); with a small chamber this is stiff, so it is taken at the end
    # of the step: pa' = pa + dt Ka (Qa - g_a (pa' - pa) - leak - A_a xdot'), i.e. the explicit
    # form with Ka replaced by Ka / (1 + dt Ka g_a) (likewise b)
    aku = np.abs(kqu)
    g_a = aku * np.where(r1 > _SQRT_PLAM, 0.5, 1.0) / r1
    g_b = aku * np.where(r2 > _SQRT_PLAM, 0.5, 1.0) / r2
    Ka, Kb = p.beta / Va, p.beta / Vb
    Ka = Ka / (1.0 + dt * Ka * g_a)
    Kb = Kb / (1.0 + dt * Kb * g_b)
    # then pa' = pa_e - dt Ka A_a mu qd', pb' = pb_e + dt Kb A_b mu qd'
    pa_e = pa + dt * Ka * (Qa - leak)
    pb_e = pb + dt * Kb * (leak - Qb)
    K = mu * mu * (Ka * p.area_a2 + Kb * p.area_b2)  # hydraulic spring at the joint, N m/rad
    tau_h = mu * (pa_e * p.area_a - pb_e * p.area_b)  # eq. 2 with the step's flows
    S, tau0 = friction_secant(p, qd, mu)
    # end stops: penetration > 0 pushes out of the retracted stop, < 0 in from the extended one
    pen = np.maximum(-x, 0.0) - np.maximum(x - p.stroke, 0.0)
    touching = bool(pen.any())
    # the velocity step: (M + dt (S + D) + dt^2 K) qd' = M qd + dt (tau_h + tau_stop - tau0 - h)
    M, h = rigid_body(bd, q, qd)
    diag = dt * S + (dt * dt) * K
    rhs = M @ qd + dt * (tau_h - tau0 - h)
    if touching:
        contact = pen != 0.0
        diag = diag + dt * np.where(contact, mu * mu * (p.c_stop + dt * p.k_stop), 0.0)
        rhs = rhs + dt * mu * p.k_stop * pen
    A = M.copy()
    A[_D4] += diag
    qd_new = _solve_block(A, rhs)
    q_new = q + dt * qd_new
    xdot = mu * qd_new
    pa_new = np.maximum(pa_e - dt * Ka * p.area_a * xdot, 0.0)  # no tension in the oil
    pb_new = np.maximum(pb_e + dt * Kb * p.area_b * xdot, 0.0)
    # supply line: pump in, valves' draw and relief out; draw and relief taken implicitly in ps
    draw = float(np.where(pos, Qa, -Qb).sum())
    # d draw / d ps: the land fed from supply, d(dp/sqrt(max(|dp|, P_LAM)))/d dp
    g_draw = float(np.where(pos, g_a, g_b).sum())
    c = p.beta / p.line_volume
    num = ps + dt * c * (p.pump_flow - draw + g_draw * ps)
    den = 1.0 + dt * c * g_draw
    ps_new = num / den
    relief = 0.0
    if ps_new > p.p_crack:
        ps_new = (num + dt * c * p.relief_gain * p.p_crack) / (den + dt * c * p.relief_gain)
        relief = p.relief_gain * (ps_new - p.p_crack)
    ps_new = max(ps_new, 0.0)
    new = PlantState(t=s.t + dt, q=q_new, qd=qd_new, pa=pa_new, pb=pb_new, spool=spool, ps=ps_new)
    return new, StepInfo(draw=draw, relief=relief, penetration=np.abs(pen) if touching else _ZERO4)


def equilibrium_state(p: PlantParams, bd: Bodies, q, ps=None, t: float = 0.0) -> PlantState:
    """The arm at rest at ``q`` with chamber pressures that hold it against gravity.

    The holding force F_L = G / mu (eq. 2).  With a closed valve the leakage across the piston
    equalises the chambers, so the rest state has ``pa = pb = F_L / (A_a - A_b)`` where that is
    in (0, ps); otherwise the pressures are centred on half the supply (``pa + pb = ps``).
    ``ps`` defaults to the relief's standing pressure with no draw.
    """
    q = np.asarray(q, float)
    if ps is None:
        ps = p.p_crack + p.pump_flow / p.relief_gain
    _, G = rigid_body(bd, q, np.zeros(4))
    mu = p.actuators.mu(q)
    F = (G + (p.offset if not p.stribeck else 0.0)) / mu
    # leakage-consistent rest: pa = pb = F_L / (A_a - A_b), where that lies inside (0, ps);
    # otherwise (a symmetric actuator, or a pulling load) pa A_a - pb A_b = F_L with pa + pb = ps
    dA = p.area_a - p.area_b
    p_eq = F / np.where(dA > 0, dA, 1.0)
    ok = (dA > 0) & (p_eq > 0) & (p_eq < ps)
    pa_c = (F + ps * p.area_b) / (p.area_a + p.area_b)
    pa = np.where(ok, p_eq, pa_c)
    pb = np.where(ok, p_eq, ps - pa_c)
    return PlantState(t=float(t), q=q.copy(), qd=np.zeros(4), pa=pa, pb=pb, spool=np.zeros(4), ps=float(ps))


# ====================================================================== stateful plant


@dataclass
class PlantDiagnostics:
    """Running figures over a simulation (the plant's side of the acceptance checks).

    time : s simulated;  end_stop_time : ndarray (4,), s in contact with an end stop;
    max_penetration : ndarray (4,), m;  min_stop_margin : ndarray (4,), m (closest approach
    to either end, negative = contact);  max_draw : m^3/s;  over_demand_time : s with the
    valves' draw above the pump flow;  min_ps, max_ps : Pa;  pump_limited_time : s with the
    supply below the relief's cracking pressure (relief shut: all the pump's flow is used).
    """

    time: float = 0.0
    end_stop_time: np.ndarray = field(default_factory=lambda: np.zeros(4))
    max_penetration: np.ndarray = field(default_factory=lambda: np.zeros(4))
    min_stop_margin: np.ndarray = field(default_factory=lambda: np.full(4, np.inf))
    max_draw: float = 0.0
    over_demand_time: float = 0.0
    min_ps: float = np.inf
    max_ps: float = 0.0
    pump_limited_time: float = 0.0


class Plant:
    """The physical rig as a stateful object that a simulator or a rig emulator steps.

    Parameters
    ----------
    physical : PhysicalRig or Rig (a Rig is taken as it stands, unperturbed)
    load_mass : float, kg
    payload_radius : float, m: the payload as a sphere of this radius (0: a point mass)
    ideal : bool: the model's friction, no deadband (see :func:`plant_params`)
    q0 : ndarray, shape (4,), rad: start at rest here with holding pressures (default: mid-range)
    dt : float, s: integration step (<= 1 ms)
    fast : bool: run the substeps with :class:`hydrolog.sim.fast.FastStepper` (the same step on
        Python floats, about 3x faster; tests/sim/test_fast.py) instead of :func:`plant_step`
    """

    def __init__(self, physical: PhysicalRig | Rig, load_mass: float = 0.0, *, payload_radius: float = 0.0,
                 ideal: bool = False, q0=None, dt: float = DEFAULT_DT, fast: bool = True):
        if isinstance(physical, Rig):
            physical = nominal_rig(physical)
        self.physical = physical
        self.rig = physical.rig
        self.ideal = bool(ideal)
        self.dt = float(dt)
        self.payload_radius = float(payload_radius)
        self.params = plant_params(physical, ideal=self.ideal)
        self._load_mass = float(load_mass)
        self.bodies = self._bodies(self._load_mass)
        self._fast = None
        if fast:
            from hydrolog.sim.fast import FastStepper

            self._fast = FastStepper(self.params, self.bodies)
        if q0 is None:
            q0 = np.array([(j.q_min + j.q_max) / 2 for j in self.rig.joints])
        self.reset(q0)

    def _bodies(self, load_mass: float) -> Bodies:
        rig = self.rig
        return make_bodies(rig.arm.geom, [j.link.mass for j in rig.joints],
                           [j.link.radius for j in rig.joints], self.physical.inertia_scale,
                           load_mass, self.payload_radius, rig.gravity)

    @property
    def load_mass(self) -> float:
        return self._load_mass

    def set_load(self, load_mass: float) -> None:
        """Change the payload (picked up or put down) without moving the arm."""
        if float(load_mass) != self._load_mass:
            self._load_mass = float(load_mass)
            self.bodies = self._bodies(self._load_mass)
            if self._fast is not None:
                self._fast.set_bodies(self.bodies)

    def reset(self, q0, t: float = 0.0) -> None:
        """Put the arm at rest at ``q0`` with holding pressures; clear the diagnostics."""
        self.state = equilibrium_state(self.params, self.bodies, q0, t=t)
        self.diag = PlantDiagnostics()

    def step(self, u, dt: float) -> PlantState:
        """Hold valve command ``u`` (shape (4,), V) for ``dt`` seconds, in substeps of <= self.dt."""
        u = np.clip(np.asarray(u, float), -self.params.u_max, self.params.u_max)
        n = max(1, int(math.ceil(dt / self.dt - 1e-9)))
        h = dt / n
        p, bd, d = self.params, self.bodies, self.diag
        s = self.state
        if self._fast is not None:
            st = [s.q.tolist(), s.qd.tolist(), s.pa.tolist(), s.pb.tolist(), s.spool.tolist(), float(s.ps)]
            q, qd, pa, pb, spool, ps = self._fast.run(st, u.tolist(), h, n, d)
            s = PlantState(t=s.t + n * h, q=np.array(q), qd=np.array(qd), pa=np.array(pa),
                           pb=np.array(pb), spool=np.array(spool), ps=ps)
            n = 0
        for _ in range(n):
            s, info = plant_step(p, bd, s, u, h)
            if info.draw > d.max_draw:
                d.max_draw = info.draw
            if info.draw > p.pump_flow:
                d.over_demand_time += h
            if s.ps < d.min_ps:
                d.min_ps = s.ps
            if s.ps < p.p_crack:
                d.pump_limited_time += h
            if s.ps > d.max_ps:
                d.max_ps = s.ps
            if info.penetration.any():
                d.end_stop_time += h * (info.penetration > 0)
                np.maximum(d.max_penetration, info.penetration, out=d.max_penetration)
        x = p.actuators.piston_position(s.q)
        np.minimum(d.min_stop_margin, np.minimum(x, p.stroke - x), out=d.min_stop_margin)
        d.time += dt
        self.state = s
        return s

    def measure(self, rng=None, sensors=None):
        """What the rig's sensors read now (see :func:`hydrolog.sim.sensors.measure`)."""
        from hydrolog.sim.sensors import measure

        return measure(self.state, self.rig.sensors if sensors is None else sensors, rng)
