"""The 16-D `action` of a frame (`ACTION_NAMES`, docs/dataset.md): what the WBC executes this tick.

One function, used by the operator (which acts through it), the runtime (which logs and holds it)
and deployment, so the layout cannot drift. It lives with the controller because the E-pose part is
the WBC's forward kinematics of the arm targets.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from fwbc.control.wbc import WBC


def executed_action(arm_q_des: np.ndarray, gripper_target_m: float, base_cmd_nom: np.ndarray, wbc: WBC) -> np.ndarray:
    """Arm joint targets the WBC sent (rad), gripper stroke target (m), nominal base command
    (m/s, m/s, rad/s), and the E pose those targets give in B (m, axis-angle rad)."""
    ee = wbc.ee_pose_body(arm_q_des)
    return np.asarray(
        [*arm_q_des, gripper_target_m, *base_cmd_nom, *ee.translation, *pin.log3(ee.rotation)], np.float32
    )
