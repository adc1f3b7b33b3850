"""The wiping scene's cameras: where the stain is in view."""

import mujoco
import numpy as np
import pytest

from fwbc.runtime.episode import start_task


def _stain_pixels(img: np.ndarray) -> int:
    """Pixels of the stain's blue (the board is grey, the robot orange, the eraser red, the table brown)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return int(((b - r > 25) & (b - g > 25)).sum())


def _views_at_the_stop(task_params=()):
    task, _, sim, _, _ = start_task("wipe", 33000, variant="id", task_params=task_params)
    m, d = sim.model, sim.data
    d.qpos[0:2] = (task.board_x - 0.53, 0.0)  # where the operator's base stops to press (0.73–0.75 m in its demos)
    mujoco.mj_forward(m, d)
    with mujoco.Renderer(m, 64, 64) as r:
        views = {}
        for cam in ("base", "third"):
            r.update_scene(d, camera=cam)
            views[cam] = r.render().copy()
    return task, views


@pytest.mark.parametrize("board_camera", [0, 1])
def test_at_the_press_stop_only_the_board_camera_sees_the_stain(board_camera):
    task, views = _views_at_the_stop((f"board_camera={board_camera}",))
    lowest_stain_z = min(b[2] for b in task.stain_boxes(margin_m=0.0))
    assert lowest_stain_z > 0.6  # above the base camera's view at the stop
    assert _stain_pixels(views["base"]) == 0
    if board_camera:
        assert _stain_pixels(views["third"]) >= 10
    else:
        assert _stain_pixels(views["third"]) < 10
