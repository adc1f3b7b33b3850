import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from fwbc.robot.kinematics import leg_fk_sagittal, leg_ik_sagittal


@given(st.floats(-0.15, 0.15), st.floats(-0.46, -0.2), st.floats(0.2, 0.3), st.floats(0.2, 0.3))
def test_leg_ik_inverts_fk(x, z, l1, l2):
    if np.hypot(x, z) >= l1 + l2 - 1e-3 or np.hypot(x, z) <= abs(l1 - l2) + 1e-3:
        return
    hip, knee = leg_ik_sagittal(x, z, l1, l2)
    assert knee < 0
    assert np.allclose(leg_fk_sagittal(hip, knee, l1, l2), (x, z), atol=1e-9)
