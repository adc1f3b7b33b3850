"""JSON-lines files: the one reader and appender behind episode manifests and benchmark trial logs.

Each row is appended on its own line and fsynced, so a kill can only cut the last line short.
"""

from __future__ import annotations

import json
import os
from pathlib import Path


def read_jsonl(path: str | os.PathLike, *, repair: bool = False, error: type[Exception] = ValueError) -> list[dict]:
    """The rows of a JSON-lines file (blank lines skipped; [] when the file is missing).

    A line that is not JSON raises `error` naming the file and line. With `repair`, a broken *last*
    line (the one a kill cut short) is instead removed from the file, so appends go on cleanly.
    """
    p = Path(path)
    if not p.exists():
        return []
    lines = p.read_text().splitlines()
    rows = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError as e:
            if repair and n == len(lines):
                p.write_text("".join(x + "\n" for x in lines[:-1]))
                break
            raise error(f"{p}: line {n} is not valid JSON (truncated?): {e.msg}") from None
    return rows


def append_jsonl(path: str | os.PathLike, row: dict) -> None:
    """Append one row as a line, flushed and fsynced before returning."""
    with open(path, "a") as f:
        f.write(json.dumps(row) + "\n")
        f.flush()
        os.fsync(f.fileno())
