"""Where the shipped data files (scenarios, grids) live.

In a source checkout or editable install they are the repository's top-level ``scenarios/`` and
``grids/``; a wheel carries copies under ``dp_hev/_data/``.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError

__all__ = ["data_dir", "resolve_named_file"]

_PACKAGE = Path(__file__).resolve().parents[1]   # the dp_hev package directory


def data_dir(kind: str) -> Path:
    """The directory of shipped ``kind`` files (``"scenarios"`` or ``"grids"``)."""
    for candidate in (_PACKAGE / "_data" / kind, _PACKAGE.parent / kind):
        if candidate.is_dir():
            return candidate
    raise InputError(f"shipped {kind} directory not found (broken installation?)")


def resolve_named_file(name_or_path: str | Path, kind: str) -> Path:
    """A shipped file by name (``straight-1km``) or a path to a ``.toml`` file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.exists():
            raise InputError(f"{p}: {kind[:-1]} file not found")
        return p
    d = data_dir(kind)
    candidate = d / f"{name_or_path}.toml"
    if candidate.exists():
        return candidate
    names = sorted(q.stem for q in d.glob("*.toml"))
    raise InputError(f"unknown {kind[:-1]} {str(name_or_path)!r}; shipped: {', '.join(names)} (or a path to a .toml file)")
