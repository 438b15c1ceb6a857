"""The gain rule's one open choice, checked on the rig's own simulated machine (``hydrolog tune --verify``).

The rule of docs/tuning.md derives every gain from the rig file.  One choice it makes blind: on a slew
(a joint no gravity loads) whose position loop the hydraulic resonance holds below omega_3 / 4, it
raises d2_hat's integral zero from the slow min(omega_3 / 10, omega_1 / 2) to min(omega_3 / 4, omega_2)
(``N_GAMMA2_FREE``).  On the soft cylinder slews that is for it cuts joint 1's error by a third or more;
on a stiff slew whose force loop sits at the valve's corner it can ring at the valve's frequency
(docs/drawn-rigs.md, "fz602's limit cycle, linearized"), and no ratio of rig-file quantities told the
two apart on the drawn rigs.

But a rig file is a simulator.  :func:`verify_free_zero` runs C2 with both zeros on the machines the
file's own tolerances allow (``VERIFY_RIG_SEEDS``: draws by :func:`hydrolog.sim.perturb.perturb_rig`) and
on a scenario that is not the one the study judges by (``VERIFY_SCENARIO``: ``paper_p2p``, the
point-to-point moves of the calibration run; the study judges ``paper_sim``), with half and all of
the file's ``payload_max``, and keeps the raised zero unless the slow one gives a smaller worst max
error on the joints in question.  Only the rig file is read: its nominal parameters, its tolerances and
its payload range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolog.control.tuning import derive_diarc

#: the scenario the check runs (not paper_sim, which the study over machines judges by)
VERIFY_SCENARIO = "paper_p2p"
#: the machines it runs on: draws of the rig file within its tolerances (none is a study's seed)
VERIFY_RIG_SEEDS = (101, 102, 103)
#: s of each run
VERIFY_DURATION = 60.0


@dataclass(frozen=True)
class ZeroCheck:
    """What :func:`verify_free_zero` found.

    joints : the joints (0-based) whose zero the rule raises; empty: nothing to check
    raised_deg, slow_deg : per such joint, the worst max |q - q_ref| (deg, measured angle) over the
        runs, with the raised and with the slow zero
    raise_free_zero : the choice (True: the rule's raised zero)
    runs : the number of runs per variant (machines x payloads)
    """

    joints: tuple[int, ...]
    raised_deg: tuple[float, ...]
    slow_deg: tuple[float, ...]
    raise_free_zero: bool
    scenario: str
    rig_seeds: tuple[int, ...]
    masses: tuple[float, ...]
    duration: float

    @property
    def runs(self) -> int:
        return len(self.rig_seeds) * len(self.masses)

    def notes(self) -> list[str]:
        """One sentence per line, for the gains file's header and the command's output."""
        if not self.joints:
            return ["hydrolog tune --verify: no joint here is a slew whose d2_hat zero the rule raises; "
                    "nothing to check."]
        js = ", ".join(f"j{j + 1}" for j in self.joints)
        fig = lambda v: ", ".join(f"{x:.3f}" for x in v)  # noqa: E731
        return [f"hydrolog tune --verify: C2 on {self.scenario}, {self.duration:g} s, payload "
                f"{'/'.join(f'{m:g}' for m in self.masses)} kg, the file's machine drawn by rig seeds "
                f"{', '.join(str(s) for s in self.rig_seeds)}: worst max error on {js} {fig(self.raised_deg)} deg "
                f"with d2_hat's zero raised, {fig(self.slow_deg)} deg with it slow;",
                "so the zero is " + ("raised (the rule)." if self.raise_free_zero else
                                     "kept slow (the raised zero ran worse on this rig's own machine).")]


def verify_jobs(rig, scenario: str = VERIFY_SCENARIO, rig_seeds=VERIFY_RIG_SEEDS, masses=None,
                duration: float = VERIFY_DURATION) -> list[dict]:
    """The runs of the check (empty when no joint is in the class): one dict per (variant, machine,
    payload) for :func:`run_verify_job`; ``masses`` default to half and all of ``rig.payload_max``."""
    if not any(derive_diarc(rig).free):
        return []
    masses = tuple(masses) if masses is not None else (rig.payload_max / 2, rig.payload_max)
    return [{"rig": rig, "raise_free_zero": r, "rig_seed": int(s), "mass": float(m), "scenario": scenario,
             "duration": float(duration)} for r in (True, False) for s in rig_seeds for m in masses]


def run_verify_job(job: dict) -> list[float]:
    """One run of the check: C2 with the derived set (the zero as the job says); max error per joint, deg."""
    from hydrolog.sim import simulate

    rig = job["rig"]
    g = derive_diarc(rig, raise_free_zero=job["raise_free_zero"])
    log = simulate(job["scenario"], rig=rig, controller="diarc", load_mass=job["mass"], duration=job["duration"],
                   rig_seed=job["rig_seed"], controller_options={"gains": "derived", "gamma2": list(g.gains.gamma2)})
    return np.degrees(np.nanmax(np.abs(log.block("q") - log.block("qref")), 0)).tolist()


def choose(jobs: list[dict], results: list) -> ZeroCheck:
    """The choice from the runs of :func:`verify_jobs` and their :func:`run_verify_job` results."""
    if not jobs:
        return ZeroCheck((), (), (), True, VERIFY_SCENARIO, tuple(VERIFY_RIG_SEEDS), (), VERIFY_DURATION)
    joints = tuple(int(j) for j in np.flatnonzero(derive_diarc(jobs[0]["rig"]).free))
    worst = {}
    for job, e in zip(jobs, results):
        w = worst.setdefault(job["raise_free_zero"], np.zeros(len(joints)))
        np.maximum(w, np.asarray(e)[list(joints)], out=w)
    up, slow = worst[True], worst[False]
    return ZeroCheck(joints, tuple(float(x) for x in up), tuple(float(x) for x in slow),
                     bool(slow.max() >= up.max()), jobs[0]["scenario"],
                     tuple(sorted({j["rig_seed"] for j in jobs})), tuple(sorted({j["mass"] for j in jobs})),
                     jobs[0]["duration"])


def verify_free_zero(rig, **kw) -> ZeroCheck:
    """Check the rule's raised d2_hat zero on ``rig``'s own simulated machines (see the module notes).

    Parameters
    ----------
    rig : hydrolog.rig.Rig
    **kw : ``scenario``, ``rig_seeds``, ``masses`` (kg), ``duration`` (s) of :func:`verify_jobs`
    """
    jobs = verify_jobs(rig, **kw)
    return choose(jobs, [run_verify_job(j) for j in jobs])
