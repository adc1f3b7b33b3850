import numpy as np

from fwbc.cli import main
from fwbc.data.stream import read_stream


def test_record_and_bad_input(tmp_path, capsys):
    assert main(["sim", "record", "--scenario", "stand", "--seconds", "0.5", "--out", str(tmp_path)]) == 0
    st = read_stream(tmp_path / "stand_seed0.parquet")
    assert len(st["t_s"]) == 100
    assert main(["sim", "record", "--scenario", "stand", "--seconds", "-1", "--out", str(tmp_path)]) == 2
    assert "positive" in capsys.readouterr().err
    assert main(["sim", "record", "--scenario", "push", "--push-n", "nan", "--out", str(tmp_path)]) == 2
    assert main(["sim", "record", "--scenario", "payload", "--payload-kg", "-1", "--out", str(tmp_path)]) == 2


def test_unknown_scenario_is_an_argparse_error(capsys):
    try:
        main(["sim", "record", "--scenario", "dance"])
    except SystemExit as e:
        assert e.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_demo_runs_the_policy_in_closed_loop_and_writes_video_and_plots(tmp_path, capsys):
    import json

    assert main(["demo", "--out", str(tmp_path), "--max-seconds", "1.0", "--quiet"]) == 0
    rows = json.loads((tmp_path / "demo.json").read_text())
    assert [r["task"] for r in rows] == ["door", "wipe"]
    for r in rows:
        assert (tmp_path / f"{r['task']}_fwbc.mp4").stat().st_size > 5_000
        assert (tmp_path / f"{r['task']}_fwbc.png").stat().st_size > 20_000
        assert 0 <= r["stage_on"] <= 5 and np.isfinite(r["force_mae_n"])
    assert "stage" in capsys.readouterr().out


def test_rollout_prints_one_json_line_and_logs_a_replayable_episode(tmp_path, capsys):
    import json

    from fwbc.data.stream import read_stream

    argv = ["rollout", "--policy", "tiny_estimated", "--task", "door", "--seed", "7", "--out", str(tmp_path)]
    argv += ["--compensation", "on", "--max-seconds", "1.5", "--latency-ms", "80", "--quiet"]
    assert main(argv) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    res = json.loads(line)
    assert res["task"] == "door" and res["seed"] == 7 and not res["fell"]
    assert res["sim_s"] == 1.5 and res["query"]["latency_ms_median"] == 80.0
    st = read_stream(tmp_path / "stream" / "ep_000000.parquet")
    fr = np.load(tmp_path / "frames" / "ep_000000.npz")
    assert fr["chunk_actions"].shape[1:] == (15, 16) and len(fr["state"]) == 23
    assert np.allclose(fr["chunk_t_ready_s"] - fr["chunk_t_obs_s"], 0.08)
    assert st["est_valid"].all() and (st["action_source"] != "").all()
    # the live estimate equals `fwbc estimator run` on the episode's own stream
    import pyarrow.parquet as pq

    stream = str(tmp_path / "stream" / "ep_000000.parquet")
    assert main(["estimator", "run", "--stream", stream, "--out", str(tmp_path / "e.parquet")]) == 0
    est = pq.read_table(tmp_path / "e.parquet").column("tau_ext_hat").combine_chunks().flatten().to_numpy()
    est = est.reshape(-1, 6)
    np.testing.assert_allclose(st["tau_ext_hat"], est, atol=1e-9, rtol=0)
    assert main(["rollout", "--policy", "no_such_policy", "--task", "door", "--seed", "1", "--out", str(tmp_path)]) == 2
    assert main(["rollout", "--policy", "ws://localhost:8000", "--task", "door", "--seed", "1", "--out", "x"]) == 2


def test_rollout_without_policy_or_replay_and_bench_with_bad_variant_are_clear_errors(tmp_path, capsys):
    from fwbc.cli import main

    assert main(["rollout", "--out", str(tmp_path)]) == 2
    assert "needs --policy, --task, --seed" in capsys.readouterr().err
    assert main(["rollout", "--replay", str(tmp_path), "--episode", "3", "--out", str(tmp_path / "r")]) == 2
    assert "no finished episode 3" in capsys.readouterr().err
    assert main(["bench", "operator", "--variants", "bogus", "--seeds", "1-1", "--json", str(tmp_path / "b.json")]) == 2
    assert "unknown variant" in capsys.readouterr().err


def test_a_wiping_rollout_repeats_the_bench_trial_of_its_seed(tmp_path):
    # the bench draws wiping's stains per seed (1 : 2 in- : out-of-domain); a rollout of the same seed
    # without --variant must build that same world, or a trace of "trial S" shows another episode
    import json

    from fwbc.eval.success_bench import run_trial, stain_family

    for seed in (33000, 33001):
        out = tmp_path / str(seed)
        argv = ["rollout", "--policy", "tiny_estimated", "--task", "wipe", "--seed", str(seed), "--out", str(out)]
        assert main([*argv, "--max-seconds", "0.2", "--latency-ms", "70", "--quiet"]) == 0
        meta = json.loads((out / "rollout_ep_000000.json").read_text())
        policies = {"estimated": "tiny_estimated"}
        rec = run_trial("fi", "wipe", seed, policies, max_seconds=0.2, inference={"latency_ms": 70})
        assert meta["metrics"]["stain_family"] == rec["metrics"]["stain_family"] == stain_family(seed)
        assert meta["task_values"] == rec["task_values"]
    assert stain_family(33000) == "id" and stain_family(33001) == "ood"
