"""Benchmark figures on disk: provenance (command, commit, date, machine) and JSON-ready values."""

import json

import numpy as np

from fwbc.eval.report import write_figures


def test_write_figures_records_how_they_were_made(tmp_path):
    figs = {"median_us": np.float32(35.25), "per_joint": np.array([0.5, 1.0]), "n": np.int64(3), "bad": float("nan")}
    p = write_figures(tmp_path / "sub" / "f.json", figs, argv=["benchmarks/x.py", "--seeds", "3"])
    rec = json.loads(p.read_text())
    assert rec["figures"] == {"median_us": 35.25, "per_joint": [0.5, 1.0], "n": 3, "bad": None}
    prov = rec["provenance"]
    assert prov["command"] == "python benchmarks/x.py --seeds 3"
    assert prov["machine"]["cpus"] >= 1 and prov["date_utc"][:2] == "20"
    assert write_figures(None, figs) is None
