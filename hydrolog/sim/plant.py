"""The closed-loop plant: rigid-body arm, valve-controlled cylinders, supply line and pump.

What the plant integrates (state ``q, qd, pa, pb, spool, ps``; SI units):

- the arm (eq. 1) with the payload as a point mass that may carry its own rotational
  inertia (a sphere of radius R: 2/5 m R^2), link inertias scaled by the physical rig's
  ``inertia_scale``.  M(q) and C(q, qd) qd + G(q) come from the kernel's one scalar form
  (:func:`hydrolog.model.scalar.terms`, docs/kernel.md) with the bodies' masses
  (:func:`rigid_body`), checked against the kernel in tests/model/test_scalar.py;
- per actuator the two chamber pressures (eq. 4 per chamber:
  :func:`hydrolog.model.hydraulics.chamber_step` with the orifice flows of eq. 5,
  :func:`hydrolog.model.hydraulics.orifice_flow`), the spool as a first-order lag of the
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
damps the hydraulic resonance (hundreds of rad/s) more than the oil would.  The step itself
is :func:`hydrolog.sim.fast.run_substeps` (scalar code, compiled by numba when installed); this
module holds its parameters, state and diagnostics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hydrolog.model import scalar
from hydrolog.model.kernel import Kernel, MassProperties
from hydrolog.model.kinematics import Geometry
from hydrolog.rig import Rig
from hydrolog.sim import fast as fastpath
from hydrolog.sim.fast import IDEAL_SIGN_BAND
from hydrolog.sim.perturb import PhysicalRig, nominal_rig
from hydrolog.sim.sensors import measure_arrays, sensor_constants

#: N/m and N s/m: end stop spring and damper (steel stop behind an oil cushion)
END_STOP_STIFFNESS = 5.0e7
END_STOP_DAMPING = 5.0e4
#: s: the default integration step of the plant
DEFAULT_DT = 1.0e-3

_ZERO4 = np.zeros(4)
_ZERO4.setflags(write=False)


# ====================================================================== rigid body


@dataclass(frozen=True)
class Bodies:
    """The 5 bodies (links 1..4, payload) for a given payload mass.

    m : ndarray, shape (5,), kg
    kw : shape (1, len(scalar.KW)): the bodies with these masses, folded for the kernel's scalar
        form (:func:`hydrolog.model.scalar.fold`)
    c : shape (5, 3), m: z_b = h + sum_i c_bi sin(phi_i);  g : m/s^2;  h : m (base height)
    """

    m: np.ndarray
    kw: np.ndarray
    c: np.ndarray
    g: float
    h: float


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
    props = MassProperties.rods(geom, link_masses, link_radii, inertia_scale, load_mass, payload_radius)
    kern = Kernel(geom, gravity, props.ka, props.kp)
    return Bodies(m=props.m, kw=scalar.fold(kern, props.m), c=kern.c, g=float(gravity),
                  h=float(geom.base_height))


def rigid_body(bd: Bodies, q, qd):
    """M(q) and h(q, qd) = C(q, qd) qd + G(q) of eq. 1 for the bodies ``bd``, from the
    substep's own :func:`hydrolog.model.scalar.terms`.

    Parameters
    ----------
    q, qd : ndarray, shape (4,), rad, rad/s

    Returns
    -------
    M : ndarray, shape (4, 4), kg m^2;  h : ndarray, shape (4,), N m
    """
    qd = np.asarray(qd, float)
    out = scalar.output()
    scalar.terms(bd.kw, np.asarray(q, float), qd, np.zeros(4), qd, scalar.WANT_COLUMNS, out)
    x00, x01, x02, x11, x12, x22 = out[0, scalar.O_X:scalar.O_X + 6]
    M = np.zeros((4, 4))
    M[0, 0] = out[0, scalar.O_J1]
    M[1:, 1:] = [[x00, x01, x02], [x01, x11, x12], [x02, x12, x22]]
    return M, out[0, scalar.O_COL:scalar.O_COL + 4].copy()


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
    # actuator geometry as hydrolog.model.actuators.cylinder_geometry takes it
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
        **acts.geometry_args(), area_a2=acts.area_a**2, area_b2=acts.area_b**2,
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
    """Friction torque as ``S qd + tau_0`` per joint, shape (4,) each (N m s/rad, N m): the
    substep's law :func:`hydrolog.sim.fast.friction_secant` on each joint.

    qd, mu : ndarray, shape (4,), rad/s and m/rad
    """
    law = fastpath.friction_secant
    out = [law(float(qd[i]), float(mu[i]), p.stribeck, p.Fc_cyl[i], p.Fs_cyl[i], p.Fv_cyl[i], p.v_s,
               p.v_st, p.Fc[i], p.Fv[i], p.offset[i]) for i in range(4)]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


def actuator_geometry(p: PlantParams, q):
    """Moment arm mu(q) (m/rad) and piston position x(q) (m), shape (4,) each (ActuatorSet.geometry)."""
    return p.actuators.geometry(q)


def plant_step(p: PlantParams, bd: Bodies, s: PlantState, u, dt: float):
    """Advance the plant by one linearly implicit Euler step of ``dt`` under valve command ``u``
    (:func:`hydrolog.sim.fast.run_substeps`, the simulator's own step).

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
    pj, ps_, kw = fastpath.pack(p, bd)
    x = _state_vector(s)
    diag = _diag_vector(PlantDiagnostics())
    info = np.zeros(6)
    fastpath.run_substeps(pj, ps_, kw, x, np.asarray(u, float), _alpha(p, dt), float(dt), 1, diag, info)
    pen = info[2:].copy()
    return (_state_of(x, s.t + dt),
            StepInfo(draw=float(info[0]), relief=float(info[1]), penetration=pen if pen.any() else _ZERO4))


def _alpha(p: PlantParams, dt: float):
    """The spool lag's 1 - exp(-dt/tau_v) per joint, shape (4,)."""
    return np.array([1.0 - math.exp(-dt / float(tv)) for tv in p.tau_v])


def _state_vector(s: PlantState):
    return np.concatenate([s.q, s.qd, s.pa, s.pb, s.spool, [s.ps]]).astype(float)


def _state_of(x, t: float) -> PlantState:
    return PlantState(t=float(t), q=x[0:4].copy(), qd=x[4:8].copy(), pa=x[8:12].copy(), pb=x[12:16].copy(),
                      spool=x[16:20].copy(), ps=float(x[20]))


def _diag_vector(d: "PlantDiagnostics"):
    return np.concatenate([[d.max_draw, d.over_demand_time, d.min_ps, d.max_ps, d.pump_limited_time],
                           d.end_stop_time, d.max_penetration]).astype(float)


def _diag_store(v, d: "PlantDiagnostics") -> None:
    d.max_draw, d.over_demand_time, d.min_ps, d.max_ps, d.pump_limited_time = (float(x) for x in v[:5])
    d.end_stop_time[:] = v[5:9]
    d.max_penetration[:] = v[9:13]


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

    Every substep is :func:`hydrolog.sim.fast.run_substeps`.
    """

    def __init__(self, physical: PhysicalRig | Rig, load_mass: float = 0.0, *, payload_radius: float = 0.0,
                 ideal: bool = False, q0=None, dt: float = DEFAULT_DT):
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
        self._packed = fastpath.pack(self.params, self.bodies)
        self._sensors = sensor_constants(self.rig.sensors)
        self._alpha_dt = None
        self._info = np.zeros(6)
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
            self._packed = self._packed[:2] + (self.bodies.kw,)

    # the substep's flat arrays are the truth (the state vector ``_x`` at time ``_t``, the
    # running diagnostics ``_dv``); ``state`` and ``diag`` are built from them when read
    @property
    def state(self) -> PlantState:
        """The plant's state now (a PlantState; assigning one moves the plant there)."""
        if self._state is None:
            self._state = _state_of(self._x, self._t)
        return self._state

    @state.setter
    def state(self, s: PlantState) -> None:
        self._x, self._t, self._state = _state_vector(s), float(s.t), s

    @property
    def diag(self) -> PlantDiagnostics:
        """The running diagnostics (assigning a PlantDiagnostics continues from it)."""
        if self._diag_stale:
            _diag_store(self._dv, self._diag)
            self._diag_stale = False
        return self._diag

    @diag.setter
    def diag(self, d: PlantDiagnostics) -> None:
        d.min_stop_margin = np.array(d.min_stop_margin, float)
        self._diag, self._dv, self._diag_stale = d, _diag_vector(d), False

    def reset(self, q0, t: float = 0.0) -> None:
        """Put the arm at rest at ``q0`` with holding pressures; clear the diagnostics."""
        self.state = equilibrium_state(self.params, self.bodies, q0, t=t)
        self.diag = PlantDiagnostics()

    def step(self, u, dt: float) -> None:
        """Hold valve command ``u`` (shape (4,), V; saturated at the valves' limits) for ``dt``
        seconds, in substeps of <= self.dt; read the new state from :attr:`state`."""
        n = max(1, int(math.ceil(dt / self.dt - 1e-9)))
        h = dt / n
        if self._alpha_dt != h:
            self._alpha, self._alpha_dt = _alpha(self.params, h), h
        pj, ps_, kw = self._packed
        d = self._diag
        fastpath.run_sample(pj, ps_, kw, self._x, np.asarray(u, float), self.params.u_max, self._alpha, h, n,
                            self._dv, d.min_stop_margin, self._info)
        self._t = self._t + n * h
        self._state = None
        self._diag_stale = True
        d.time += dt

    def measure(self, rng=None, sensors=None, z=None):
        """What the rig's sensors read now (see :func:`hydrolog.sim.sensors.measure_arrays`;
        ``z`` the sample's standard normal draws when the caller drew them)."""
        x = self._x
        return measure_arrays(self._t, x[0:4], x[8:12], x[12:16], x[20],
                              self._sensors if sensors is None else sensors, rng, z)
