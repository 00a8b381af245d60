"""Checkpoints of a running solve, so that an interrupted solve resumes bit-identically.

A checkpoint is a Zarr v3 store beside the destination store (``.NAME.checkpoint``) holding the value
functions of the backward pass in progress (one chunk per stage, written as each stage completes),
plus ``progress.json`` (replaced atomically): the fingerprint of the problem, the multiplier
iterations already finished and the lowest completed stage of the pass in progress. Completed
stages are flushed to disk at most every ``DP_HEV_CHECKPOINT_INTERVAL_S`` seconds (default 2; each
flush writes the stages completed since the last one, then the progress), so checkpointing costs a
few percent of a solve; an interruption loses at most that much work.

Resuming replays the finished iterations from the record (the multiplier search is deterministic, so
it asks for the same multipliers again), reloads the completed stages of the interrupted pass and
continues it below them; the kernels are deterministic, so the result is bit-identical to a run
that was never interrupted. A chunk being written when the process died belongs to a stage that
``progress.json`` does not yet list as complete, so it is recomputed.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import zarr

from .._version import __version__
from ..errors import StoreError

__all__ = ["Checkpoint", "checkpoint_path"]


def checkpoint_path(store: str | Path) -> Path:
    """The checkpoint location of the run store ``store``."""
    store = Path(store)
    return store.with_name(f".{store.name}.checkpoint")


class Checkpoint:
    """Progress of one solve on disk (see the module docstring)."""

    def __init__(self, path: Path, group: zarr.Group, progress: dict):
        self.path = path
        self.values = group["value_function"]
        self.progress = progress
        self.interval_s = float(os.environ.get("DP_HEV_CHECKPOINT_INTERVAL_S", "2.0"))
        self._pending: list[tuple[int, np.ndarray]] = []
        self._last_flush = time.monotonic()

    @classmethod
    def create(cls, path: str | Path, key: str, shape: tuple[int, ...]) -> "Checkpoint":
        path = Path(path)
        if path.exists():
            shutil.rmtree(path)
        g = zarr.open_group(path, mode="w", zarr_format=3)
        # uncompressed: a checkpoint is temporary and written often, so write speed matters more than size
        g.create_array("value_function", shape=shape, dtype="float64", chunks=(1,) + tuple(shape[1:]),
                       fill_value=np.nan, compressors=None)
        ck = cls(path, g, {"fingerprint": key, "dp_hev_version": __version__, "iterations": [], "current": None,
                           "warm_start": None})
        ck._save()
        return ck

    @classmethod
    def open(cls, path: str | Path, key: str) -> "Checkpoint":
        path = Path(path)
        try:
            progress = json.loads((path / "progress.json").read_text())
            g = zarr.open_group(path, mode="r+")
        except (OSError, ValueError) as exc:
            raise StoreError(f"{path}: checkpoint unreadable ({exc}); start over with --overwrite") from None
        if progress.get("fingerprint") != key:
            raise StoreError(f"{path}: checkpoint belongs to a different scenario, grid, parameter set or solver "
                             f"settings; start over with --overwrite")
        return cls(path, g, progress)

    def _save(self) -> None:
        tmp = self.path / "progress.json.tmp"
        tmp.write_text(json.dumps(self.progress))
        os.replace(tmp, self.path / "progress.json")

    # --- recording -------------------------------------------------------------------------
    def begin_pass(self, index: int, mu: float) -> None:
        self._pending.clear()
        self.progress["current"] = {"index": index, "mu": mu, "completed_stage": None}
        self._save()

    def stage_done(self, k: int, values_k: np.ndarray) -> None:
        """Stage ``k`` is complete (``values_k`` stays valid until the pass ends); flush if due."""
        self._pending.append((k, values_k))
        if time.monotonic() - self._last_flush >= self.interval_s:
            self.flush()

    def flush(self) -> None:
        """Write the pending stages, then record the lowest of them as completed."""
        if not self._pending:
            return
        ks = [k for k, _ in self._pending]
        lo, hi = min(ks), max(ks)
        if hi - lo + 1 == len(ks):   # one contiguous block (always, for a backward pass): one write call
            block = np.empty((len(ks),) + self._pending[0][1].shape)
            for k, v in self._pending:
                block[k - lo] = v
            self.values[lo:hi + 1] = block
        else:
            for k, v in self._pending:
                self.values[k] = v
        self.progress["current"]["completed_stage"] = self._pending[-1][0]
        self._pending.clear()
        self._save()
        self._last_flush = time.monotonic()

    def end_pass(self, record: dict) -> None:
        self.flush()
        self.progress["iterations"].append(record)
        self.progress["current"] = None
        self._save()

    def set_warm_start(self, mu0: float, slope: float | None) -> None:
        self.progress["warm_start"] = {"mu0": mu0, "slope": slope}
        self._save()

    # --- replaying -------------------------------------------------------------------------
    def resumable_stage(self, index: int, mu: float) -> int | None:
        """Lowest completed stage of pass ``index`` if it was interrupted at multiplier ``mu``."""
        cur = self.progress.get("current")
        if cur and cur["index"] == index and cur["mu"] == mu:
            return cur["completed_stage"]
        return None

    def load_values(self, out: np.ndarray, from_stage: int) -> None:
        out[from_stage:] = self.values[from_stage:]

    def remove(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)
