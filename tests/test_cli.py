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


def test_demo_writes_stream_and_plot(tmp_path):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    st = read_stream(tmp_path / "wall_seed0.parquet")
    assert (tmp_path / "demo.png").stat().st_size > 10_000
    assert st["gt_contact"].sum() > 200  # the push against the wall happened
    assert np.abs(st["force_intent"][:, 0]).max() == 40.0
