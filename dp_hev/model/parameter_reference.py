"""The reference of every key of a parameter set, generated from the record definitions and the shipped file.

Each key's section, name, type, whether it is required (or its default) and its unit come from the
dataclass records of :mod:`dp_hev.model.parameters`; its meaning from the comment beside it in the shipped
``series-hev.toml`` (the one place it is written), or for a key that file leaves at its default, the field's
``metadata["doc"]``. Nothing is typed twice: a new field shows up here with
whatever its record and the shipped file say, and a test checks that every field has a comment.
"""

from __future__ import annotations

import dataclasses
import re
import typing

from ..base.resources import resolve_named_file
from ..base.records import block_type
from .parameters import SECTIONS

__all__ = ["parameter_keys", "format_parameter_keys", "UNIT_SUFFIXES"]

#: key-name suffix -> unit (the SI unit is in each key's name)
UNIT_SUFFIXES = {
    "_rad_per_s": "rad/s", "_N_m": "N m",
    "_kg_per_s": "kg/s", "_J_per_kg": "J/kg", "_kg_per_L": "kg/L", "_N_s2_per_m2": "N s^2/m^2", "_m_per_s2": "m/s^2",
    "_m_per_s3": "m/s^3", "_m_per_s": "m/s", "_per_s": "1/s", "_per_m": "1/m", "_kg": "kg", "_N": "N", "_m": "m",
    "_W": "W", "_V": "V", "_A": "A", "_C": "C", "_Wb": "Wb", "_H": "H", "_ohm": "ohm",
}


def _unit(name: str) -> str:
    for suffix, unit in UNIT_SUFFIXES.items():
        if name.endswith(suffix):
            return unit
    return "1"


def _shipped_comments(name: str = "series-hev") -> dict[tuple[str, str], str]:
    """``(section, key) -> comment`` of the shipped file: the text after ``#`` on a key's line, or the comment lines
    just above a key."""
    comments, section, above = {}, "", []
    for line in resolve_named_file(name, "parameters").read_text().splitlines():
        s = line.strip()
        m = re.match(r"^\[(\w+)\]$", s)
        if m:
            section, above = m.group(1), []
            continue
        if s.startswith("#"):
            above.append(s.lstrip("# ").strip())
            continue
        m = re.match(r"^(\w+)\s*=\s*([^#]*?)(?:#\s*(.*))?$", s)
        if m and section:
            text = " ".join(x for x in (" ".join(above), m.group(3) or "") if x)
            comments[(section, m.group(1))] = text
        above = []
    return comments


def parameter_keys() -> list[dict]:
    """One row per key: ``section``, ``key``, ``type``, ``unit``, ``required``, ``default``, ``meaning``,
    ``shipped`` (the value in ``series-hev``)."""
    from .parameters import load_parameters
    shipped = load_parameters("series-hev").to_dict()
    comments = _shipped_comments()
    rows = []

    def add(sec: str, cls: type, values: dict) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
            hint = hints[f.name]
            block = block_type(hint)
            rows.append({"section": sec, "key": f.name,
                         "type": "table" if block else _type_name(hint),
                         "unit": _unit(f.name), "required": required,
                         "default": None if required else f.default, "shipped": values.get(f.name, None if required else f.default),
                         "meaning": f.metadata.get("doc") or comments.get((sec, f.name), "")})
            if block is not None:
                # a block's own keys, as rows of its sub-table [section.key]
                add(f"{sec}.{f.name}", block, values.get(f.name) or {})

    for sec, cls in SECTIONS.items():
        add(sec, cls, shipped[sec])
    return rows


def _type_name(hint) -> str:
    args = typing.get_args(hint)
    if type(None) in args:
        return f"{_type_name(next(a for a in args if a is not type(None)))} (optional)"
    if typing.get_origin(hint) is tuple:
        return "list of lists" if args and typing.get_origin(args[0]) is tuple else "list"
    return getattr(hint, "__name__", str(hint))


def format_parameter_keys(rows: list[dict]) -> str:
    """The reference as a Markdown table."""
    out = ["| section | key | unit | type | required / default | series-hev | meaning |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        need = "required" if r["required"] else f"default {r['default']!r}"
        out.append(f"| `[{r['section']}]` | `{r['key']}` | {r['unit']} | {r['type']} | {need} | {r['shipped']!r} | "
                   f"{r['meaning'].replace('|', chr(92) + '|')} |")
    return "\n".join(out)
