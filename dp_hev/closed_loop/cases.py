"""The scored suites' cases: ``scenarios/suites/*.toml`` read into :class:`Case` tuples (``dp-hev suite list``)."""

from __future__ import annotations

from dataclasses import dataclass

from ..base.records import read_toml
from ..base.resources import resolve_named_file, shipped_names
from ..errors import InputError

__all__ = ["Case", "SUITES", "suite_cases"]


@dataclass(frozen=True)
class Case:
    """One case: a shipped scenario (``kind = "route"``) or drive cycle (``"cycle"``) and a transmission."""
    name: str
    kind: str
    source: str
    transmission: str
    until_s: float | None = None
    description: str = ""
    #: the suite that defines the case (whose shipped store holds its baseline of record)
    origin: str = ""


def _load_suite(name: str, seen: tuple[str, ...] = ()) -> tuple[Case, ...]:
    """The cases of the shipped suite ``name``: its ``[[cases]]``, or (``extends``) those of another, ``only`` kept."""
    path = resolve_named_file(name, "suites")
    table = read_toml(path, "suite")
    if "extends" in table:
        if table["extends"] in seen + (name,):
            raise InputError(f"{path}: suite {name!r} extends itself (through {' -> '.join(seen + (name,))})")
        cases = _load_suite(table["extends"], seen + (name,))
        only = table.get("only")
        if only is not None:
            missing = sorted(set(only) - {c.name for c in cases})
            if missing:
                raise InputError(f"{path}: only = {missing}: not cases of suite {table['extends']!r}")
            cases = tuple(c for c in cases if c.name in only)
        return cases
    try:
        return tuple(Case(**case, origin=name) for case in table["cases"])
    except (KeyError, TypeError) as err:
        raise InputError(f"{path}: a suite needs [[cases]] tables of name, kind, source, transmission "
                         f"[, until_s, description] ({err})") from None


#: the scored suites, ``scenarios/suites/*.toml`` (:mod:`dp_hev.base.resources`): name -> its cases in order; the
#: standard suite first (``dp-hev suite list`` and the leaderboards list it first)
SUITES: dict[str, tuple[Case, ...]] = {name: _load_suite(name) for name in
                                       sorted(shipped_names("suites"), key=lambda k: (k != "standard", k))}


def suite_cases(suite: str, only: list[str] | None = None) -> tuple[Case, ...]:
    if suite not in SUITES:
        raise InputError(f"--suite {suite!r}: allowed {', '.join(SUITES)}")
    cases = SUITES[suite]
    if only:
        names = [c.name for c in cases]
        bad = [n for n in only if n not in names]
        if bad:
            raise InputError(f"--cases {','.join(bad)}: not in suite {suite!r}; allowed {', '.join(names)}")
        cases = tuple(c for c in cases if c.name in only)
    return cases
