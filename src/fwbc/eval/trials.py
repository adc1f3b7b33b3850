"""A resumable per-trial log: one JSON line per finished trial, appended and flushed, so a killed
benchmark continues where it stopped (trials already in the file are skipped)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from fwbc.data.jsonl import append_jsonl, read_jsonl


class TrialLog:
    def __init__(self, path: str | os.PathLike, key: Callable[[dict], tuple]):
        self.path, self.key = Path(path), key
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # a last line a kill cut short is dropped (that trial runs again); any other broken line is refused
        self.done: dict[tuple, dict] = {self.key(row): row for row in read_jsonl(self.path, repair=True)}

    def __contains__(self, key: tuple) -> bool:
        return key in self.done

    def append(self, row: dict) -> None:
        append_jsonl(self.path, row)
        self.done[self.key(row)] = row


def check_names(kind: str, given, valid) -> None:
    """Refuse a name that is not one of `valid` (a benchmark's variants or tasks), listing them."""
    for name in given:
        if name not in valid:
            raise ValueError(f"unknown {kind} {name!r}; choose from {', '.join(valid)}")
