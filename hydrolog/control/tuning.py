"""Gains from the rig file: DIARC's k1, k2, k3, gamma1, gamma2, d1_max, d2_max and C1's PID gains.

The rule (docs/tuning.md) reads only the rig file: the sample time Ts, each valve's spool lag
tau_v, and, over each joint's workspace and the payload range [0, payload_max], the joint's
inertia M_ii(q, m) and hydraulic natural frequency omega_h(q, m) (from the bulk modulus, the
chamber volumes, the piston areas and the moment arm mu(q)).  It is the standard backstepping
bandwidth separation (position loop < velocity loop, force loop below the sampling and the valve,
each well below the hydraulic resonance), written per joint:

    omega_v = N_LEAD / tau_v                                           the valve through the valve-lag compensation
    valve_lead = N_LEAD = 3                                            (hydrolog.control.valve_lag): spool lag tau_v / 3
    omega_1 = min(c_s / Ts, omega_h,min / 4, omega_v / 3.5)            position loop, 1/s
    k1      = omega_1                                                  eq. 11: Z2 = Z1' + k1 Z1
    omega_2 = 2 omega_1, zeta_2 = 0.4                                  velocity loop with d1_hat's integral
    omega_3 = min(1 / Ts, omega_v)                                     force loop, 1/s (locked piston)
    k2      = min(2 zeta_2 omega_2 M_max,                              eq. 15, 17: M Z2' = -k2 Z2 - d1~ + ...
                  min M_ii omega_h / (2 |T_v(omega_h)|))               the velocity loop's gain at every pose's
                                                                       resonance <= 1/2 (T_v: the tracker's
                                                                       velocity response, filters.py)
    k3      = beta_min_ratio omega_3                                   eq. 21 (k3 as a rate, see diarc.py)
    gamma1  = omega_2^2 M_max                                          eq. 25: M s^2 + k2 s + gamma1, heaviest pose
    gamma2  = k3 theta2max omega_z2                                    eq. 25: d2_hat's PI zero omega_z2,
      omega_z2 = min(omega_3 / 10, omega_1 / 2)                        below omega_3 and omega_1;
      omega_z2 = min(omega_3 / 4, omega_2)                             on a joint no gravity loads (G = 0) whose
                                                                       omega_1 < omega_3 / 4: above the position loop
    d1_max  = Fc + tol_m max_q |G_links(q)|                            eq. 23, 25: friction + link-gravity error
                                                                       (tol_m: the file's tolerances.link_mass)
    d2_max  = r_2 Q_L,full                                             eq. 23, 25: a small share of the valve's load flow
    velocity_bandwidth = min(0.625 / Ts, 3 max_j omega_2)              the qd tracker: poles at exp(-0.625) per sample,
                                                                       within 3 velocity loops (10 deg of lag there)
    deadband_comp = u_db                                               the inverse of the valves' stated overlap
                                                                       (hydraulics.valve_deadband, V): the centre
                                                                       of the band the real valves lie in

and for C1 (no model, only the valve): kff from the valve's flow gain, kp = omega_c kff,
ki = kp / T_i, kd = kp Ts / 4 (:func:`derive_pid`).

Pure numerics: rig in, numbers and one explanation per number out; no file is read or written
here (``hydrolog tune`` writes them: :func:`tuned_config_toml`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from hydrolog.control.filters import velocity_response
from hydrolog.control.gains import GAIN_NAMES, DiarcGains, PIDGains
from hydrolog.model.hydraulics import a_o

#: position loop: k1 Ts at most this (a flow-driven position loop sampled with a zero-order hold
#: rings above k1 Ts ~ 1; 0.4 keeps a phase margin for the velocity estimate's lag)
C_SAMPLE = 0.4
#: position loop at least this far below the lowest hydraulic natural frequency, so that the velocity
#: loop (N_VELOCITY omega_1) sits an octave below it (bandwidth separation).  DIARC's flow term
#: A_O mu qd and the force loop cancel most of the oil spring, so the resonance bounds the motion loops
#: only through what the cancellation leaves (valve-flow and bulk-modulus error, the velocity
#: estimate's lag); a velocity loop at 0.8 omega_h (N_HYDRAULIC 2.5) rang on drawn rigs
#: (benchmarks/heldout_rigs.py), 0.5 omega_h did not
N_HYDRAULIC = 4.0
#: and this far below the valve's spool bandwidth 1/tau_v (the spool lag costs the position loop
#: atan(1 / 3.5) = 16 deg of phase, the velocity loop 30 deg).  The valves' flow-gain spread
#: (tolerances.valve_flow, +-10 %) leaves a tracking error of about spread x qd / k1 that no model
#: term removes (d2_hat's integral is slower than the motion, but on a slow slew: N_GAMMA2_FREE), so a
#: valve-bound k1 pays for every octave of margin in degrees: 5 left valve-bound joints at 0.22-0.27 deg
#: (docs/drawn-rigs.md, "The valves' flow-gain spread and k1")
N_VALVE = 3.5
#: velocity loop (Z2 with d1_hat's integral): natural frequency N_VELOCITY omega_1, damping ZETA_2
N_VELOCITY = 2.0
ZETA_2 = 0.4
#: k2 at most M_ii omega_h / (N_K2 |T_v(omega_h)|) in every pose: the velocity loop's gain at each
#: pose's hydraulic resonance (through the tracker's response T_v there) at most 1 / N_K2 (6 dB)
N_K2 = 2.0
#: gamma2: integral zero of the force loop this many times below omega_3
N_GAMMA2 = 10.0
#: and this many times below the position loop omega_1 (d2_hat is a slow flow bias: its integral must
#: not compete with the motion loops it serves; at 10 ms sampling omega_3 / 10 reaches omega_1)
N_GAMMA2_POSITION = 2.0
#: but on a joint that no gravity loads (G(q, m) = 0 over the workspace and payload range: a slew about
#: a vertical axis) whose position loop is slower than omega_3 / N_GAMMA2_FREE, d2_hat's zero goes to
#: min(omega_3 / N_GAMMA2_FREE, omega_2): above the position loop, which otherwise carries the flow
#: error d2_hat exists for (eq. 23: the valves' flow-gain spread, the overlap the inverse misses) as
#: about spread x qd / k1, and a PI margin below the force loop (atan(1/4) = 14 deg of its phase).  A
#: gravity-loaded joint keeps the slow zero: its force loop sees the static torque error (payload
#: and link gravity, eq. 23's d1) as a force error Z3 until d1_hat takes it up, and a d2_hat as fast as
#: d1_hat winds up on it (docs/drawn-rigs.md, "d2_hat's integral on a soft slew")
N_GAMMA2_FREE = 4.0
#: |G| below this (N m) over the scan: the joint carries no gravity
G_FREE = 1e-9
#: d2_max: share of each valve's full load flow (u_max, mid-stroke, half the supply drop per land)
D2_SHARE = 0.015
#: the velocity tracker's bandwidth times Ts (its poles at exp(-0.625) per sample: the lab set's 25 rad/s
#: at 25 ms).  A fixed 25 rad/s at 10 ms sampling sits on the velocity loop (omega_2 = 24.5 rad/s on
#: bench4dof's joint 1) and its lag then costs the loop C2 runs as designed (docs/tuning.md, "Joint 1")
TRACKER_PER_SAMPLE = 0.625
#: but at most this many times the fastest velocity loop omega_2: there the tracker's velocity lags by 10 deg
#: (gain 1.2, filters.velocity_response).  At fast sampling (1-2 ms) 0.625 / Ts puts the tracker a decade
#: and more above every loop it serves, where all it adds is the angle sensor's noise (its velocity noise
#: grows as bandwidth^1.5) and the hydraulic resonance it passes, which caps k2 (docs/tuning.md, "The
#: velocity tracker at fast sampling")
N_TRACKER = 3.0
#: the valve-lag compensation (hydrolog.control.valve_lag): each spool driven as a lag tau_v / N_LEAD
#: would move, so the loops see a valve N_LEAD times faster (omega_v,eff = N_LEAD / tau_v in the k1 and
#: omega_3 ceilings below; C1 keeps the valve as it is).  Its gain on a change of command is a_f / a_v
#: (valve_lag.py): N_LEAD for a spool much slower than the sampling, 1 for one much faster; a stated
#: spool lag off by 30-40 % keeps most of the gain (docs/drawn-rigs.md, "The valves' spool lag")
N_LEAD = 3.0
#: grid points per joint over its range for the workspace scan (4-D grid: GRID**4 poses)
GRID = 7

#: C1: velocity-loop crossover at most this times the sampling rate 1/Ts (13.6 rad/s at 25 ms; the
#: lab set's 11 rad/s gave 20-60 % more error on paper_sim on every rig of recipes/rigs)
PID_C_SAMPLE = 0.34
#: and below omega_h,min / PID_N_HYDRAULIC and omega_v / PID_N_VALVE
PID_N_HYDRAULIC = 4.0
PID_N_VALVE = 6.0
#: C1 integral time, s (ki = kp / PID_TI)
PID_TI = 3.0
#: land drop the feed-forward assumes, as a share of (ps - pt): half on each land, as at no load
#: (lab4dof's hand-tuned set took 3 MPa = 0.39 of its 7.7 MPa; with 0.5 C1's max error falls by
#: 30-45 % on paper_sim on every rig of recipes/rigs, lab4dof included)
PID_DP_SHARE = 0.5


@dataclass(frozen=True)
class JointScan:
    """What the rule reads from the rig over the workspace x payload range, each shape (4,).

    M_min, M_max : kg m^2, diagonal of M(q) with payload 0 .. payload_max
    omega_h_min, omega_h_max : rad/s, sqrt(beta A_O mu^2 / M_ii)
    M_grid, omega_h_grid : shape (P, 4), the same at each of the P = 2 grid^4 (pose, payload) points
    mu_min, mu_max : m/rad;  G_links_max : N m (gravity of the links alone, no payload)
    omega_v : rad/s, 1/tau_v;  Q_L_full : m^2/s, the valve's load flow at u_max, mid-stroke
    G_max : N m, max |G(q, m)| with the payload 0 .. payload_max (0 on a slew about a vertical axis)
    """

    M_min: np.ndarray
    M_max: np.ndarray
    omega_h_min: np.ndarray
    omega_h_max: np.ndarray
    mu_min: np.ndarray
    mu_max: np.ndarray
    G_links_max: np.ndarray
    omega_v: np.ndarray
    Q_L_full: np.ndarray
    M_grid: np.ndarray
    omega_h_grid: np.ndarray
    G_max: np.ndarray


def scan_joints(rig, grid: int = GRID) -> JointScan:
    """Scan each joint's inertia and hydraulic frequency over the workspace and payload range.

    The poses are the ``grid``^4 points of the joint-range box; the payloads 0 and
    ``rig.payload_max`` (M is affine in m_t, eq. 3, so its extremes are at the ends).
    omega_h = sqrt(beta A_O mu^2 / M_ii): the oil columns' stiffness beta A_O mu^2 (eq. 4,
    N m/rad) against the joint's own inertia.
    """
    acts, arm = rig.actuators, rig.arm
    beta = rig.hydraulics.bulk_modulus
    axes = [np.linspace(j.q_min, j.q_max, grid) for j in rig.joints]
    mu_min = np.full(4, np.inf)
    mu_max = np.zeros(4)
    g_max = np.zeros(4)
    gm_max = np.zeros(4)
    Ms, ws = [], []
    for q in itertools.product(*axes):
        q = np.array(q)
        Va, Vb = acts.chamber_volumes(acts.piston_position(q))
        k_h = beta * a_o(Va, Vb, acts.area_a, acts.area_b) * acts.mu(q) ** 2  # eq. 4: N m/rad
        mu = acts.mu(q)
        mu_min, mu_max = np.minimum(mu_min, mu), np.maximum(mu_max, mu)
        g_max = np.maximum(g_max, np.abs(arm.gravity(q, 0.0)))
        gm_max = np.maximum(gm_max, np.abs(arm.gravity(q, rig.payload_max)))  # G is affine in m_t (eq. 3)
        for m in (0.0, rig.payload_max):
            M = np.diag(arm.mass_matrix(q, m))
            Ms.append(M)
            ws.append(np.sqrt(k_h / M))
    M_grid, w_grid = np.array(Ms), np.array(ws)
    omega_v = np.array([1.0 / j.valve.time_constant for j in rig.joints])
    # eq. 5 at u_max, mid-stroke, half the supply-to-tank drop on each land
    h = rig.hydraulics
    Va, Vb = acts.chamber_volumes(acts.stroke / 2)
    kq = np.array([j.valve.kq for j in rig.joints])
    u_max = np.array([j.valve.u_max for j in rig.joints])
    q_full = (acts.area_a / Va + acts.area_b / Vb) * kq * u_max * np.sqrt((h.supply_pressure - h.tank_pressure) / 2)
    return JointScan(M_grid.min(0), M_grid.max(0), w_grid.min(0), w_grid.max(0), mu_min, mu_max, g_max, omega_v,
                     q_full, M_grid, w_grid, np.maximum(g_max, gm_max))


@dataclass(frozen=True)
class TunedDiarc:
    """The derived DIARC gain set, its bounds (each a tuple of 4) and, per name, how each number
    was found."""

    gains: DiarcGains
    d1_max: tuple[float, ...]
    d2_max: tuple[float, ...]
    #: rad/s, the alpha-beta-gamma tracker of qd (one for all joints)
    velocity_bandwidth: float
    why: dict
    scan: JointScan
    #: V, the valve-deadband inverse (control/law.py valve_command); None: the rig file states no
    #: overlap (``hydraulics.valve_deadband``) and the controller keeps its config's figure
    deadband_comp: float | None = None
    #: per joint: in the class whose d2_hat zero the rule raises (no gravity, omega_1 < omega_3 / N_GAMMA2_FREE)
    free: tuple[bool, ...] = (False,) * 4
    #: tau_v / tau_f of the valve-lag compensation (DiarcConfig.valve_lead, hydrolog.control.valve_lag)
    valve_lead: float = N_LEAD


def _t(x) -> tuple[float, ...]:
    return tuple(float(v) for v in x)


def _sig(x, n: int = 3) -> float:
    """``x`` rounded to ``n`` significant digits (the gains are written to a file people read)."""
    x = float(x)
    return 0.0 if x == 0 else float(f"{x:.{n}g}")


def derive_diarc(rig, beta_min_ratio: float = 0.7, raise_free_zero: bool = True) -> TunedDiarc:
    """DIARC (C2 / C3) gains for ``rig`` by the rule of docs/tuning.md.

    Parameters
    ----------
    rig : hydrolog.rig.Rig
    beta_min_ratio : the bulk modulus's lower bound / nominal (DiarcConfig.beta_min_ratio):
        theta2max = 1 / (beta_min_ratio beta), eq. 21
    raise_free_zero : on a joint no gravity loads whose position loop is below omega_3 /
        N_GAMMA2_FREE (``TunedDiarc.free``), d2_hat's integral zero goes up to min(omega_3 /
        N_GAMMA2_FREE, omega_2) (the rule); False keeps every joint's slow zero (what
        ``hydrolog tune --verify`` may choose for a rig, :mod:`hydrolog.sim.verify`)

    Returns
    -------
    TunedDiarc : ``gains`` (hydrolog.control.gains.DiarcGains: k1 1/s, k2 N m s/rad, k3 1/s in
        rate form, gamma1 N m/rad, gamma2 m^2/(s^2 N)), d1_max (N m), d2_max (m^2/s), each
        shape (4,), rounded to 3 significant digits; ``why`` holds one sentence per name and joint.
    """
    s = scan_joints(rig)
    Ts = rig.sample_time
    beta = rig.hydraulics.bulk_modulus
    theta2max = 1.0 / (beta_min_ratio * beta)  # eq. 21
    # position loop omega_1: the slowest of three ceilings (bandwidth separation)
    w_v = N_LEAD * s.omega_v  # the valve as the loops see it through the valve-lag compensation
    ceil = np.vstack([np.full(4, C_SAMPLE / Ts), s.omega_h_min / N_HYDRAULIC, w_v / N_VALVE])
    which = np.argmin(ceil, 0)
    w1 = np.array([_sig(x) for x in ceil.min(0)])
    k1 = w1  # eq. 11: Z1 decays at k1 once Z2 = 0
    # velocity loop with d1_hat's integral (eq. 17, 25): M Z2' = -k2 Z2 - d1~, d1_hat' = gamma1 Z2, i.e.
    # M s^2 + k2 s + gamma1 = M (s^2 + 2 zeta_2 omega_2 s + omega_2^2) in the heaviest pose, with
    # omega_2 = N_VELOCITY omega_1 (one step of bandwidth separation) and damping ZETA_2; lighter poses
    # are faster and better damped
    w2 = N_VELOCITY * w1
    w3 = np.minimum(1.0 / Ts, w_v)  # force loop: a flow into a locked piston integrates (eq. 4)
    # the velocity estimate: as fast as the sampling allows, up to N_TRACKER times the fastest velocity loop
    w_track = _sig(min(TRACKER_PER_SAMPLE / Ts, N_TRACKER * w2.max()))
    # eq. 15: F_Lds1 = -k2 mu^-1 Z2.  k2 is set in the heaviest pose; in a pose of inertia M_ii the
    # velocity loop's gain at that pose's resonance omega_h is k2 / (M_ii omega_h) times what the
    # velocity estimate passes there (|T_v|, the tracker's response): it grows as 1 / sqrt(M_ii) in
    # lighter poses.  Keep it at most 1 / N_K2 in every pose and payload of the scan:
    # k2 <= M_ii omega_h / (N_K2 |T_v(omega_h)|)
    T_v = velocity_response(w_track, Ts, s.omega_h_grid)
    k2_cap = (s.M_grid * s.omega_h_grid / (N_K2 * T_v)).min(0)
    k2_heavy = 2 * ZETA_2 * w2 * s.M_max
    k2 = np.array([_sig(x) for x in np.minimum(k2_heavy, k2_cap)])
    k3 = np.array([_sig(x) for x in beta_min_ratio * w3])  # eq. 21: k3 theta2max / theta2 = omega_3
    gamma1 = np.array([_sig(x) for x in w2**2 * s.M_max])  # eq. 25: d1_hat' = gamma1 Z2
    k3_si = k3 * theta2max  # the flow per newton of Q_Lds1 (diarc.py: k3 / theta2max with k3 = rate theta2max^2)
    wz2 = np.minimum(w3 / N_GAMMA2, w1 / N_GAMMA2_POSITION)  # d2_hat's integral zero, 1/s
    # a joint no gravity loads, whose position loop is slower than omega_3 / N_GAMMA2_FREE: the zero above
    # the position loop, at the velocity loop's omega_2, a PI margin below the force loop
    free = (s.G_max < G_FREE) & (w1 < w3 / N_GAMMA2_FREE)
    raised = free & bool(raise_free_zero)
    wz2 = np.where(raised, np.maximum(wz2, np.minimum(w3 / N_GAMMA2_FREE, w2)), wz2)
    gamma2 = np.array([_sig(x) for x in k3_si * wz2])  # eq. 25: PI zero gamma2 / k3_si = wz2
    Fc = np.array([j.friction.coulomb for j in rig.joints])
    # eq. 23: |d1| <= Fc + |G~|: seal friction beyond the model's (breakaway, Stribeck) and the link
    # gravity the file may be off by (its own tolerances.link_mass: the link masses are not estimated)
    tol_m = rig.tolerances.link_mass
    d1 = np.array([_sig(x) for x in Fc + tol_m * s.G_links_max])
    d2 = np.array([_sig(x) for x in D2_SHARE * s.Q_L_full])  # eq. 23: |d2| a small share of what the valve gives
    names = ("sampling", "hydraulic resonance", "valve")
    why = {"k1": [], "k2": [], "k3": [], "gamma1": [], "gamma2": [], "d1_max": [], "d2_max": []}
    for i in range(4):
        why["k1"].append(
            f"omega_1 = min({C_SAMPLE}/Ts = {ceil[0, i]:.3g}, omega_h,min/{N_HYDRAULIC:g} = {ceil[1, i]:.3g} "
            f"(omega_h,min {s.omega_h_min[i]:.3g} rad/s), omega_v/{N_VALVE:g} = {ceil[2, i]:.3g} (omega_v = "
            f"{N_LEAD:g}/tau_v = {w_v[i]:.3g} rad/s with the valve-lag compensation)) 1/s: "
            f"set by the {names[which[i]]}")
        heavy = (f"2 zeta_2 omega_2 M_max = 2 x {ZETA_2:g} x {w2[i]:.3g} 1/s x {s.M_max[i]:.3g} kg m^2 = "
                 f"{k2_heavy[i]:.3g} (omega_2 = {N_VELOCITY:g} omega_1; M_ii {s.M_min[i]:.3g}..{s.M_max[i]:.3g} "
                 "over the workspace and payload range)")
        why["k2"].append(f"min({heavy}, min M_ii omega_h / ({N_K2:g} |T_v(omega_h)|) = {k2_cap[i]:.3g} over the "
                         "poses and payloads: the velocity loop's gain at each pose's hydraulic resonance, "
                         "through the velocity tracker's response T_v, at most 1/2)"
                         + ("" if k2_cap[i] < k2_heavy[i] else ": the heaviest pose sets it"))
        why["k3"].append(f"beta_min_ratio min(1/Ts, omega_v = {N_LEAD:g}/tau_v) = {beta_min_ratio:g} x {w3[i]:.3g}: force-loop "
                         f"rate omega_3 = {w3[i]:.3g} 1/s")
        why["gamma1"].append(f"omega_2^2 M_max = {w2[i]:.3g}^2 x {s.M_max[i]:.3g} (the velocity loop's "
                             f"integral, natural frequency omega_2, damping {ZETA_2:g} in the heaviest pose)")
        if raised[i]:
            why["gamma2"].append(f"k3 theta2max min(omega_3/{N_GAMMA2_FREE:g}, omega_2) = {k3_si[i]:.3g} x {wz2[i]:.3g} "
                                 "(no gravity on this joint and its position loop below omega_3/"
                                 f"{N_GAMMA2_FREE:g}: d2_hat's integral zero above the position loop, at the "
                                 "velocity loop, a PI margin below the force loop)")
        else:
            why["gamma2"].append(f"k3 theta2max min(omega_3/{N_GAMMA2:g}, omega_1/{N_GAMMA2_POSITION:g}) = "
                                 f"{k3_si[i]:.3g} x {wz2[i]:.3g} (d2_hat's integral zero a decade below the force "
                                 "loop and below the position loop"
                                 + (f"; kept so on this slew, where the rule would raise it to min(omega_3/"
                                    f"{N_GAMMA2_FREE:g}, omega_2), since the rig's own simulation ran it better "
                                    "(hydrolog tune --verify)" if free[i] else "") + ")")
        why["d1_max"].append(f"Fc + tolerances.link_mass max|G_links| = {Fc[i]:.3g} + {tol_m:g} x "
                             f"{s.G_links_max[i]:.3g} N m (seal friction the model lacks, link gravity error)")
        why["d2_max"].append(f"{D2_SHARE:g} x full load flow {s.Q_L_full[i]:.3g} m^2/s (u_max, mid-stroke)")
    why["velocity_bandwidth"] = (f"min({TRACKER_PER_SAMPLE:g} / Ts = {TRACKER_PER_SAMPLE / Ts:.3g}, {N_TRACKER:g} max "
                                 f"omega_2 = {N_TRACKER * w2.max():.3g}) = {w_track:.3g} rad/s: the tracker's poles "
                                 f"at exp(-{TRACKER_PER_SAMPLE:g}) per sample where the sampling sets it, above the "
                                 f"velocity loop; no faster than {N_TRACKER:g} times the fastest velocity loop, where "
                                 "its lag is 10 deg (a faster one adds only the angle sensor's noise and passes "
                                 "the hydraulic resonance, which caps k2)")
    why["valve_lead"] = (f"N_LEAD = {N_LEAD:g}: each spool driven as a lag tau_v/{N_LEAD:g} would move "
                         "(hydrolog.control.valve_lag; tau_v = valve.time_constant "
                         + ", ".join(f"{j.valve.time_constant:.3g}" for j in rig.joints)
                         + " s), the valve the k1 and omega_3 ceilings above see")
    db, why["deadband_comp"] = derive_deadband_comp(rig)
    gains = DiarcGains(k1=_t(k1), k2=_t(k2), k3=_t(k3), gamma1=_t(gamma1), gamma2=_t(gamma2))
    return TunedDiarc(gains, _t(d1), _t(d2), w_track, why, s, db, tuple(bool(x) for x in free), N_LEAD)


def derive_deadband_comp(rig) -> tuple[float | None, str]:
    """The valve-deadband inverse (V) from the rig file's stated overlap, and how it was found.

    deadband_comp = u_db, the valves' overlap as the file states it (``hydraulics.valve_deadband``,
    the datasheet figure, V), the centre of the band ``tolerances.valve_deadband`` the real valves
    lie in: the inverse U + deadband_comp tanh(U / width) (control/law.py) is then at most tol / (1 - tol)
    above the real overlap and tol / (1 + tol) below it.  The band's low edge, which never
    over-compensates, was tried and dropped: on the drawn development rigs an inverse 22-33 % short
    of the real overlap cost a cylinder slew's joint 1 +75 % of max error, one 25 % over it +13-30 %
    without any limit cycle (docs/tuning.md, "The valve deadband").  Returns (None, why) when the
    file states no overlap.
    """
    u_db = rig.hydraulics.valve_deadband
    if u_db is None:
        return None, ("the rig file states no valve overlap (hydraulics.valve_deadband): "
                      "the controller config's deadband_comp is kept")
    tol = rig.tolerances.valve_deadband
    return _sig(u_db), (
        f"hydraulics.valve_deadband = {u_db:g} V, the valves' stated overlap (the real ones within "
        f"+-{100 * tol:g} %, tolerances.valve_deadband): the band's centre, since a short inverse costs "
        "more than a long one")


@dataclass(frozen=True)
class TunedPid:
    """Derived C1 gains and how each was found (``why``: per gain name, one sentence per joint)."""

    gains: PIDGains
    why: dict


def derive_pid(rig, scan: JointScan | None = None) -> TunedPid:
    """C1 gains for ``rig`` (docs/tuning.md, "C1").

    kff = mu_mid A_a / (kq sqrt(dp)) V s/rad: the volts that make a joint velocity of 1 rad/s at
    mid-range with a land drop dp = PID_DP_SHARE (ps - pt) (eq. 5 with the piston's own flow);
    kp = omega_c kff with omega_c = min(PID_C_SAMPLE / Ts, omega_h,min / 4, omega_v / 6): a
    velocity-loop crossover omega_c; ki = kp / PID_TI; kd = kp Ts / 4; i_max = u_max / 2;
    deriv_tau = 2 Ts.
    """
    s = scan if scan is not None else scan_joints(rig)
    Ts = rig.sample_time
    acts = rig.actuators
    mid = np.array([(j.q_min + j.q_max) / 2 for j in rig.joints])
    h = rig.hydraulics
    dp = PID_DP_SHARE * (h.supply_pressure - h.tank_pressure)
    kq = np.array([j.valve.kq for j in rig.joints])
    u_max = np.array([j.valve.u_max for j in rig.joints])
    kff = acts.mu(mid) * acts.area_a / (kq * np.sqrt(dp))  # eq. 5: u = A_a mu qd / (kq sqrt(dp))
    ceil = np.vstack([np.full(4, PID_C_SAMPLE / Ts), s.omega_h_min / PID_N_HYDRAULIC, s.omega_v / PID_N_VALVE])
    wc = ceil.min(0)
    kp = wc * kff
    ki = kp / PID_TI
    kd = kp * Ts / 4
    r = lambda a: tuple(_sig(x) for x in a)  # noqa: E731
    why = {"kff": [f"mu_mid A_a / (kq sqrt({dp / 1e6:.3g} MPa)) = {kff[i]:.3g} V s/rad" for i in range(4)],
           "kp": [f"omega_c kff, omega_c = min({PID_C_SAMPLE}/Ts, omega_h,min/{PID_N_HYDRAULIC:g}, "
                  f"omega_v/{PID_N_VALVE:g}) = {wc[i]:.3g} rad/s" for i in range(4)],
           "ki": [f"kp / {PID_TI:g} s" for _ in range(4)],
           "kd": [f"kp Ts / 4 = {kp[i]:.3g} x {Ts:g} / 4" for i in range(4)]}
    return TunedPid(PIDGains(r(kp), r(ki), r(kd), r(kff), r(u_max / 2), _sig(2 * Ts)), why)


# ---------------------------------------------------------------- the file `hydrolog tune` writes


def _vec(x) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in x) + "]"


def tuned_config_toml(rig, common: dict, pid: bool = True, raise_free_zero: bool = True, notes=()) -> str:
    """The text of a diarc.toml for ``rig``: the derived set ``[derived]``, its bounds in
    ``[common]`` (other common values as given), ``rig = rig.name`` so that the controller takes
    it as this rig's own set, a comment per number saying how it was derived; and, with ``pid``,
    the derived C1 gains as comments (their own file is pid.toml's form).

    ``common`` : the [common] values to keep (those of the default diarc.toml); its d1_max, d2_max and
    velocity_bandwidth (and valve_lead) are replaced by the derived ones.  ``raise_free_zero`` : as
    :func:`derive_diarc`; ``notes`` : lines written as comments under the header (``hydrolog tune
    --verify``'s figures).
    """
    beta_min_ratio = float(common.get("beta_min_ratio", 0.7))
    g = derive_diarc(rig, beta_min_ratio, raise_free_zero)
    out = [f"# DIARC gains for rig '{rig.name}' ({rig.source or 'rig file'}), derived by `hydrolog tune`",
           "# from the rig file alone by the rule of docs/tuning.md (hydrolog.control.tuning).",
           "# Units as recipes/controllers/diarc.toml: k1, k3 1/s; k2 N m s/rad; gamma1 N m/rad;",
           "# gamma2 m^2/(s^2 N); d1_max N m; d2_max m^2/s.", *[f"# {x}" for x in notes], "",
           f'rig = "{rig.name}"        # the rig this set belongs to (used as is on it; derived again on any other)',
           'gains = "derived"', "", "[derived]"]
    for name in GAIN_NAMES:
        out.append(f"{name} = {_vec(getattr(g.gains, name))}")
        out += [f"#   j{i + 1}: {w}" for i, w in enumerate(g.why[name])]
    out += ["", "[common]"]
    for name in ("d1_max", "d2_max"):
        out.append(f"{name} = {_vec(getattr(g, name))}")
        out += [f"#   j{i + 1}: {w}" for i, w in enumerate(g.why[name])]
    out.append(f"velocity_bandwidth = {g.velocity_bandwidth!r}")
    out.append(f"#   {g.why['velocity_bandwidth']}")
    out.append(f"valve_lead = {g.valve_lead!r}")
    out.append(f"#   {g.why['valve_lead']}")
    derived = {"d1_max", "d2_max", "velocity_bandwidth", "valve_lead"}
    if g.deadband_comp is not None:
        out.append(f"deadband_comp = {g.deadband_comp!r}")
        out.append(f"#   V: {g.why['deadband_comp']}")
        derived.add("deadband_comp")
    else:
        out.append(f"# deadband_comp below: {g.why['deadband_comp']} (lab4dof's hand-tuned figure)")
    for k, v in common.items():
        if k in derived:
            continue
        if isinstance(v, bool):
            out.append(f"{k} = {'true' if v else 'false'}  # as the default diarc.toml")
        elif isinstance(v, (list, tuple)):
            out.append(f"{k} = {_vec(v)}  # as the default diarc.toml")
        elif isinstance(v, (int, float)):
            out.append(f"{k} = {v!r}  # as the default diarc.toml")
        elif isinstance(v, str):
            out.append(f'{k} = "{v}"  # as the default diarc.toml')
    if pid:
        p = derive_pid(rig, g.scan)
        out += ["", "# C1 (PID) for this rig by the rule of docs/tuning.md; to use them, put these lines in a",
                "# pid.toml under a [retuned] table (hydrolog derives the same set itself for a rig that",
                "# pid.toml does not name)."]
        for name in ("kp", "ki", "kd", "kff"):
            out.append(f"# {name} = {_vec(getattr(p.gains, name))}")
            out += [f"#   j{i + 1}: {w}" for i, w in enumerate(p.why[name])]
        out.append(f"# i_max = {_vec(p.gains.i_max)}  (u_max / 2)")
        out.append(f"# deriv_tau = {p.gains.deriv_tau:g}  (2 Ts)")
    return "\n".join(out) + "\n"
