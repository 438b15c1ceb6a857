"""hydrolog.sim.verify: the rule's raised d2_hat zero checked on the rig file's own simulated machines."""

import numpy as np
import pytest

from hydrolog.control.tuning import derive_diarc
from hydrolog.rig import load_rig
from hydrolog.sim.verify import ZeroCheck, choose, run_verify_job, verify_free_zero, verify_jobs


def test_a_rig_with_no_raised_zero_runs_the_rules_set_only():
    rig = load_rig("lab4dof")  # its slew's position loop is above omega_3 / 4: the rule keeps the slow zero
    assert not any(derive_diarc(rig).free)
    jobs = verify_jobs(rig, rig_seeds=(1, 2), masses=(3.0,))
    assert [j["raise_free_zero"] for j in jobs] == [True, True]
    c = choose(jobs, [[0.05, 0.06, 0.07, 0.08], [0.09, 0.04, 0.07, 0.21]])
    assert c.joints == () and c.raise_free_zero and c.worst_deg == (0.09, 0.06, 0.07, 0.21)
    text = "\n".join(c.notes())
    assert "nothing to choose" in text and "0.090, 0.060, 0.070, 0.210 deg" in text
    assert "Warning: above 0.2 deg on j4" in text


def test_no_warning_when_every_joint_is_within_the_bound():
    rig = load_rig("lab4dof")
    jobs = verify_jobs(rig, rig_seeds=(1,), masses=(3.0,))
    assert not any("Warning" in x for x in choose(jobs, [[0.1, 0.2, 0.1, 0.1]]).notes())


def test_the_jobs_cover_both_zeros_each_machine_and_payload():
    rig = load_rig("bench4dof")
    jobs = verify_jobs(rig, rig_seeds=(1, 2), masses=(3.0,))
    assert len(jobs) == 4 and {(j["raise_free_zero"], j["rig_seed"]) for j in jobs} == {
        (True, 1), (True, 2), (False, 1), (False, 2)}
    assert [j["mass"] for j in verify_jobs(rig)][:2] == [rig.payload_max / 2, rig.payload_max]


@pytest.mark.parametrize("raised, slow, keep", [(0.10, 0.08, False), (0.08, 0.10, True), (0.09, 0.09, True)])
def test_the_slow_zero_is_kept_only_where_it_ran_better(raised, slow, keep):
    rig = load_rig("bench4dof")
    jobs = verify_jobs(rig, rig_seeds=(1, 2), masses=(3.0,))
    # joint 1 is the slew; the other joints' figures do not take part
    res = [[raised if j["raise_free_zero"] else slow, 9.0, 9.0, 9.0] for j in jobs]
    c = choose(jobs, res)
    assert c.joints == (0,) and c.raise_free_zero is keep
    assert c.raised_deg == (raised,) and c.slow_deg == (slow,) and c.runs == 2
    assert c.worst_deg == ((raised if keep else slow), 9.0, 9.0, 9.0)  # the chosen set's figures


def test_one_run_is_c2_with_the_zero_it_names():
    rig = load_rig("bench4dof")
    job = verify_jobs(rig, rig_seeds=(101,), masses=(6.0,), duration=12.0)
    up, slow = (run_verify_job(j) for j in job)
    assert len(up) == 4 and np.all(np.isfinite(up)) and np.all(np.asarray(up) < 1.0)
    assert up[0] != slow[0]  # the slew's zero differs, and so does its error
    g_up, g_slow = derive_diarc(rig).gains.gamma2, derive_diarc(rig, raise_free_zero=False).gains.gamma2
    assert g_up[0] > 2 * g_slow[0] and g_up[1:] == g_slow[1:]
    assert isinstance(choose(job, [up, slow]), ZeroCheck)
