"""Atomic Zarr v3 writes: the primitives every store of dp_hev is built with.

A store (or a group added to one) is written under a temporary name beside its destination and renamed
into place only after its last byte is written, so a reader never sees a half-written store and a
failed write never destroys the store it was replacing. The run stores (:mod:`dp_hev.runs.store`), the
motor map and the sweep and study outputs all use these.
"""

from __future__ import annotations

import os
import shutil
import uuid
from pathlib import Path

import xarray as xr
import zarr

from ..errors import StoreError
from .identity import json_safe   # re-exported: its home is the run identity's canonical form

__all__ = ["temporary_sibling", "check_destination", "replace_atomically", "atomic_zarr_write",
           "write_group_atomically", "write_groups_atomically", "json_safe"]


def temporary_sibling(path: Path) -> Path:
    """A fresh temporary path beside ``path`` (same filesystem, so rename is atomic)."""
    return path.with_name(f".{path.name}.partial-{os.getpid()}-{uuid.uuid4().hex[:8]}")


def check_destination(path: str | Path, overwrite: bool) -> Path:
    """Refuse an existing destination unless ``overwrite``; returns the path."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise StoreError(f"{path}: output store already exists; pass --overwrite to replace it")
    if not path.parent.exists():
        raise StoreError(f"{path}: parent directory {path.parent} does not exist")
    return path


def replace_atomically(tmp: Path, path: Path) -> None:
    """Move ``tmp`` to ``path``, replacing an existing ``path`` with a rename-aside (never half-deleted)."""
    if path.exists():
        aside = temporary_sibling(path)
        os.rename(path, aside)
        os.rename(tmp, path)
        shutil.rmtree(aside, ignore_errors=True)
    else:
        os.rename(tmp, path)


def atomic_zarr_write(ds: xr.Dataset, path: str | Path) -> None:
    """Write ``ds`` as a Zarr v3 store at ``path`` atomically (replacing an existing store)."""
    path = Path(path)
    tmp = temporary_sibling(path)
    try:
        ds.to_zarr(tmp, mode="w", zarr_format=3, consolidated=False)
        replace_atomically(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def write_groups_atomically(path: str | Path, groups: dict, attrs: dict | None = None) -> Path:
    """Write a new Zarr v3 store at ``path``: one group per Dataset of ``groups`` (``{name: Dataset}``) and
    ``attrs`` (JSON-ready) at its root, built under a temporary name and renamed into place (replacing an existing
    store); on any failure nothing is left at ``path`` that was not there before. Returns ``path``."""
    path = Path(path)
    tmp = temporary_sibling(path)
    try:
        root = zarr.open_group(tmp, mode="w", zarr_format=3)
        if attrs:
            root.attrs.update(attrs)
        for name, ds in groups.items():
            ds.to_zarr(tmp, group=name, mode="w", zarr_format=3, consolidated=False)
        replace_atomically(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return path


def write_group_atomically(store_path: str | Path, group: str, ds: xr.Dataset) -> None:
    """Write ``ds`` as subgroup ``group`` of an existing local store, replacing it atomically."""
    store_path = Path(store_path)
    tmp_name = f"_{group}_partial_{uuid.uuid4().hex[:8]}"
    try:
        ds.to_zarr(store_path, group=tmp_name, mode="w", zarr_format=3, consolidated=False)
        replace_atomically(store_path / tmp_name, store_path / group)
    finally:
        if (store_path / tmp_name).exists():
            shutil.rmtree(store_path / tmp_name, ignore_errors=True)
