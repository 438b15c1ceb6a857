"""The physical rig: the nominal rig file perturbed the way a real machine differs from it.

docs/design.md ("The reference rig and the honest simulator"): link masses and inertias +-10 %,
friction +-30 %, bulk modulus +-20 %, valve gains +-10 %, drawn deterministically from a rig
seed.  The spreads are the rig file's own ``[tolerances]`` (:class:`hydrolog.rig.Tolerances`,
whose defaults are those figures): the machine lies where its file says it may.
:data:`LAB_RIG_SEED` stands for "the lab's rig": every run without ``--rig-seed`` comes from
this one machine, as in a lab.

The valves' overlap (deadband) is the rig file's stated ``hydraulics.valve_deadband`` times a
factor within ``tolerances.valve_deadband``, drawn after every other draw of the seed's stream (so
the other parameters of every seed are what they were before the overlap was stated), unless
``[plant] valve_deadband`` pins the machine's own figure (the shipped rig files do:
docs/tuning.md, "The valve deadband").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from hydrolog.rig import Rig

#: the rig seed of "the lab's rig" (the machine every default run is made on)
LAB_RIG_SEED = 7


@dataclass(frozen=True)
class PhysicalRig:
    """The machine the simulator runs: a rig plus what a rig file cannot say.

    rig : Rig, with perturbed link masses, friction, bulk modulus and valve rated flows, and
        ``plant.valve_deadband`` the machine's valve overlap (V)
    inertia_scale : ndarray, shape (4,), 1: factor on each link's rotational inertia about its
        centroid (the model's uniform-rod inertia times this)
    seed : int or None: the rig seed it was drawn with (None: the nominal rig)
    """

    rig: Rig
    inertia_scale: np.ndarray
    seed: int | None


def nominal_rig(rig: Rig) -> PhysicalRig:
    """The rig exactly as its file says (``--ideal``; its valves' overlap: the stated figure
    unless ``[plant]`` pins one)."""
    return PhysicalRig(rig=_with_deadband(rig, 1.0), inertia_scale=np.ones(rig.n), seed=None)


def _with_deadband(rig: Rig, factor: float) -> Rig:
    """``rig`` with ``plant.valve_deadband`` set: the pinned figure if ``[plant]`` gives one, else the
    stated ``hydraulics.valve_deadband`` times ``factor`` (0 V when the file states none)."""
    if rig.plant.valve_deadband is not None:
        return rig
    stated = rig.hydraulics.valve_deadband
    db = 0.0 if stated is None else stated * factor
    return dataclasses.replace(rig, plant=dataclasses.replace(rig.plant, valve_deadband=db))


def perturb_rig(rig: Rig, seed: int = LAB_RIG_SEED) -> PhysicalRig:
    """Draw the physical rig for ``seed`` (deterministic: same seed, same machine).

    Parameters
    ----------
    rig : Rig, the nominal rig
    seed : int

    Returns
    -------
    PhysicalRig
    """
    rng = np.random.default_rng([int(seed), 0x48594452])  # "HYDR": a stream of its own

    def draw(spread, size=None):
        return 1.0 + spread * rng.uniform(-1.0, 1.0, size)

    n = rig.n
    tol = rig.tolerances  # relative half-widths of the uniform perturbations
    f_mass, f_inertia = draw(tol.link_mass, n), draw(tol.link_inertia, n)
    f_coulomb, f_viscous = draw(tol.friction, n), draw(tol.friction, n)
    f_valve = draw(tol.valve_flow, n)
    f_bulk = draw(tol.bulk_modulus)
    f_deadband = draw(tol.valve_deadband)  # the draws above are those of every earlier version
    # the spools' lags, drawn after every other figure so that each seed's machine is otherwise the one
    # it was before they were drawn; a file that pins them (``[plant] spool_lag_scale``) keeps that
    f_spool = draw(tol.valve_time_constant, n)
    if rig.plant.spool_lag_scale is not None:
        f_spool = np.full(n, float(rig.plant.spool_lag_scale))
    joints = []
    for i, j in enumerate(rig.joints):
        joints.append(dataclasses.replace(
            j,
            link=dataclasses.replace(j.link, mass=j.link.mass * f_mass[i]),
            friction=dataclasses.replace(j.friction, coulomb=j.friction.coulomb * f_coulomb[i],
                                         viscous=j.friction.viscous * f_viscous[i]),
            valve=dataclasses.replace(j.valve, rated_flow=j.valve.rated_flow * f_valve[i],
                                      time_constant=j.valve.time_constant * f_spool[i]),
        ))
    hyd = dataclasses.replace(rig.hydraulics, bulk_modulus=rig.hydraulics.bulk_modulus * f_bulk)
    physical = dataclasses.replace(_with_deadband(rig, f_deadband), joints=tuple(joints), hydraulics=hyd,
                                   name=f"{rig.name}#seed{seed}")
    return PhysicalRig(rig=physical, inertia_scale=f_inertia, seed=int(seed))
