"""A suite's cases as plain files, for people who train or tune elsewhere: ``dp-hev suite export NAME DIR``.

Each route case becomes a scenario TOML (the case's transmission written into it) beside a copy of its route file;
each cycle case a CSV ``time_s,speed_m_per_s,grade`` of the window it drives (time from 0). ``cases.json`` lists
every case with its files and its shipped baseline of record (fuel, error estimate, grid, whether it matches the
installed code) and the suite's attribution. The folder is built beside ``DIR`` and renamed into place, so an
error leaves nothing half-written.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np

from ..base.zarr_io import temporary_sibling
from ..errors import InputError

__all__ = ["export_suite"]


def _route_case(case, out: Path) -> dict:
    from ..base.records import read_toml
    from ..base.resources import resolve_named_file
    from .baselines import case_scenario_path
    src = resolve_named_file(case_scenario_path(case), "scenarios")
    text = src.read_text(encoding="utf-8")
    table = read_toml(src, "scenario")
    files = [f"{case.name}.toml"]
    route_file = table.get("route", {}).get("file")
    if route_file is not None:
        route_src = (src.parent / route_file)
        new_name = f"{case.name}{''.join(Path(route_file).suffixes)}"
        shutil.copyfile(route_src, out / new_name)
        text, n = re.subn(rf'(?m)^file\s*=\s*{re.escape(json.dumps(route_file))}', f'file = {json.dumps(new_name)}',
                          text, count=1)
        if n != 1:
            raise InputError(f"{src}: cannot rewrite its [route] file = {route_file!r} line (expected "
                             f"file = \"...\" on a line of its own)")
        files.append(new_name)
    # the case's transmission, whatever the scenario file says (a case may drive a scenario with either)
    text, n = re.subn(r'(?m)^transmission\s*=\s*"[^"]*"', f'transmission = "{case.transmission}"', text, count=1)
    if n != 1:
        raise InputError(f"{src}: cannot rewrite its transmission = \"...\" line")
    header = f"# Case {case.name} of a dp_hev suite, exported from {src.name} (transmission = the case's).\n"
    (out / files[0]).write_text(header + text, encoding="utf-8")
    return {"files": files}


def _cycle_case(case, out: Path) -> dict:
    from .baselines import case_problem
    cyc, _ = case_problem(case)
    grade = cyc.sin_grade / np.sqrt(1.0 - cyc.sin_grade ** 2)
    rows = "\n".join(f"{t:g},{v:.6f},{g:.6f}" for t, v, g in zip(cyc.time_s, cyc.speed_m_per_s, grade))
    name = f"{case.name}.csv"
    (out / name).write_text(f"# Case {case.name} of a dp_hev suite: {cyc.name}, from {Path(cyc.source).name}\n"
                            f"time_s,speed_m_per_s,grade\n{rows}\n", encoding="utf-8")
    return {"files": [name], "duration_s": cyc.duration_s, "distance_m": cyc.distance_m}


def export_suite(suite: str, directory: str | Path, overwrite: bool = False) -> dict:
    """Write the cases of ``suite`` into ``directory`` (see the module docstring); returns the ``cases.json``
    content.

    Raises
    ------
    InputError
        Unknown suite, ``directory`` exists (without ``overwrite``) or its parent does not.
    """
    from .._version import __version__
    from ..base.resources import resolve_named_file
    from ..base.records import read_toml
    from .baselines import record_status
    from .cases import suite_cases
    cases = suite_cases(suite)
    out = Path(directory)
    if out.exists() and not overwrite:
        raise InputError(f"{out}: exists; pass --overwrite to replace it")
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: a file, not a directory")
    if not out.parent.is_dir():
        raise InputError(f"{out}: directory {out.parent} does not exist")
    status = {}
    for origin in dict.fromkeys(c.origin for c in cases):
        status.update({r["case"]: r for r in record_status(origin)})
    table = read_toml(resolve_named_file(suite, "suites"), "suite")
    tmp = temporary_sibling(out)
    tmp.mkdir()
    try:
        rows = []
        for case in cases:
            row = {"case": case.name, "kind": case.kind, "transmission": case.transmission, "source": case.source,
                   "from_s": case.from_s, "until_s": case.until_s, "description": case.description}
            row |= _route_case(case, tmp) if case.kind == "route" else _cycle_case(case, tmp)
            st = status.get(case.name, {"shipped": False})
            row["baseline_of_record"] = ({k: st[k] for k in ("grid", "fuel_g", "fuel_error_estimate_g", "error_pct",
                                                             "matches_code", "solved_utc")} if st["shipped"] else None)
            rows.append(row)
        facts = {"suite": suite, "description": table.get("description", ""), "dp_hev_version": __version__,
                 "attribution": _attribution(suite),
                 "note": "fuel_g is the DP's; the true optimum lies in [fuel_g - fuel_error_estimate_g, fuel_g]",
                 "cases": rows}
        (tmp / "cases.json").write_text(json.dumps(facts, indent=1) + "\n", encoding="utf-8")
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return facts


def _attribution(suite: str) -> str:
    """The suite's ``attribution``, else that of the suite it extends (the data's licence travels with its cases)."""
    from ..base.records import read_toml
    from ..base.resources import resolve_named_file
    from .cases import extended_suite
    path = resolve_named_file(suite, "suites")
    table = read_toml(path, "suite")
    if table.get("attribution") or "extends" not in table:
        return table.get("attribution", "")
    return _attribution(extended_suite(suite, path, table["extends"]))
