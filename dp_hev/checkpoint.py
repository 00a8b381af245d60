"""Checkpoints of a running solve, so that an interrupted solve resumes bit-identically.

A checkpoint is a Zarr v3 store beside the destination store (``.NAME.checkpoint``) holding the value
functions of the backward pass in progress (one chunk per stage, written as each stage completes),
plus ``progress.json`` (replaced atomically after each stage): the fingerprint of the problem, the
multiplier iterations already finished and the lowest completed stage of the pass in progress.

Resuming replays the finished iterations from the record (the multiplier search is deterministic, so
it asks for the same multipliers again), reloads the completed stages of the interrupted pass and
continues it below them; the kernels are deterministic, so the result is bit-identical to a run
that was never interrupted. A chunk being written when the process died belongs to a stage that
``progress.json`` does not yet list as complete, so it is recomputed.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import numpy as np
import zarr

from ._version import __version__
from .errors import StoreError

__all__ = ["Checkpoint", "checkpoint_path", "fingerprint"]


def checkpoint_path(store: str | Path) -> Path:
    """The checkpoint location of the run store ``store``."""
    store = Path(store)
    return store.with_name(f".{store.name}.checkpoint")


def fingerprint(*parts) -> str:
    """Content hash of JSON-serialisable parts (arrays by their bytes)."""
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, np.ndarray):
            h.update(np.ascontiguousarray(p).tobytes())
        else:
            h.update(json.dumps(p, sort_keys=True, default=str).encode())
    return h.hexdigest()


class Checkpoint:
    """Progress of one solve on disk (see the module docstring)."""

    def __init__(self, path: Path, group: zarr.Group, progress: dict):
        self.path = path
        self.values = group["value_function"]
        self.progress = progress

    @classmethod
    def create(cls, path: str | Path, key: str, shape: tuple[int, ...]) -> "Checkpoint":
        path = Path(path)
        if path.exists():
            shutil.rmtree(path)
        g = zarr.open_group(path, mode="w", zarr_format=3)
        g.create_array("value_function", shape=shape, dtype="float64", chunks=(1,) + tuple(shape[1:]),
                       fill_value=np.nan)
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
        self.progress["current"] = {"index": index, "mu": mu, "completed_stage": None}
        self._save()

    def stage_done(self, k: int, values_k: np.ndarray) -> None:
        self.values[k] = values_k
        self.progress["current"]["completed_stage"] = k
        self._save()

    def end_pass(self, record: dict) -> None:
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
