import numpy as np
import pytest

from fwbc.data.stream import REQUIRED_COLUMNS, StreamFileError, StreamWriter, read_stream
from fwbc.runtime.record import record


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec")
    return record("push", 3.0, 0, out, push_n=30.0, progress=False)


def test_stream_has_exactly_the_design_columns(recorded):
    st = read_stream(recorded.stream_path)
    for name, (width, _) in REQUIRED_COLUMNS.items():
        assert name in st
        assert st[name].shape == ((recorded.n_ticks, width) if width else (recorded.n_ticks,))
    assert np.allclose(np.diff(st["t_s"]), 1 / 200)
    assert st["gt_contact"].dtype == bool and st["gt_contact"].any()
    # ground truth during the push: 30 N along world x at E, from the sample after it is applied
    on = st["phase"] == "contact-hold"
    assert st["gt_wrench_body"][np.argmax(on), 0] == 0.0
    on[np.argmax(on)] = False
    assert np.allclose(st["gt_wrench_body"][on][:, 0], 30.0, rtol=0.05)


def test_truncated_file_gets_a_clear_error(recorded, tmp_path):
    data = recorded.stream_path.read_bytes()
    bad = tmp_path / "truncated.parquet"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(StreamFileError, match="truncated.parquet"):
        read_stream(bad)
    with pytest.raises(StreamFileError, match="no such"):
        read_stream(tmp_path / "missing.parquet")


def test_writer_rejects_incomplete_rows(tmp_path):
    w = StreamWriter(tmp_path / "x.parquet")
    with pytest.raises(KeyError, match="lacks columns"):
        w.append({"t_s": 0.0})
    assert not (tmp_path / "x.parquet").exists()
