"""A resumable per-trial log: one JSON line per finished trial, appended and flushed, so a killed
benchmark continues where it stopped (trials already in the file are skipped)."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path


class TrialLog:
    def __init__(self, path: str | os.PathLike, key: Callable[[dict], tuple]):
        self.path, self.key = Path(path), key
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.done: dict[tuple, dict] = {}
        lines = self.path.read_text().splitlines() if self.path.exists() else []
        for n, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                if n == len(lines):  # the line a kill cut short: dropped, that trial runs again
                    self.path.write_text("".join(x + "\n" for x in lines[:-1]))
                    continue
                raise ValueError(f"{self.path}: line {n} is not valid JSON") from None
            self.done[self.key(row)] = row

    def __contains__(self, key: tuple) -> bool:
        return key in self.done

    def append(self, row: dict) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps(row) + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.done[self.key(row)] = row


def check_names(kind: str, given, valid) -> None:
    """Refuse a name that is not one of `valid` (a benchmark's variants or tasks), listing them."""
    for name in given:
        if name not in valid:
            raise ValueError(f"unknown {kind} {name!r}; choose from {', '.join(valid)}")
