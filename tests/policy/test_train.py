"""`fwbc policy train` / `eval-offline` end to end on a real (small) collected dataset."""

import json
import shutil
import warnings

import numpy as np
import pytest
import torch

from fwbc.cli import main
from fwbc.policy.train import checkpoint_step, load_policy


def test_train_resume_and_eval_offline(policy_dataset, tmp_path, capsys, monkeypatch):
    out = tmp_path / "runs" / "estimated"
    args = ["policy", "train", "--data", str(policy_dataset), "--out", str(out), "--batch", "4", "--save-every", "2"]
    args += ["--augment", "shift=2,brightness=0.1"]
    assert main([*args, "--steps", "3"]) == 0
    state = json.loads((out / "last" / "training_state" / "training_step.json").read_text())
    assert state["step"] == 3 and state["steps_planned"] == 3
    with warnings.catch_warnings():  # a finished run's checkpoint loads without the warning
        warnings.filterwarnings("error", message=".*training has not finished")
        first, _, _ = load_policy(out)
    unfinished = tmp_path / "unfinished"  # the same checkpoint as a run started for 8 steps
    shutil.copytree(out / "last", unfinished / "last")
    state_file = unfinished / "last" / "training_state" / "training_step.json"
    state_file.write_text(json.dumps({**state, "steps_planned": 8}))
    with pytest.warns(UserWarning, match="step 3 of 8"):
        load_policy(unfinished)
    # the step travels with every rollout of the checkpoint (LocalPolicy → rollout summary → bench record)
    from fwbc.runtime.actors import LocalPolicy

    assert checkpoint_step(out) == {"step": 3, "steps_planned": 3}
    with pytest.warns(UserWarning, match="step 3 of 8"):
        local = LocalPolicy(unfinished / "last" / "pretrained_model")
    assert local.checkpoint_step == {"step": 3, "steps_planned": 8}
    assert main([*args, "--steps", "5"]) == 2  # an existing run is never overwritten silently
    assert "--resume" in capsys.readouterr().err
    assert main([*args[:-2], "--steps", "5", "--resume"]) == 2  # resumed with other settings: refused
    assert "augment='shift=2,brightness=0.1'" in capsys.readouterr().err
    respelled = [*args[:-1], "brightness=0.1, shift=2"]  # the same augmentation, spelled otherwise
    assert main([*respelled, "--steps", "5", "--resume"]) == 0
    assert json.loads((out / "last" / "training_state" / "training_step.json").read_text())["step"] == 5
    assert main([*respelled, "--steps", "5", "--resume"]) == 0  # already finished: returns, trains nothing
    log = [json.loads(line) for line in (out / "train_log.jsonl").read_text().splitlines()]
    assert [(r["start_step"], r["end_step"]) for r in log] == [(0, 3), (3, 5)]
    resumed, _, _ = load_policy(out)
    w0, w1 = first.model.action_in_proj.weight, resumed.model.action_in_proj.weight
    assert not torch.equal(w0, w1)  # training continued from the checkpoint
    enc = resumed.fusion.encoder
    assert enc.channel_std.min() > 0 and not torch.equal(enc.channel_std, torch.ones(2))  # fitted on the data
    from fwbc.policy.data import estimated_histories

    est = estimated_histories(policy_dataset, progress=False)  # episode 2 is held out
    v = torch.cat([torch.from_numpy(est[e][0]) for e in (0, 1)])[
        torch.cat([torch.from_numpy(est[e][1]) for e in (0, 1)])
    ]
    assert torch.allclose(enc.channel_mean, v.mean(0), atol=1e-5)  # training episodes only

    res_json = tmp_path / "eval.json"
    assert (
        main(
            [
                "policy",
                "eval-offline",
                "--runs",
                str(tmp_path / "runs"),
                "--data",
                str(policy_dataset),
                "--stride",
                "20",
                "--json",
                str(res_json),
            ]
        )
        == 0
    )
    res = json.loads(res_json.read_text())
    assert len(res) == 1 and res[0]["force_source"] == "estimated"
    mae = res[0]["action_mae"]["all"]
    assert set(mae) == {"arm", "gripper", "base"} and all(v == v and v >= 0 for v in mae.values())
    assert res[0]["fm_loss"] > 0 and res[0]["heldout_episodes"] == [2]
    # the evaluation's noise and flow-matching times are its own: nothing is drawn from torch's
    # global RNG (whose state depends on what ran before), so checkpoints are compared on equal draws
    from fwbc.policy.evaluate import eval_offline

    def global_draw(*_a, **_k):
        raise AssertionError("eval_offline sampled flow-matching times from the global RNG")

    monkeypatch.setattr(torch.distributions.Beta, "sample", global_draw)
    torch.manual_seed(123)
    again = eval_offline(out, policy_dataset, stride=20, progress=False)
    torch.manual_seed(456)
    assert (
        eval_offline(out, policy_dataset, stride=20, progress=False)["fm_loss"] == again["fm_loss"] == res[0]["fm_loss"]
    )


def test_train_refuses_missing_data(tmp_path, capsys):
    assert main(["policy", "train", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    assert "LeRobot export" in capsys.readouterr().err


def test_load_policy_refuses_missing_checkpoint(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_policy(tmp_path)


def test_lerobots_own_training_script_trains_pi05_force(policy_dataset, tmp_path):
    """`lerobot-train --policy.type=pi05_force` (the third-party plugin) runs on our dataset (gt force)."""
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).parent / "lerobot-train"
    out = tmp_path / "lerobot_run"
    args = [
        str(exe),
        "--policy.type=pi05_force",
        "--policy.force_source=gt",
        "--policy.size_preset=tiny",
        "--policy.tokenizer_name=fwbc:tiny",
        "--policy.image_resolution=[48,48]",
        "--policy.chunk_size=15",
        "--policy.n_action_steps=8",
        "--policy.tokenizer_max_length=64",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--dataset.repo_id=fwbc/wlarm_sim",
        f"--dataset.root={policy_dataset / 'lerobot'}",
        "--batch_size=2",
        "--steps=2",
        "--save_freq=2",
        "--num_workers=0",
        f"--output_dir={out}",
        "--wandb.enable=false",
    ]
    res = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    ck = out / "checkpoints" / "last" / "pretrained_model"
    assert (ck / "model.safetensors").exists()
    from fwbc.policy.modeling_pi05_force import PI05ForcePolicy

    policy = PI05ForcePolicy.from_pretrained(ck, local_files_only=True)  # strict: every key present
    assert policy.config.force_source == "gt"


def test_weight_ema_averages_and_swaps_back():
    from fwbc.policy.train import WeightEMA

    lin = torch.nn.Linear(2, 1, bias=False)
    with torch.no_grad():
        lin.weight.fill_(0.0)
    ema = WeightEMA(lin, decay=0.5)
    with torch.no_grad():
        lin.weight.fill_(1.0)
    ema.update(lin)  # ramp: d = min(0.5, 2/11) → 0 + (1 − 2/11)·1
    assert torch.allclose(ema.shadow["weight"], torch.full((1, 2), 9 / 11))
    ema.swap(lin)
    assert torch.allclose(lin.weight, torch.full((1, 2), 9 / 11))
    ema.swap(lin)
    assert torch.equal(lin.weight, torch.ones(1, 2))


def test_ema_training_ships_the_average_and_resumes_from_the_raw_weights(policy_dataset, tmp_path):
    from safetensors.torch import load_file

    out = tmp_path / "ema"
    args = ["policy", "train", "--data", str(policy_dataset), "--out", str(out), "--batch", "4", "--force", "none"]
    args += ["--in-memory", "--preset", "small"]
    assert main([*args, "--steps", "3", "--ema-decay", "0.9", "--save-every", "3"]) == 0
    raw = load_file(str(out / "last" / "training_state" / "raw_model.safetensors"))
    shipped, _, _ = load_policy(out)
    key = "model.action_in_proj.weight"
    assert not torch.equal(raw[key], shipped.state_dict()[key])  # the shipped weights are the average
    state = json.loads((out / "last" / "training_state" / "training_step.json").read_text())
    assert state["ema_updates"] == 3 and state["ema_decay"] == 0.9
    assert main([*args, "--steps", "5", "--ema-decay", "0.5", "--resume"]) == 2  # another decay: refused
    assert main([*args, "--steps", "5", "--ema-decay", "0.9", "--resume"]) == 0
    state = json.loads((out / "last" / "training_state" / "training_step.json").read_text())
    assert (state["step"], state["ema_updates"]) == (5, 5)


def test_small_preset_is_larger_than_tiny_and_runs_pi05s_path():
    from fwbc.policy.configuration_pi05_force import small_config, tiny_config
    from fwbc.policy.modeling_pi05_force import PI05ForcePytorch

    def n_params(cfg):
        return sum(p.numel() for p in PI05ForcePytorch(cfg).parameters())

    tiny, small = n_params(tiny_config(force_source="none")), n_params(small_config(force_source="none"))
    assert small > 3 * tiny and small_config().tiny_depth == 3


@pytest.mark.parametrize("force", ["estimated", "gt"])
def test_force_normalisation_fitted_from_memory_equals_lerobots(policy_dataset, force):
    from fwbc.policy.data import PolicyDataset
    from fwbc.policy.modeling_pi05_force import PI05ForcePolicy
    from fwbc.policy.train import _fit_force_normalisation, make_config, set_features

    kw = dict(episodes=[0, 1], progress=False, with_estimated=force == "estimated")
    from_lerobot, from_memory = (
        PolicyDataset(policy_dataset, 15, **kw),
        PolicyDataset(policy_dataset, 15, in_memory=True, **kw),
    )
    cfg = make_config("tiny", force)
    set_features(cfg, from_lerobot.meta)
    a, b = PI05ForcePolicy(cfg), PI05ForcePolicy(cfg)
    _fit_force_normalisation(a, from_lerobot, cfg)
    _fit_force_normalisation(b, from_memory, cfg)
    ea, eb = a.fusion.encoder, b.fusion.encoder
    assert not torch.equal(ea.channel_std, torch.ones(2))
    assert torch.allclose(ea.channel_mean, eb.channel_mean) and torch.allclose(ea.channel_std, eb.channel_std)


def test_state_drop_hides_the_named_dimensions_from_the_state_tokens(policy_dataset, tmp_path):
    out = tmp_path / "drop"
    names = "base_nom_prev_vx,base_nom_prev_vy,base_nom_prev_wz"
    args = ["policy", "train", "--data", str(policy_dataset), "--out", str(out), "--batch", "4", "--force", "none"]
    assert main([*args, "--steps", "1", "--state-drop", "bogus"]) == 2  # unknown names are refused
    assert main([*args, "--steps", "1", "--state-drop", names, "--in-memory"]) == 0
    policy, pre, _ = load_policy(out)
    assert policy.config.state_drop_dims == [12, 13, 14]
    from fwbc.policy.data import PolicyDataset

    item = PolicyDataset(policy_dataset, 15, progress=False, with_estimated=False)[5]
    batch = {k: (v.unsqueeze(0) if isinstance(v, torch.Tensor) else [v]) for k, v in item.items()}
    moved = {**batch, "observation.state": batch["observation.state"].clone()}
    moved["observation.state"][0, 12:15] += 0.3  # a different previous command: same tokens
    a, b = pre(batch), pre(moved)
    assert torch.equal(a["observation.language.tokens"], b["observation.language.tokens"])
    moved["observation.state"][0, 0] += 0.3  # an arm joint: different tokens
    assert not torch.equal(a["observation.language.tokens"], pre(moved)["observation.language.tokens"])


def test_memory_gripper_held_reaches_the_state_tokens_and_the_prompt_still_fits(policy_dataset, tmp_path):
    out = tmp_path / "memory"
    args = ["policy", "train", "--data", str(policy_dataset), "--out", str(out), "--batch", "4", "--force", "none"]
    assert main([*args, "--steps", "1", "--memory", "bogus"]) == 2  # unknown names are refused
    assert main([*args, "--steps", "1", "--memory", "gripper_held,gripper_held_age", "--in-memory"]) == 0
    policy, pre, _ = load_policy(out)
    assert policy.config.memory_features == ["gripper_held", "gripper_held_age"]
    from fwbc.data.collect import MEMORY_KEY, MEMORY_KEYS
    from fwbc.policy.data import PolicyDataset

    item = PolicyDataset(policy_dataset, 15, progress=False, with_estimated=False)[5]
    batch = {k: (v.unsqueeze(0) if isinstance(v, torch.Tensor) else [v]) for k, v in item.items()}
    young = {**batch, MEMORY_KEY: torch.ones(1, 1), MEMORY_KEYS["gripper_held_age"]: torch.zeros(1, 1)}
    old = {**young, MEMORY_KEYS["gripper_held_age"]: torch.ones(1, 1)}
    assert not torch.equal(pre(young)["observation.language.tokens"], pre(old)["observation.language.tokens"])
    held = {**batch, MEMORY_KEY: torch.ones(1, 1)}
    free = {**batch, MEMORY_KEY: torch.zeros(1, 1)}
    a, b = pre(held), pre(free)
    assert not torch.equal(a["observation.language.tokens"], b["observation.language.tokens"])
    for x in (a, b):  # the prompt with one more state number is not truncated: padding is left over
        assert not bool(x["observation.language.attention_mask"][0, -1])
    with pytest.raises(KeyError, match="gripper_held"):
        pre({k: v for k, v in batch.items() if k != MEMORY_KEY})
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        pre({**batch, MEMORY_KEY: torch.full((1, 1), float("nan"))})


def test_extra_data_folders_train_together_with_their_own_splits(policy_dataset, tmp_path):
    import shutil

    from fwbc.policy.data import PolicyDataset, split_episodes, train_stats

    extra = tmp_path / "dagger_round"
    shutil.copytree(policy_dataset, extra)
    out = tmp_path / "both"
    args = ["policy", "train", "--data", str(policy_dataset), "--out", str(out), "--batch", "4", "--force", "gt"]
    assert main([*args, "--steps", "1", "--in-memory", "--extra-data", str(extra)]) == 0
    state = json.loads((out / "last" / "training_state" / "training_step.json").read_text())
    assert state["data"] == [str(policy_dataset), str(extra)]
    p = PolicyDataset(policy_dataset, 1, progress=False, with_estimated=False)
    train_eps, _ = split_episodes(p.meta.total_episodes)
    one = train_stats(p.meta, p.lerobot.hf_dataset, train_eps)
    two = train_stats(p.meta, p.lerobot.hf_dataset, train_eps, [(p.lerobot.hf_dataset, train_eps)])
    assert int(two["action"]["count"][0]) == 2 * int(one["action"]["count"][0])
    np.testing.assert_allclose(two["action"]["mean"], one["action"]["mean"], rtol=1e-9)


def test_model_image_px_sets_the_resolution_the_vision_tower_sees(policy_dataset, tmp_path):
    out = tmp_path / "px"
    args = ["policy", "train", "--data", str(policy_dataset), "--out", str(out), "--batch", "2", "--force", "none"]
    assert main([*args, "--steps", "1", "--model-image-px", "30"]) == 2  # not a multiple of the 8 px patch
    assert main([*args, "--steps", "1", "--model-image-px", "32", "--in-memory"]) == 0
    policy, _, _ = load_policy(out)
    assert tuple(policy.config.image_resolution) == (32, 32)
    vision = policy.model.paligemma_with_expert.paligemma.model.vision_tower.vision_model
    assert vision.embeddings.num_patches == (32 // 8) ** 2


def test_tasks_trains_on_one_task_of_a_mixed_folder(policy_dataset, tmp_path, capsys):
    # a door policy trained on a folder that also holds wiping: the filter reads each episode's task
    import shutil

    from fwbc.data.collect import read_manifest, write_manifest
    from fwbc.policy.data import episodes_of_tasks

    mixed = tmp_path / "mixed"
    shutil.copytree(policy_dataset, mixed)
    rows = sorted(read_manifest(mixed), key=lambda r: r["episode"])
    rows[1]["task"] = "door"  # one episode of another task (the frames stay touch's: only the filter reads it)
    write_manifest(mixed, rows)
    assert episodes_of_tasks(mixed, [0, 1, 2], ("door",)) == [1]
    assert episodes_of_tasks(mixed, [0, 2], ("door",)) == []
    assert episodes_of_tasks(mixed, [0, 1, 2], ()) == [0, 1, 2]
    out = tmp_path / "touch_only"
    args = ["policy", "train", "--data", str(mixed), "--batch", "4", "--force", "none", "--steps", "1", "--in-memory"]
    assert main([*args, "--out", str(out), "--tasks", "touch"]) == 0
    state = json.loads((out / "last" / "training_state" / "training_step.json").read_text())
    assert state["tasks"] == ["touch"]
    assert main([*args, "--out", str(tmp_path / "none_left"), "--tasks", "wipe"]) == 2  # a clear error
    assert "no training episodes of task(s) wipe" in capsys.readouterr().err


def test_relative_arm_trains_on_offsets_from_the_measured_joints_and_executes_absolute(policy_dataset, tmp_path):
    from fwbc.policy.data import PolicyDataset

    out = tmp_path / "rel"
    args = ["policy", "train", "--data", str(policy_dataset), "--out", str(out), "--batch", "4", "--force", "none"]
    assert main([*args, "--steps", "1", "--relative-arm", "--in-memory"]) == 0
    policy, pre, post = load_policy(out)
    cfg = policy.config
    assert cfg.use_relative_actions and cfg.chunk_size > 1
    from fwbc.policy.data import split_episodes

    train_eps, _ = split_episodes(3)
    ds = PolicyDataset(policy_dataset, cfg.chunk_size, episodes=train_eps, progress=False, with_estimated=False)
    # the statistics (training episodes only): of action[t + k] − state[t] for the arm, absolute otherwise
    from safetensors.torch import load_file

    stats = load_file(str(out / "last" / "pretrained_model" / "dataset_stats.safetensors"))
    items = [ds[i] for i in range(len(ds))]
    rel = torch.cat([it["action"][:, :6] - it["observation.state"][:6] for it in items]).numpy()
    assert np.allclose(stats["action/mean"][:6].numpy(), rel.mean(0), atol=1e-5)
    assert np.allclose(stats["action/max"][:6].numpy(), rel.max(0), atol=1e-5)
    absolute = torch.stack([it["action"][0, 6:] for it in items]).numpy()  # gripper, base, E pose: per frame
    assert np.allclose(stats["action/mean"][6:].numpy(), absolute.mean(0), atol=1e-5)
    assert np.allclose(stats["action/min"][6:].numpy(), absolute.min(0), atol=1e-6)
    # the model sees offsets; the executed chunk comes back absolute
    item = items[20]
    batch = {k: (v.unsqueeze(0) if isinstance(v, torch.Tensor) else [v]) for k, v in item.items()}
    seen = pre(batch)
    q = item["observation.state"][:6]
    normalised_offset = seen["action"][0, :, :6]
    a_min, a_max = stats["action/q01"][:6], stats["action/q99"][:6]
    assert cfg.normalization_mapping["ACTION"].value == "QUANTILES"  # π0.5's: [q01, q99] → [−1, 1]
    offset = (normalised_offset + 1) / 2 * (a_max - a_min) + a_min
    assert torch.allclose(offset, item["action"][:, :6] - q, atol=1e-4)
    back = post(seen["action"])
    assert torch.allclose(back[0], item["action"], atol=1e-4)
    # a resume must keep the representation; RTC's leftover chunk would be relative to an older state
    assert main([*args, "--steps", "2", "--resume", "--in-memory"]) == 2
    from fwbc.runtime.actors import LocalPolicy

    with pytest.raises(ValueError, match="relative actions"):
        LocalPolicy(out, rtc=True)
