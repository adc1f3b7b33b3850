"""One home for the figures a benchmark publishes: `--json PATH` on every script in benchmarks/
writes its figures with how they were made (the command line, the commit, the date, the machine),
so that every figure in README and docs has a file beside the doc and a command to make it again."""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

import numpy as np


def add_json_arg(ap: argparse.ArgumentParser, example: str) -> None:
    """The `--json PATH` option every benchmark shares (`example`: where its doc keeps the file)."""
    ap.add_argument("--json", default=None, metavar="PATH", help=f"write the figures here too, e.g. {example}")


def _plain(x):
    """JSON-ready: numpy scalars and arrays to Python numbers and lists, rounded to 6 significant digits."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float):
        return float(f"{x:.6g}") if np.isfinite(x) else None
    return x


def _commit() -> str:
    try:
        root = Path(__file__).resolve().parents[3]
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True
        ).stdout.strip()
        return out.stdout.strip() + ("+changes" if dirty else "") if out.returncode == 0 else ""
    except OSError:
        return ""


def provenance(argv: list[str] | None = None) -> dict:
    """How a figure was made: the command, the commit, the date, and the machine it ran on."""
    argv = sys.argv if argv is None else argv
    script = Path(argv[0])
    try:
        script = script.resolve().relative_to(Path.cwd())
    except ValueError:
        pass
    return {
        "command": "python " + " ".join(shlex.quote(a) for a in [str(script), *argv[1:]]),
        "commit": _commit(),
        "date_utc": datetime.now(UTC).strftime("%Y-%m-%d %H:%M"),
        "machine": {
            "cpus": os.cpu_count(),
            "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(),
        },
    }


def write_figures(path: str | os.PathLike | None, figures: dict, argv: list[str] | None = None) -> Path | None:
    """Write {"provenance": …, "figures": figures} to `path` (no-op for None); returns the path."""
    if path is None:
        return None
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps({"provenance": provenance(argv), "figures": _plain(figures)}, indent=2) + "\n")
    print(f"figures: {p}")
    return p


__all__ = ["add_json_arg", "provenance", "write_figures"]
