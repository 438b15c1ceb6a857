"""The closed loop with DIARC and its estimator still gives the log the numpy step gave.

tests/data/diarc_paper_sim_6s.csv was written by the DIARC step before it became one compiled
source (hydrolog.control.law, hydrolog.estimation.online; docs/kernel.md): 6 s of paper_sim on
the lab's rig (seed 0), with the estimator learning and the payload being found.  The compiled
law sums two dot products in another order, so the logs agree to rounding, not to the bit.
"""

from pathlib import Path

import numpy as np
import pandas as pd

from hydrolog.sim import simulate

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "diarc_paper_sim_6s.csv"


def test_diarc_closed_loop_equals_the_numpy_step_log():
    ref = pd.read_csv(REFERENCE, comment="#")
    log = simulate("paper_sim", controller="diarc", duration=6.0)
    got = log.frame[list(ref.columns)]
    assert len(got) == len(ref)
    np.testing.assert_allclose(got.to_numpy(float), ref.to_numpy(float), rtol=1e-9, atol=1e-9)
