"""The one loader of shipped named data: parameter sets, scenarios, grids, drive cycles, suites.

Where each kind lives (found through :mod:`importlib.resources`):

==============  =====================================  ============================================
kind            in the package (wheel, any install)    in a source checkout / editable install
==============  =====================================  ============================================
``parameters``  ``dp_hev/model/params/*.toml``          the same (the parameter sets are part of the model)
``scenarios``   ``dp_hev/_data/scenarios/*.toml``       the repository's ``scenarios/``
``grids``       ``dp_hev/_data/grids/*.toml``           the repository's ``grids/``
``cycles``      ``dp_hev/_data/scenarios/cycles/*.csv`` the repository's ``scenarios/cycles/``
``suites``      ``dp_hev/_data/scenarios/suites/*.toml`` the repository's ``scenarios/suites/``
``baselines``   ``dp_hev/_data/scenarios/baselines/``   the repository's ``scenarios/baselines/`` (``SUITE.zarr.zip``)
==============  =====================================  ============================================

A wheel carries the repository's ``scenarios/`` and ``grids/`` under ``dp_hev/_data/`` (pyproject's
``force-include``); a checkout reads them where they are edited. A name resolves to a shipped file; anything
with the kind's suffix, or any existing path, is taken as a path.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from ..errors import InputError

__all__ = ["KINDS", "data_dir", "shipped_files", "shipped_names", "resolve_named_file"]

#: kind -> (package, folder inside it, folder in a source checkout or None, suffix, what one file is called)
KINDS = {
    "parameters": ("dp_hev.model", "params", None, ".toml", "parameter set"),
    "scenarios": ("dp_hev", "_data/scenarios", "scenarios", ".toml", "scenario"),
    "grids": ("dp_hev", "_data/grids", "grids", ".toml", "grid"),
    "cycles": ("dp_hev", "_data/scenarios/cycles", "scenarios/cycles", ".csv", "cycle"),
    "suites": ("dp_hev", "_data/scenarios/suites", "scenarios/suites", ".toml", "suite"),
    "baselines": ("dp_hev", "_data/scenarios/baselines", "scenarios/baselines", ".zarr.zip", "store of baselines of record"),
}


def _kind(kind: str):
    try:
        return KINDS[kind]
    except KeyError:
        raise ValueError(f"unknown kind of shipped data {kind!r}; allowed {', '.join(KINDS)}") from None


def data_dir(kind: str) -> Path:
    """The directory of the shipped ``kind`` files (see the module docstring)."""
    package, inside, checkout, _, _ = _kind(kind)
    root = files(package)
    candidates = [Path(str(root.joinpath(inside)))]
    if checkout is not None:
        # dp_hev/ sits in the repository root in a checkout: its data folders are beside it
        candidates.append(Path(str(files("dp_hev"))).parent / checkout)
    for candidate in candidates:
        if candidate.is_dir():
            return candidate
    raise InputError(f"shipped {kind} directory not found (broken installation?)")


def shipped_files(kind: str) -> dict[str, Path]:
    """The shipped ``kind`` files by name, sorted by name."""
    suffix = _kind(kind)[3]
    return {p.stem: p for p in sorted(data_dir(kind).glob(f"*{suffix}")) if p.is_file()}


def shipped_names(kind: str) -> list[str]:
    """The names of the shipped ``kind`` files, sorted."""
    return list(shipped_files(kind))


def resolve_named_file(name_or_path: str | Path, kind: str) -> Path:
    """A shipped file by name (``straight-1km``) or a path (anything with the kind's suffix, or an existing file).

    Raises
    ------
    InputError
        A path that does not exist, or an unknown name (the message lists the shipped ones).
    """
    suffix, what = _kind(kind)[3:]
    if not str(name_or_path).strip():
        raise InputError(f"{what} {str(name_or_path)!r}: allowed a shipped name ({', '.join(shipped_names(kind))}) "
                         f"or a path to a {suffix} file")
    p = Path(name_or_path)
    if p.suffix == suffix or p.exists():
        if not p.exists():
            raise InputError(f"{p}: {what} file not found")
        if not p.is_file():
            raise InputError(f"{p}: a directory, not a {what} file")
        return p
    shipped = shipped_files(kind)
    if str(name_or_path) in shipped:
        return shipped[str(name_or_path)]
    raise InputError(f"unknown {what} {str(name_or_path)!r}; shipped: {', '.join(shipped)} "
                     f"(or a path to a {suffix} file)")
