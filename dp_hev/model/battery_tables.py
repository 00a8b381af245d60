"""The battery's open-circuit voltage and internal resistances over the state of charge (docs/model.md §9).

The paper's pack has one open-circuit voltage and one resistance (``[battery] model = "constant"``, the
default). Cell and pack data in this field come as tables over SoC instead (the QSS/ADVISOR/Autonomie
convention: ``ess_voc``, ``ess_r_dis``, ``ess_r_chg`` over ``ess_soc``): with ``model = "table"`` the battery
is a :class:`BatteryTable` in ``[battery.table]``. Between its SoC points the voltage and both resistances are
linear in SoC; the SoC window ``[soc_min, soc_max]`` must lie inside the table (never extrapolated). The
discharge resistance acts when the current is positive (discharging), the charge resistance when it is
negative; at zero current both give zero loss.

Where the voltage varies with SoC the stage cost depends on the charge: the DP evaluates it at each SoC node
(:mod:`dp_hev.dp.bellman`), the rollouts and simulations at the stage's starting SoC.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import FieldError
from .map_tables import checked_vector, short_value

__all__ = ["BatteryTable", "BATTERY_MODELS", "BATTERY_TABLES", "SOC_PROBES"]

#: the battery models a parameter set may choose (``battery.model``)
BATTERY_MODELS = ("constant", "table")

#: SoC points per table interval at which the limits that hold over the whole window are checked
SOC_PROBES = 16


@dataclass(frozen=True)
class BatteryTable:
    """Open-circuit voltage (V) and internal resistances (ohm) of the pack over its state of charge (0-1),
    linear between the points."""
    soc: tuple[float, ...] = field(metadata={
        "doc": "states of charge of the table, strictly increasing in [0, 1]; they must cover [soc_min, soc_max]"})
    open_circuit_voltage_V: tuple[float, ...] = field(metadata={
        "doc": "the pack's open-circuit voltage at each SoC, V, > 0"})
    resistance_discharge_ohm: tuple[float, ...] = field(metadata={
        "doc": "internal resistance while discharging (current > 0) at each SoC, ohm, > 0"})
    resistance_charge_ohm: tuple[float, ...] | None = field(default=None, metadata={
        "doc": "internal resistance while charging (current < 0) at each SoC, ohm, > 0 (default: the discharge "
               "resistance)"})

    def __post_init__(self):
        s = checked_vector("soc", self.soc, increasing=True, lo=0.0)
        if s[-1] > 1.0:
            raise FieldError("soc", short_value(self.soc), "values in [0, 1]")
        for name in ("open_circuit_voltage_V", "resistance_discharge_ohm", "resistance_charge_ohm"):
            value = getattr(self, name)
            if value is None:
                continue
            a = checked_vector(name, value)
            if a.size != s.size:
                raise FieldError(name, short_value(value), f"one value per SoC point ({s.size})")
            if a.min() <= 0.0:
                raise FieldError(name, short_value(value), f"values > 0 (found {a.min():g})")

    def at(self, soc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Voltage V, discharge and charge resistances ohm at ``soc`` (array_like), linear between the points
        (the end values beyond them)."""
        s = np.asarray(self.soc, float)
        r_dis = np.asarray(self.resistance_discharge_ohm, float)
        r_chg = r_dis if self.resistance_charge_ohm is None else np.asarray(self.resistance_charge_ohm, float)
        x = np.asarray(soc, float)
        return (np.interp(x, s, np.asarray(self.open_circuit_voltage_V, float)), np.interp(x, s, r_dis),
                np.interp(x, s, r_chg))

    def probes(self, soc_min: float, soc_max: float) -> np.ndarray:
        """SoC points of ``[soc_min, soc_max]`` at which a limit over the window is checked: the window's ends, the
        table's points inside it and :data:`SOC_PROBES` points per table interval (the voltage and resistances are
        linear there, so a ratio such as ``Voc / (2 R)`` is monotone between two table points)."""
        s = np.asarray(self.soc, float)
        inner = s[(s > soc_min) & (s < soc_max)]
        edges = np.concatenate([[soc_min], inner, [soc_max]])
        fill = [np.linspace(a, b, SOC_PROBES + 1) for a, b in zip(edges[:-1], edges[1:])]
        return np.unique(np.concatenate(fill))


#: the sub-tables of ``[battery]`` that hold tables, and their records
BATTERY_TABLES = {"table": BatteryTable}
