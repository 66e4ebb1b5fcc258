"""A label set on disk: Parquet part files that appear atomically, and a manifest.

``LABELS_DIR/parts/part-*.parquet`` hold the rows, each written to a hidden file and renamed
into place, so that a run killed at any moment leaves only whole parts; ``manifest.json`` holds
the settings, their hash, the plan (states file, stride, limit) and one record per run (time,
machine, code version, executor). One run at a time holds ``LABELS_DIR/.lock``.
"""

from __future__ import annotations

import fcntl
import json
import os
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..provenance import write_json
from .schema import LABEL_SCHEMA
from .settings import LabelError

MANIFEST = "manifest.json"


class LabelStore:
    """The label set in folder ``path`` (created on first write)."""

    def __init__(self, path):
        self.path = Path(path)
        self.parts = self.path / "parts"
        self._lock = None
        self._seq = 0

    # -- manifest --------------------------------------------------------------------------
    def manifest(self) -> dict | None:
        """The manifest, or ``None`` for a new set."""
        path = self.path / MANIFEST
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text())
        except ValueError as e:
            raise LabelError(f"{path}: not valid JSON ({e})") from None

    def write_manifest(self, manifest: dict) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        write_json(self.path / MANIFEST, manifest)

    # -- rows ------------------------------------------------------------------------------
    def part_files(self) -> list[Path]:
        return sorted(self.parts.glob("part-*.parquet")) if self.parts.is_dir() else []

    def table(self, columns=None) -> pa.Table | None:
        """Every row of every part (``None`` when there is none yet)."""
        tables = []
        for f in self.part_files():
            try:
                tables.append(pq.read_table(f, columns=columns))
            except (OSError, pa.ArrowException) as e:
                raise LabelError(f"{f}: unreadable part ({e}); move it away and rerun to redo its rows") from None
        return pa.concat_tables(tables) if tables else None

    def done_ids(self) -> set[str]:
        t = self.table(columns=["id"])
        return set() if t is None else set(t.column("id").to_pylist())

    def write_part(self, rows: list[dict]) -> Path | None:
        """``rows`` as a new part: written to a hidden file, then renamed into place."""
        if not rows:
            return None
        self.parts.mkdir(parents=True, exist_ok=True)
        self._seq += 1
        name = f"part-{time.time_ns():020d}-{os.getpid()}-{self._seq:05d}.parquet"
        hidden = self.parts / f".{name}.tmp"
        pq.write_table(pa.Table.from_pylist(rows, schema=LABEL_SCHEMA), hidden)
        with open(hidden, "rb") as f:
            os.fsync(f.fileno())
        os.replace(hidden, self.parts / name)
        return self.parts / name

    # -- one run at a time ---------------------------------------------------------------------
    def lock(self) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        self._lock = open(self.path / ".lock", "w")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            self._lock = None
            raise LabelError(f"{self.path}: another `admpcc labels generate` is writing here") from None
        for stale in self.parts.glob(".part-*.tmp") if self.parts.is_dir() else ():
            stale.unlink()  # a killed run's unfinished part: its rows are redone

    def unlock(self) -> None:
        if self._lock is not None:
            self._lock.close()
            self._lock = None
