"""The one-state body columns (hydrolog.model.onestate) equal the batched kernel on random states."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.model import onestate
from hydrolog.model.kernel import Kernel, MassProperties

vec = lambda lo, hi: st.lists(st.floats(lo, hi), min_size=4, max_size=4).map(np.array)  # noqa: E731


@settings(max_examples=60, deadline=None)
@given(q=vec(-3.0, 3.0), qd=vec(-2.0, 2.0), qdd=vec(-5.0, 5.0), qdc=vec(-2.0, 2.0),
       scale=st.floats(0.5, 2.0), radius=st.floats(0.0, 0.1))
def test_columns_equal_the_kernel(rig, q, qd, qdd, qdc, scale, radius):
    props = MassProperties.rods(rig.arm.geom, [j.link.mass for j in rig.joints],
                                [j.link.radius for j in rig.joints], scale, 2.0, radius)
    kern = Kernel(rig.arm.geom, rig.gravity, props.ka, props.kp)
    kc = onestate.pack(kern)
    out = np.empty((5, 4))
    onestate.columns_one(kc, q, qd, qdd, qdc, out)
    np.testing.assert_allclose(out, kern.columns(q, qd, qdd, qdc)[0], rtol=1e-12, atol=1e-12)
