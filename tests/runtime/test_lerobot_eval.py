"""LeRobot's own `lerobot-eval` runs a shipped fwbc checkpoint on fwbc's env plugin offline
(`--env.type=fwbc`; the policy's force history comes from the env's `force_history`)."""

import json
import os
import subprocess
import sys
from pathlib import Path

from fwbc.data.checkpoint import shipped


def test_lerobot_eval_runs_the_shipped_policy_on_the_fwbc_env(tmp_path):
    exe = Path(sys.executable).with_name("lerobot-eval")
    cmd = [str(exe), "--env.type=fwbc", "--env.task=door", "--env.episode_seconds=1.0"]
    cmd += [f"--policy.path={shipped('tiny_estimated')}", "--policy.device=cpu"]
    cmd += ["--eval.n_episodes=1", "--eval.batch_size=1", f"--output_dir={tmp_path / 'eval'}"]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    overall = info["overall"]
    assert overall["n_episodes"] == 1 and 0.0 <= overall["pc_success"] <= 100.0
    assert len(info["per_task"][0]["metrics"]["successes"]) == 1
