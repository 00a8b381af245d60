"""The scored suites' cases: ``scenarios/suites/*.toml`` (or a suite file of your own) read into :class:`Case` tuples
(``dp-hev suite list``)."""

from __future__ import annotations

from dataclasses import dataclass

from ..base.records import read_toml
from ..base.resources import resolve_named_file, shipped_names
from ..errors import InputError

__all__ = ["Case", "SUITES", "suite_cases", "is_suite_file"]


@dataclass(frozen=True)
class Case:
    """One case: a shipped scenario (``kind = "route"``) or drive cycle (``"cycle"``) and a transmission.

    ``source`` names a shipped scenario or cycle, or (a route) a scenario file, a relative path resolved against
    ``folder``, the suite file's folder (``../city/city-r01.toml``: the drawn route suites keep their scenarios in a
    folder of their own). A cycle case drives the cycle from ``from_s`` (default its start, time then counted from
    there) to ``until_s`` (default its end)."""
    name: str
    kind: str
    source: str
    transmission: str
    until_s: float | None = None
    description: str = ""
    #: the suite that defines the case (whose shipped store holds its baseline of record)
    origin: str = ""
    from_s: float | None = None
    #: the folder of the suite file that defines the case (a relative ``source`` path starts there)
    folder: str = ""


def is_suite_file(suite: str) -> bool:
    """Whether ``suite`` names a suite file of the user's (a path) rather than a shipped suite."""
    return str(suite).endswith(".toml")


def extended_suite(name: str, path, base) -> str:
    """The suite that suite ``name`` (read from ``path``) extends: ``base`` as written, except that a suite file of
    the user's extends a file beside it (by its name or a relative path) before a shipped suite."""
    base = str(base)
    if is_suite_file(name):
        sibling = path.parent / (base if base.endswith(".toml") else f"{base}.toml")
        if sibling.is_file() or base.endswith(".toml"):
            return str(sibling)
    return base


def _load_suite(name: str, seen: tuple[str, ...] = ()) -> tuple[Case, ...]:
    """The cases of the suite ``name`` (shipped, or a path to a suite file): its ``[[cases]]``, or (``extends``)
    those of another, ``only`` kept. A suite file's cases have its path as their ``origin`` (their baselines of
    record live beside it, :func:`dp_hev.closed_loop.baselines.record_path`)."""
    path = resolve_named_file(name, "suites")
    table = read_toml(path, "suite")
    if "extends" in table:
        base = extended_suite(name, path, table["extends"])
        if base in seen + (name,):
            raise InputError(f"{path}: suite {name!r} extends itself (through {' -> '.join(seen + (name,))})")
        cases = _load_suite(base, seen + (name,))
        only = table.get("only")
        if only is not None:
            missing = sorted(set(only) - {c.name for c in cases})
            if missing:
                raise InputError(f"{path}: only = {missing}: not cases of suite {table['extends']!r}")
            cases = tuple(c for c in cases if c.name in only)
        return cases
    try:
        return tuple(Case(**case, origin=name, folder=str(path.parent)) for case in table["cases"])
    except (KeyError, TypeError) as err:
        raise InputError(f"{path}: a suite needs [[cases]] tables of name, kind, source, transmission "
                         f"[, from_s, until_s, description] ({err})") from None


#: the scored suites, ``scenarios/suites/*.toml`` (:mod:`dp_hev.base.resources`): name -> its cases in order; the
#: standard suite first (``dp-hev suite list`` and the leaderboards list it first)
SUITES: dict[str, tuple[Case, ...]] = {name: _load_suite(name) for name in
                                       sorted(shipped_names("suites"), key=lambda k: (k != "standard", k))}


def suite_cases(suite: str, only: list[str] | None = None) -> tuple[Case, ...]:
    """The cases of a shipped suite by name, or of a suite file (a path ending in ``.toml``), ``only`` kept."""
    if is_suite_file(suite):
        cases = _load_suite(suite)
    elif suite not in SUITES:
        raise InputError(f"--suite {suite!r}: allowed {', '.join(SUITES)} or a path to a suite .toml")
    else:
        cases = SUITES[suite]
    if only:
        names = [c.name for c in cases]
        bad = [n for n in only if n not in names]
        if bad:
            raise InputError(f"--cases {','.join(bad)}: not in suite {suite!r}; allowed {', '.join(names)}")
        cases = tuple(c for c in cases if c.name in only)
    return cases
