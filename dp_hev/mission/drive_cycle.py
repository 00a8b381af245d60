"""Drive cycles (prescribed speed traces): shipped WLTC class 3a/3b and NEDC, or a CSV of your own.

A cycle file is CSV ``time_s,SPEED[,grade]`` (``grade`` = rise/run, default 0), 1 Hz or any strictly increasing
time base; ``#`` lines are comments. The speed column's header gives its unit: ``speed_m_per_s``, ``speed_km_per_h``
or ``speed_mph`` (:data:`SPEED_COLUMNS`; published cycles are tabulated in km/h or mph). Shipped ones live in
``scenarios/cycles/``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..base.resources import shipped_files

__all__ = ["DriveCycle", "load_cycle", "CYCLE_ALIASES", "SPEED_COLUMNS"]

#: Names that refer to a shipped file of another name.
CYCLE_ALIASES = {"wltc3": "wltc3b"}
#: Speed column headers and their factor to m/s (1 mph = 0.44704 m/s exactly).
SPEED_COLUMNS = {"speed_m_per_s": 1.0, "speed_km_per_h": 1 / 3.6, "speed_mph": 0.44704}
_EXPECTED = f"'time_s,SPEED' or 'time_s,SPEED,grade' with SPEED one of {', '.join(SPEED_COLUMNS)}"


@dataclass(frozen=True)
class DriveCycle:
    """A speed trace: ``time_s`` and ``speed_m_per_s`` (n,), ``sin_grade`` (n,), and where it came from."""
    name: str
    time_s: np.ndarray
    speed_m_per_s: np.ndarray
    sin_grade: np.ndarray
    source: str

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def distance_m(self) -> float:
        return float(np.sum(0.5 * (self.speed_m_per_s[1:] + self.speed_m_per_s[:-1]) * np.diff(self.time_s)))

    def until(self, t_end_s: float) -> "DriveCycle":
        """The first ``t_end_s`` seconds (e.g. 1477 s: WLTC's low, medium and high phases)."""
        if not (self.time_s[0] < t_end_s <= self.time_s[-1]):
            raise InputError(f"cycle {self.name}: --until-s {t_end_s:g}: allowed in ({self.time_s[0]:g}, "
                             f"{self.time_s[-1]:g}]")
        m = self.time_s <= t_end_s
        return DriveCycle(f"{self.name}[0-{t_end_s:g}s]", self.time_s[m], self.speed_m_per_s[m], self.sin_grade[m],
                          self.source)

    def window(self, t_start_s: float, t_end_s: float) -> "DriveCycle":
        """The samples in ``[t_start_s, t_end_s]`` with the time counted from ``t_start_s`` (a phase of the cycle,
        e.g. WLTC's medium phase 589-1022 s); ``window(0, t)`` is :meth:`until` ``(t)``."""
        if t_start_s == self.time_s[0]:
            return self.until(t_end_s)
        if not (self.time_s[0] <= t_start_s < t_end_s <= self.time_s[-1]):
            raise InputError(f"cycle {self.name}: window {t_start_s:g}-{t_end_s:g} s: allowed "
                             f"{self.time_s[0]:g} <= start < end <= {self.time_s[-1]:g}")
        m = (self.time_s >= t_start_s) & (self.time_s <= t_end_s)
        if np.count_nonzero(m) < 2:
            raise InputError(f"cycle {self.name}: window {t_start_s:g}-{t_end_s:g} s holds {np.count_nonzero(m)} "
                             f"sample; allowed a window of at least 2 samples")
        return DriveCycle(f"{self.name}[{t_start_s:g}-{t_end_s:g}s]", self.time_s[m] - t_start_s,
                          self.speed_m_per_s[m], self.sin_grade[m], self.source)


def load_cycle(name_or_path: str | Path) -> DriveCycle:
    """A shipped cycle by name (``wltc3b``, ``wltc3a``, ``nedc``; ``wltc3`` = ``wltc3b``) or a CSV path.

    Raises
    ------
    InputError
        Unknown name, missing file, malformed CSV (header, numbers, negative speed, non-increasing time).
    """
    shipped = shipped_files("cycles")
    key = CYCLE_ALIASES.get(str(name_or_path), str(name_or_path))
    if key in shipped:
        path = shipped[key]
    else:
        path = Path(name_or_path)
        if path.suffix != ".csv" and not path.exists():
            raise InputError(f"unknown cycle {str(name_or_path)!r}; shipped: {', '.join(sorted(shipped) + ['wltc3'])} "
                             f"(or a path to a CSV time_s,speed_m_per_s|speed_km_per_h|speed_mph[,grade])")
        if not path.exists():
            raise InputError(f"{path}: cycle file not found")
    lines = [ln.strip() for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{path}: empty cycle file")
    head = [h.strip() for h in lines[0].split(",")]
    if (len(head) < 2 or head[0] != "time_s" or head[1] not in SPEED_COLUMNS or len(head) > 3
            or (len(head) == 3 and head[2] != "grade")):
        raise InputError(f"{path}: header {lines[0]!r}: expected {_EXPECTED}")
    speed_col = head[1]
    rows = []
    for n, ln in enumerate(lines[1:], start=2):
        parts = ln.split(",")
        try:
            vals = [float(x) for x in parts]
        except ValueError:
            raise InputError(f"{path}: data line {n}: non-number in {ln!r}") from None
        if len(vals) != len(head) or not all(np.isfinite(vals)):
            raise InputError(f"{path}: data line {n}: expected {len(head)} finite numbers, got {ln!r}")
        rows.append(vals)
    a = np.array(rows)
    if a.shape[0] < 2:
        raise InputError(f"{path}: a cycle needs at least 2 samples, got {a.shape[0]}")
    t, v = a[:, 0], a[:, 1] * SPEED_COLUMNS[speed_col]
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise InputError(f"{path}: time_s must increase strictly; t = {t[i]:g} s is followed by {t[i + 1]:g} s")
    if np.any(v < 0):
        raise InputError(f"{path}: {speed_col} = {a[:, 1][v < 0][0]:g} at t = {t[v < 0][0]:g} s: allowed >= 0")
    g = a[:, 2] if a.shape[1] == 3 else np.zeros_like(t)
    return DriveCycle(path.stem if key in shipped else str(path.stem), t, v, g / np.sqrt(1 + g * g), str(path))
