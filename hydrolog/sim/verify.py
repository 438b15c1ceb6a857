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

On any rig, with or without such a slew, the same runs give the set it writes a figure on the file's own
machines: the worst max error per joint (``ZeroCheck.worst_deg``), and a warning line where it is above
``LIMIT_DEG`` (the study's 0.2 deg), so that a set the rule gets wrong for a machine is not written
with nothing said.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolog.control.diarc import load_diarc_config
from hydrolog.control.tuning import derive_diarc
from hydrolog.metrics.tracking import RAD2DEG, error_figures

#: the scenario the check runs (not paper_sim, which the study over machines judges by)
VERIFY_SCENARIO = "paper_p2p"
#: the machines it runs on: draws of the rig file within its tolerances (none is a study's seed)
VERIFY_RIG_SEEDS = (101, 102, 103)
#: s of each run
VERIFY_DURATION = 60.0
#: deg: a worst max error above this on the check's runs is reported (the study over machines' bound)
LIMIT_DEG = 0.2


@dataclass(frozen=True)
class ZeroCheck:
    """What :func:`verify_free_zero` found.

    joints : the joints (0-based) whose zero the rule raises; empty: nothing to choose
    raised_deg, slow_deg : per such joint, the worst max |q - q_ref| (deg, measured angle) over the
        runs, with the raised and with the slow zero
    raise_free_zero : the choice (True: the rule's raised zero)
    worst_deg : per joint (all of them), the worst max error over the runs of the set chosen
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
    worst_deg: tuple[float, ...] = ()

    @property
    def runs(self) -> int:
        return len(self.rig_seeds) * len(self.masses)

    def to_dict(self) -> dict:
        """The check as JSON takes it (joints 1-based), for ``tune --json`` and the study's ``gain_check``."""
        return {"joints": [j + 1 for j in self.joints], "raised_deg": list(self.raised_deg),
                "slow_deg": list(self.slow_deg), "raise_free_zero": self.raise_free_zero,
                "worst_deg": list(self.worst_deg), "scenario": self.scenario, "rig_seeds": list(self.rig_seeds),
                "masses": list(self.masses), "duration_s": self.duration}

    def notes(self) -> list[str]:
        """One sentence per line, for the gains file's header and the command's output."""
        fig = lambda v: ", ".join(f"{x:.3f}" for x in v)  # noqa: E731
        runs = (f"C2 on {self.scenario}, {self.duration:g} s, payload {'/'.join(f'{m:g}' for m in self.masses)} "
                f"kg, the file's machine drawn by rig seeds {', '.join(str(s) for s in self.rig_seeds)}")
        if not self.joints:
            out = [f"hydrolog tune --verify: {runs}; no joint here is a slew whose d2_hat zero the rule "
                   "raises, so there is nothing to choose."]
        else:
            js = ", ".join(f"j{j + 1}" for j in self.joints)
            out = [f"hydrolog tune --verify: {runs}: worst max error on {js} {fig(self.raised_deg)} deg "
                   f"with d2_hat's zero raised, {fig(self.slow_deg)} deg with it slow;",
                   "so the zero is " + ("raised (the rule)." if self.raise_free_zero else
                                        "kept slow (the raised zero ran worse on this rig's own machine).")]
        if self.worst_deg:
            out.append(f"With the set written, the worst max error per joint on those runs: {fig(self.worst_deg)} deg.")
            over = [f"j{j + 1}" for j, x in enumerate(self.worst_deg) if not x <= LIMIT_DEG]
            if over:
                out.append(f"Warning: above {LIMIT_DEG:g} deg on {', '.join(over)}: the derived set does not track "
                           "this rig file's own machine to that bound; check the rig file (calibrate it) and "
                           "the joint's valve and sampling before trusting these gains.")
        return out


def verify_jobs(rig, scenario: str = VERIFY_SCENARIO, rig_seeds=VERIFY_RIG_SEEDS, masses=None,
                duration: float = VERIFY_DURATION) -> list[dict]:
    """The runs of the check: one dict per (variant, machine, payload) for :func:`run_verify_job`;
    the slow zero's runs only where a joint is in the class; ``masses`` default to half and all of
    ``rig.payload_max``.  Each variant's controller config is derived here once (``config``), not
    in every run."""
    base = load_diarc_config()
    raised = derive_diarc(rig, base.beta_min_ratio)  # the rule's set; its ``free`` says which joints to check
    joints = tuple(int(j) for j in np.flatnonzero(raised.free))
    configs = {True: base.with_derived(rig, tuned=raised)}
    if joints:
        configs[False] = base.with_derived(rig, raise_free_zero=False)
    masses = tuple(masses) if masses is not None else (rig.payload_max / 2, rig.payload_max)
    return [{"rig": rig, "raise_free_zero": r, "config": c, "joints": joints, "rig_seed": int(s), "mass": float(m),
             "scenario": scenario, "duration": float(duration)}
            for r, c in configs.items() for s in rig_seeds for m in masses]


def run_verify_job(job: dict) -> list[float]:
    """One run of the check: C2 with the derived set (the zero as the job says); max error per joint, deg."""
    from hydrolog.sim import simulate

    log = simulate(job["scenario"], rig=job["rig"], controller="diarc", load_mass=job["mass"],
                   duration=job["duration"], rig_seed=job["rig_seed"],
                   controller_options={"config": job["config"], "gains": "derived"})
    return (RAD2DEG * error_figures(log.t, log.block("q") - log.block("qref"))["max"]).tolist()


def choose(jobs: list[dict], results: list) -> ZeroCheck:
    """The choice from the runs of :func:`verify_jobs` and their :func:`run_verify_job` results."""
    joints = list(jobs[0]["joints"])
    worst = {}  # per variant: the worst max error per joint over its runs
    for job, e in zip(jobs, results):
        w = worst.setdefault(job["raise_free_zero"], np.zeros(len(e)))
        np.maximum(w, np.asarray(e, float), out=w)
    up = worst[True][joints]
    slow = worst[False][joints] if False in worst else up
    keep = bool(not joints or slow.max() >= up.max())
    return ZeroCheck(tuple(joints), tuple(float(x) for x in up), tuple(float(x) for x in slow) if joints else (),
                     keep, jobs[0]["scenario"], tuple(sorted({j["rig_seed"] for j in jobs})),
                     tuple(sorted({j["mass"] for j in jobs})), jobs[0]["duration"],
                     tuple(float(x) for x in worst[keep]))


def verify_free_zero(rig, **kw) -> ZeroCheck:
    """Check the rule's raised d2_hat zero on ``rig``'s own simulated machines (see the module notes).

    Parameters
    ----------
    rig : hydrolog.rig.Rig
    **kw : ``scenario``, ``rig_seeds``, ``masses`` (kg), ``duration`` (s) of :func:`verify_jobs`
    """
    jobs = verify_jobs(rig, **kw)
    return choose(jobs, [run_verify_job(j) for j in jobs])
