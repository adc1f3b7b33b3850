"""The Gymnasium env is the task env: policy observation and action spaces, 15 Hz steps through the
one loop, stage-based reward and info, clear errors for bad actions."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from fwbc.runtime.env import TaskEnv
from fwbc.runtime.episode import hold_action


def test_task_env_api_spaces_and_bad_actions():
    env = TaskEnv("door", image_px=32, force_source="estimated", max_seconds=0.4)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert obs["pixels"]["third"].shape == (32, 32, 3) and obs["agent_pos"].shape == (16,)
    assert info["stage"] == 0 and env.task_description
    loop = env._loop
    hold = hold_action(loop.s, loop.wbc, 0.04)
    ticks = []
    for _ in range(3):
        obs, reward, term, trunc, info = env.step(hold)
        ticks.append(loop.k)
        assert reward == info["stage"] and not term
    assert np.diff([0, *ticks]).tolist() in ([14, 13, 13], [13, 14, 13], [14, 13, 14], [13, 13, 14])
    assert obs["force_history_mask"].any()  # the live estimator fills the history
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.full(16, np.nan))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(10))
    while not (trunc or term):
        obs, reward, term, trunc, info = env.step(hold)
    assert trunc and loop.k == 80
    env.close()
    with pytest.raises(ValueError, match="unknown task"):
        TaskEnv("dance")
