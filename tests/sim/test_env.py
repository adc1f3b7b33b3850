import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from fwbc.sim.env import BareSceneEnv


def test_env_api_and_bad_actions():
    env = BareSceneEnv(episode_seconds=0.2)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.full(10, np.nan))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
