"""The vehicle parameter set: frozen SI records loaded from a shipped TOML file (docs/model.md §1-2).

Each block of the powertrain is one frozen dataclass whose field names carry their unit;
``__post_init__`` validates each field and raises :class:`~dp_hev.errors.FieldError` naming the field,
the value and the allowed range. :func:`load_parameters` reads a named set (``series-hev``, shipped in
``dp_hev/params/``) or a path. :meth:`ParameterSet.kernel_constants` flattens the set into the scalar
NamedTuple the Numba kernels take.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..errors import FieldError, InputError
from .fuel_maps import FUEL_MODELS, MAP_TABLES, EngineMap, FuelTable, GeneratorMap, OperatingLine, least_fuel_line
from .map_tables import inline_map_files
from .traction_maps import MOTOR_MAP_TABLES, MOTOR_MODELS, TractionMap
from .battery_tables import BATTERY_MODELS, BATTERY_TABLES, BatteryTable
from ..base.records import check_range, read_toml, record_from_table, reject_unknown
from ..base.resources import data_dir, resolve_named_file

__all__ = [
    "Vehicle", "PrimarySource", "Battery", "DCDC", "Inverter", "Motor", "Transmission", "MissionLimits",
    "ParameterSet", "KernelConstants", "load_parameters", "PARAMS_DIR", "DEFAULT_PARAMETERS", "SECTIONS",
    "unpack_motor_map",
]

#: the shipped parameter sets (kept for 0.3 callers; the loader is :mod:`dp_hev.base.resources`)
PARAMS_DIR = data_dir("parameters")
DEFAULT_PARAMETERS = "series-hev"


@dataclass(frozen=True)
class Vehicle:
    """Longitudinal vehicle data (docs/model.md §1, longitudinal dynamics)."""
    mass_kg: float
    rolling_resistance_N: float
    drag_coefficient_N_s2_per_m2: float
    wheel_radius_m: float
    wheelbase_m: float
    gravity_m_per_s2: float = 9.81

    def __post_init__(self):
        check_range("mass_kg", self.mass_kg, 0, lo_open=True)
        check_range("rolling_resistance_N", self.rolling_resistance_N, 0)
        check_range("drag_coefficient_N_s2_per_m2", self.drag_coefficient_N_s2_per_m2, 0)
        check_range("wheel_radius_m", self.wheel_radius_m, 0.1, 1.0)
        check_range("wheelbase_m", self.wheelbase_m, 0.5, 10.0)
        check_range("gravity_m_per_s2", self.gravity_m_per_s2, 0, 20)


@dataclass(frozen=True)
class PrimarySource:
    """Engine + generator with optimal engine management, and the rectifier (docs/model.md §1, §7).

    ``model`` chooses how the fuel rate follows the generator's electrical output power: the paper's straight
    line (``linear``), a table of that line (``table``), or the line derived from an engine map and a generator
    efficiency (``map``); :meth:`operating_line` is what the kernels use in every case.
    """
    idle_fuel_rate_kg_per_s: float
    fuel_heating_value_J_per_kg: float
    conversion_coefficient: float
    rectifier_efficiency: float
    generator_power_max_W: float
    fuel_density_kg_per_L: float
    #: Extension (docs/model.md §6, off in the paper's set): the engine may stop; ``False`` = always running.
    start_stop: bool = field(default=False, metadata={"doc": "EXTENSION (docs/model.md §6, off in the paper's set): "
                                                             "the engine may stop; false = always running"})
    #: Fuel-equivalent cost of one engine start (off -> on), kg; used only with ``start_stop``.
    start_penalty_kg: float = field(default=0.0, metadata={"doc": "fuel-equivalent cost of one engine start "
                                                                  "(off -> on), used only with start_stop"})
    #: How the fuel rate follows the generator's power (docs/model.md §7).
    model: str = field(default="linear", metadata={
        "doc": "the engine-generator model (docs/model.md §7): \"linear\" (the paper's fuel line from "
               "idle_fuel_rate_kg_per_s, fuel_heating_value_J_per_kg and conversion_coefficient), \"table\" "
               "([primary_source.fuel_table]) or \"map\" ([primary_source.engine_map], the least-fuel line "
               "derived from it)"})
    #: ``model = "table"``: the operating line as points.
    fuel_table: FuelTable | None = field(default=None, metadata={
        "doc": "model = \"table\": fuel rate over generator output power, inline or file = \"NAME.csv\"|\"NAME.mat\""})
    #: ``model = "map"``: the engine's fuel map and full-load torque.
    engine_map: EngineMap | None = field(default=None, metadata={
        "doc": "model = \"map\": engine fuel map over speed x torque with its full-load torque, inline or in a file"})
    #: ``model = "map"``: the generator's efficiency map (else ``engine_map.generator_efficiency``).
    generator_map: GeneratorMap | None = field(default=None, metadata={
        "doc": "model = \"map\", optional: generator efficiency over speed x torque (else "
               "engine_map.generator_efficiency)"})

    def __post_init__(self):
        check_range("idle_fuel_rate_kg_per_s", self.idle_fuel_rate_kg_per_s, 0)
        check_range("fuel_heating_value_J_per_kg", self.fuel_heating_value_J_per_kg, 0, lo_open=True)
        check_range("conversion_coefficient", self.conversion_coefficient, 0, 1, lo_open=True)
        check_range("rectifier_efficiency", self.rectifier_efficiency, 0, 1, lo_open=True)
        check_range("generator_power_max_W", self.generator_power_max_W, 0, lo_open=True)
        check_range("fuel_density_kg_per_L", self.fuel_density_kg_per_L, 0, lo_open=True)
        check_range("start_penalty_kg", self.start_penalty_kg, 0, 10.0)
        if self.model not in FUEL_MODELS:
            raise FieldError("model", self.model, " or ".join(f'"{m}"' for m in FUEL_MODELS))
        # the blocks each model reads (the first one it needs), and the model a block belongs to
        owner = {"fuel_table": "table", "engine_map": "map", "generator_map": "map"}
        need = {"table": "fuel_table", "map": "engine_map"}.get(self.model)
        if need is not None and getattr(self, need) is None:
            raise FieldError("model", self.model, f"with a [primary_source.{need}] table")
        for block, model in owner.items():
            if getattr(self, block) is not None and model != self.model:
                raise FieldError(block, "a table", f'only with model = "{model}" (model = "{self.model}")')
        if self.model == "map" and self.engine_map.generator_efficiency is None and self.generator_map is None:
            raise FieldError("engine_map.generator_efficiency", None,
                             "a number in (0, 1], or a [primary_source.generator_map] table")
        if self.model != "linear":
            top = float(self._line()[0][-1])
            if top < self.generator_power_max_W * (1 - 1e-9):
                what = "fuel_table" if self.model == "table" else "engine and generator maps"
                raise FieldError("generator_power_max_W", self.generator_power_max_W,
                                 f"<= {top:.6g} W, the most the {what} give (maps are never extrapolated)")

    def _line(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole operating line of the table or the maps, before the generator's power limit."""
        if self.model == "table":
            return np.asarray(self.fuel_table.electrical_power_W), np.asarray(self.fuel_table.fuel_rate_kg_per_s)
        line = self.derived_line()
        return line.electrical_power_W, line.fuel_rate_kg_per_s

    def derived_line(self) -> OperatingLine:
        """``model = "map"``: the least-fuel operating line of the engine and generator maps (computed once)."""
        if self.model != "map":
            raise ValueError("derived_line() needs model = 'map'")
        cached = self.__dict__.get("_derived")
        if cached is None:
            cached = least_fuel_line(self.engine_map, self.generator_map)
            object.__setattr__(self, "_derived", cached)
        return cached

    def operating_line(self) -> tuple[np.ndarray, np.ndarray]:
        """The fuel rate (kg/s) over generator output power (W) the kernels use, from 0 to the power limit.

        Returns
        -------
        (power_W, fuel_rate_kg_per_s) : (n,), (n,); two points for the linear model.
        """
        if self.model == "linear":
            p = np.array([0.0, self.generator_power_max_W])
            return p, self.idle_fuel_rate_kg_per_s + p / (self.fuel_heating_value_J_per_kg * self.conversion_coefficient)
        p, q = self._line()
        keep = p < self.generator_power_max_W
        top = np.interp(self.generator_power_max_W, p, q)
        return np.append(p[keep], self.generator_power_max_W), np.append(q[keep], top)


@dataclass(frozen=True)
class Battery:
    """Li-ion battery (docs/model.md §1): a constant open-circuit voltage and one internal resistance (the paper's),
    or, with ``model = "table"``, both resistances and the voltage over SoC (``[battery.table]``,
    :class:`~dp_hev.model.battery_tables.BatteryTable`, docs/model.md §9); the constant keys then stay in the
    record (a set that extends ``series-hev`` inherits them) and are not used.
    """
    capacity_C: float
    open_circuit_voltage_V: float
    internal_resistance_ohm: float
    charge_current_max_A: float
    discharge_current_max_A: float
    soc_min: float
    soc_max: float
    #: How the voltage and the resistance follow the charge (docs/model.md §9).
    model: str = field(default="constant", metadata={
        "doc": "the battery model (docs/model.md §9): \"constant\" (open_circuit_voltage_V and "
               "internal_resistance_ohm) or \"table\" (voltage and resistances over SoC, [battery.table])"})
    #: ``model = "table"``: the voltage and resistances over SoC.
    table: BatteryTable | None = field(default=None, metadata={
        "doc": "model = \"table\": open-circuit voltage and discharge/charge resistances over SoC, inline or "
               "file = \"NAME.csv\"|\"NAME.mat\""})

    def __post_init__(self):
        if self.model not in BATTERY_MODELS:
            raise FieldError("model", self.model, " or ".join(f'"{m}"' for m in BATTERY_MODELS))
        if self.model == "table" and self.table is None:
            raise FieldError("model", self.model, "with a [battery.table] table")
        if self.model != "table" and self.table is not None:
            raise FieldError("table", "a table", f'only with model = "table" (model = "{self.model}")')
        check_range("capacity_C", self.capacity_C, 0, lo_open=True)
        check_range("open_circuit_voltage_V", self.open_circuit_voltage_V, 0, lo_open=True)
        check_range("internal_resistance_ohm", self.internal_resistance_ohm, 0, lo_open=True)
        check_range("charge_current_max_A", self.charge_current_max_A, 0, lo_open=True)
        check_range("soc_min", self.soc_min, 0, 1)
        check_range("soc_max", self.soc_max, 0, 1)
        if not self.soc_min < self.soc_max:
            raise FieldError("soc_max", self.soc_max, f"> soc_min = {self.soc_min:g}")
        if self.table is not None:
            s = self.table.soc
            if not s[0] <= self.soc_min < self.soc_max <= s[-1]:
                raise FieldError("soc_min", self.soc_min, f"and soc_max = {self.soc_max:g} inside [battery.table] soc "
                                 f"= [{s[0]:g}, {s[-1]:g}] (a table is never extrapolated)")
        # Beyond Voc/(2 Rb) the terminal power falls again: the quadratic has no physical root.
        voc, r_dis, _ = self.at(self.soc_probes())
        check_range("discharge_current_max_A", self.discharge_current_max_A, 0, float(np.min(voc / (2 * r_dis))),
                    lo_open=True)

    def soc_probes(self) -> np.ndarray:
        """SoC points at which a limit over the window ``[soc_min, soc_max]`` is checked (the window's ends for the
        constant model)."""
        if self.table is None:
            return np.array([self.soc_min, self.soc_max])
        return self.table.probes(self.soc_min, self.soc_max)

    def at(self, soc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Open-circuit voltage V, discharge and charge resistances ohm at ``soc`` (array_like)."""
        if self.table is not None:
            return self.table.at(soc)
        full = np.full(np.shape(soc), 1.0)
        return full * self.open_circuit_voltage_V, full * self.internal_resistance_ohm, full * self.internal_resistance_ohm

    @property
    def power_low_side_max_W(self) -> float:
        """Largest low-side discharge power at the current limit over the SoC window, W."""
        i = self.discharge_current_max_A
        if self.table is None:
            return i * (self.open_circuit_voltage_V - self.internal_resistance_ohm * i)
        voc, r_dis, _ = self.at(self.soc_probes())
        return float(np.max(i * (voc - r_dis * i)))

    def stored_energy_J(self, soc_from: float, soc_to: float) -> float:
        """Open-circuit energy the pack gains from ``soc_from`` to ``soc_to``, J: ``Qmax * integral of Voc dSoC``
        (exact for the piecewise-linear voltage)."""
        if self.table is None:
            return self.open_circuit_voltage_V * self.capacity_C * (soc_to - soc_from)
        a, b = sorted((float(soc_from), float(soc_to)))
        s = np.asarray(self.table.soc, float)
        pts = np.unique(np.concatenate([[a, b], s[(s > a) & (s < b)]]))
        v = self.table.at(pts)[0]
        e = self.capacity_C * float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(pts)))
        return e if soc_to >= soc_from else -e


@dataclass(frozen=True)
class DCDC:
    """Bidirectional DC/DC converter with constant efficiency."""
    efficiency: float

    def __post_init__(self):
        check_range("efficiency", self.efficiency, 0, 1, lo_open=True)


@dataclass(frozen=True)
class Inverter:
    """Inverter between DC link and motor, constant efficiency both ways."""
    efficiency: float

    def __post_init__(self):
        check_range("efficiency", self.efficiency, 0, 1, lo_open=True)


@dataclass(frozen=True)
class Motor:
    """PMS traction motor, steady-state d-q model (docs/model.md §1); ``id = 0`` unless ``field_weakening``
    (docs/model.md §6: ``id <= 0`` allowed, the loss-minimal feasible ``id`` per operating point).

    ``model = "map"`` replaces the d-q equations by a loss or efficiency map with its torque envelope
    (``[motor.map]``, :class:`~dp_hev.model.traction_maps.TractionMap`, docs/model.md §8); the d-q keys stay in
    the record (a set that extends ``series-hev`` inherits them) and are not used by the map model.
    """
    pole_pairs: int
    flux_linkage_Wb: float
    resistance_ohm: float
    inductance_d_H: float
    inductance_q_H: float
    current_max_A: float
    dc_link_voltage_V: float
    dissipation_torque_coefficients: tuple[float, ...]
    #: Extension (docs/model.md §6, off in the paper's set): allow a negative d-axis current.
    field_weakening: bool = field(default=False, metadata={"doc": "EXTENSION (docs/model.md §6, off in the paper's "
                                                                  "set): allow a negative d-axis current (id <= 0)"})
    #: How the motor's electrical power follows its speed and torque (docs/model.md §8).
    model: str = field(default="dq", metadata={
        "doc": "the traction-motor model (docs/model.md §8): \"dq\" (the PMS d-q equations from the keys above) "
               "or \"map\" (the loss or efficiency map [motor.map] with its torque envelope)"})
    #: ``model = "map"``: the loss or efficiency map and its envelope.
    map: TractionMap | None = field(default=None, metadata={
        "doc": "model = \"map\": loss or efficiency over speed x torque with the torque envelope, inline or "
               "file = \"NAME.csv\"|\"NAME.mat\""})

    def __post_init__(self):
        if self.model not in MOTOR_MODELS:
            raise FieldError("model", self.model, " or ".join(f'"{m}"' for m in MOTOR_MODELS))
        if self.model == "map" and self.map is None:
            raise FieldError("model", self.model, "with a [motor.map] table")
        if self.model != "map" and self.map is not None:
            raise FieldError("map", "a table", f'only with model = "map" (model = "{self.model}")')
        if self.model == "map" and self.field_weakening:
            raise FieldError("field_weakening", True, 'false with model = "map" (a map holds what the motor does)')
        check_range("pole_pairs", self.pole_pairs, 1, 20)
        check_range("flux_linkage_Wb", self.flux_linkage_Wb, 0, 2, lo_open=True)
        check_range("resistance_ohm", self.resistance_ohm, 0, 10, lo_open=True)
        check_range("inductance_d_H", self.inductance_d_H, 0, 1, lo_open=True)
        check_range("inductance_q_H", self.inductance_q_H, 0, 1, lo_open=True)
        check_range("current_max_A", self.current_max_A, 0, lo_open=True)
        check_range("dc_link_voltage_V", self.dc_link_voltage_V, 0, lo_open=True)
        c = self.dissipation_torque_coefficients
        if len(c) != 3:
            raise FieldError("dissipation_torque_coefficients", list(c), "a list [c2, c1, c0] of 3 numbers")
        for x in c:
            check_range("dissipation_torque_coefficients", x)
        if self.field_weakening and self.inductance_d_H != self.inductance_q_H:
            # with Ld != Lq the torque gains a reluctance term and iq no longer sets the torque alone
            raise FieldError("inductance_d_H", self.inductance_d_H,
                             f"= inductance_q_H = {self.inductance_q_H:g} with field_weakening (a surface PMSM; "
                             "the reluctance torque of Ld != Lq is not modelled)")

    @property
    def top_speed_rad_per_s(self) -> float:
        """The highest speed at which the motor can run: the map's last speed, or :attr:`speed_max_rad_per_s`."""
        if self.model == "map":
            return float(self.map.speed_rad_per_s[-1])
        return self.speed_max_rad_per_s

    @property
    def torque_constant_N_m_per_A(self) -> float:
        """``1.5 * pm * lambda_m``: electromagnetic torque per ampere of ``iqm``."""
        return 1.5 * self.pole_pairs * self.flux_linkage_Wb

    @property
    def speed_max_rad_per_s(self) -> float:
        """Highest speed with any current: the no-load speed with ``id = 0``; with field weakening the
        speed where the whole current in ``-id`` only just meets the voltage limit at zero torque,
        ``pm wm (lambda - Ld imax) = Vdc/sqrt(3)`` (unbounded by the voltage if ``Ld imax >= lambda``)."""
        if not self.field_weakening:
            return self.speed_no_load_max_rad_per_s
        residual = self.flux_linkage_Wb - self.inductance_d_H * self.current_max_A
        if residual <= 0:
            return float("inf")
        return self.dc_link_voltage_V / 3 ** 0.5 / (self.pole_pairs * residual)

    @property
    def speed_no_load_max_rad_per_s(self) -> float:
        """Speed where the back-EMF alone reaches ``Vdc/sqrt(3)`` (voltage-limited top speed)."""
        return self.dc_link_voltage_V / 3 ** 0.5 / (self.pole_pairs * self.flux_linkage_Wb)


@dataclass(frozen=True)
class Transmission:
    """Fixed transmission (FT) and CVT data (docs/model.md §1, transmission)."""
    ft_efficiency: float
    cvt_efficiency: float
    ft_ratio: float
    cvt_ratio_min: float
    cvt_ratio_max: float
    cvt_ratio_rate_max_per_s: float

    def __post_init__(self):
        check_range("ft_efficiency", self.ft_efficiency, 0, 1, lo_open=True)
        check_range("cvt_efficiency", self.cvt_efficiency, 0, 1, lo_open=True)
        check_range("ft_ratio", self.ft_ratio, 0.5, 30)
        check_range("cvt_ratio_min", self.cvt_ratio_min, 0.5, 30)
        check_range("cvt_ratio_max", self.cvt_ratio_max, 0.5, 30)
        if not self.cvt_ratio_min < self.cvt_ratio_max:
            raise FieldError("cvt_ratio_max", self.cvt_ratio_max, f"> cvt_ratio_min = {self.cvt_ratio_min:g}")
        check_range("cvt_ratio_rate_max_per_s", self.cvt_ratio_rate_max_per_s, 0, lo_open=True)


@dataclass(frozen=True)
class MissionLimits:
    """Driving limits shared by every mission (docs/model.md §2)."""
    speed_min_m_per_s: float
    accel_long_max_m_per_s2: float
    accel_lat_max_m_per_s2: float
    soc_initial: float
    curvature_max_per_m: float = 0.1
    jerk_max_m_per_s3: float = 1.0

    def __post_init__(self):
        check_range("speed_min_m_per_s", self.speed_min_m_per_s, 0, 10, lo_open=True)
        check_range("accel_long_max_m_per_s2", self.accel_long_max_m_per_s2, 0, 20, lo_open=True)
        check_range("accel_lat_max_m_per_s2", self.accel_lat_max_m_per_s2, 0, 20, lo_open=True)
        check_range("soc_initial", self.soc_initial, 0, 1)
        check_range("curvature_max_per_m", self.curvature_max_per_m, 0, 1, lo_open=True)
        check_range("jerk_max_m_per_s3", self.jerk_max_m_per_s3, 0, lo_open=True)


class KernelConstants(NamedTuple):
    """Flat bundle passed to the Numba kernels (all SI; scalars, and one array ``tables`` holding the operating line
    and the motor map).

    ``idle_fuel_kg_per_s`` is the line's fuel at zero power and ``fuel_J_per_kg_eff`` its mean slope's inverse
    (for the linear model both exact; for a table or a map the chord from 0 to ``pg_max_W``, which the
    controllers use as their fuel-equivalence scale; the DP uses the table itself).
    """
    mass_kg: float
    rolling_N: float
    drag_N_s2_per_m2: float
    wheel_radius_m: float
    gravity_m_per_s2: float
    idle_fuel_kg_per_s: float
    fuel_J_per_kg_eff: float      # QHV * alpha_f: generator energy per kg of fuel
    eta_r: float
    pg_max_W: float
    capacity_C: float
    voc_V: float
    rb_ohm: float
    ib_min_A: float               # -charge_current_max
    ib_max_A: float
    eta_dc: float
    eta_i: float
    pole_pairs: float
    flux_Wb: float
    rm_ohm: float
    lq_H: float
    ld_H: float
    field_weakening: float        # 1.0: id <= 0 allowed (docs/model.md §6); 0.0: id = 0
    imax_A: float
    v_phase_max_V: float          # Vdc / sqrt(3)
    tdm_c2: float
    tdm_c1: float
    tdm_c0: float
    eta_t: float
    accel_long_max: float
    accel_lat_max: float
    ratio_rate_max_per_s: float
    start_stop: float             # 1.0: the engine may stop (docs/model.md §6); 0.0: always running
    start_penalty_kg: float       # fuel-equivalent cost of one engine start
    fuel_model: float             # 0.0: the linear fuel line (idle + Pg / F); 1.0: the table in ``tables`` (docs/model.md §7)
    motor_model: float            # 0.0: the d-q PMS model; 1.0: the map in ``tables`` (docs/model.md §8)
    # The tables, packed in ONE array (every array in the constants costs each kernel call that passes them a
    # reference-count update; one array keeps the paper's model as fast as before the maps):
    #   the operating line's generator powers (fuel_n, W, 0 .. pg_max_W) | its fuel rates (fuel_n, kg/s) |
    #   the motor map's speeds (nw, rad/s) | torques (nt, N m) | loss Pe - w T (nw*nt, W, row per speed) |
    #   generating envelope (nw, N m, <= 0) | motoring envelope (nw, N m, >= 0) |
    #   the battery's SoC points (bat_n) | open-circuit voltages (V) | discharge and charge resistances (ohm)
    # With the battery table, voc_V and rb_ohm hold its values at the middle of the SoC window (a nominal
    # voltage for the controllers' equivalence factors; the kernels read the table).
    tables: np.ndarray
    fuel_n: int
    mmap_off: int                 # = 2 fuel_n, where the motor map starts
    mmap_nw: int
    mmap_nt: int
    mmap_convex: float            # 1.0: every row's loss convex in T up to zero (the braking minimum by bisection)
    mmap_w_step: float            # > 0: the map's speeds evenly spaced by this (cells computed, not searched)
    mmap_t_step: float            # > 0: likewise its torques
    mmap_j0: int                  # the torque cell that holds zero
    battery_model: float = 0.0    # 0.0: constant voc_V, rb_ohm; 1.0: the table in ``tables`` (docs/model.md §9)
    bat_off: int = 0              # where the battery table starts in ``tables``: soc | voc | r_discharge | r_charge
    bat_n: int = 0                # its SoC points
    pbl_max_W: float = 0.0        # the most low-side power the battery gives at ib_max_A over its SoC window
    soc_ref: float = 0.5          # the SoC window's middle (where voc_V and rb_ohm are taken with a battery table)

    @property
    def fuel_pg_W(self) -> np.ndarray:
        """(fuel_n,) the operating line's generator powers, W (a view of ``tables``)."""
        return self.tables[:self.fuel_n]

    @property
    def fuel_q_kg_per_s(self) -> np.ndarray:
        """(fuel_n,) the operating line's fuel rates, kg/s, linear between the points (a view of ``tables``)."""
        return self.tables[self.fuel_n:2 * self.fuel_n]


#: the parameter file's sections, in file order, and the record each becomes
SECTIONS = {
    "vehicle": Vehicle, "primary_source": PrimarySource, "battery": Battery, "dcdc": DCDC,
    "inverter": Inverter, "motor": Motor, "transmission": Transmission, "mission": MissionLimits,
}


@dataclass(frozen=True)
class ParameterSet:
    """A complete, validated vehicle parameter set (docs/model.md §1-2)."""
    name: str
    vehicle: Vehicle
    primary_source: PrimarySource
    battery: Battery
    dcdc: DCDC
    inverter: Inverter
    motor: Motor
    transmission: Transmission
    mission: MissionLimits
    description: str = ""

    def __post_init__(self):
        m = self.mission
        if not self.battery.soc_min <= m.soc_initial <= self.battery.soc_max:
            raise FieldError("mission.soc_initial", m.soc_initial,
                             f"in [battery.soc_min, battery.soc_max] = [{self.battery.soc_min:g}, {self.battery.soc_max:g}]")

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (TOML/JSON-serialisable), the inverse of :func:`parameters_from_dict`."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for sec in SECTIONS:
            d = dataclasses.asdict(getattr(self, sec))
            out[sec] = {k: _plain(v) for k, v in d.items() if v is not None}
        if out["primary_source"].get("model") == "linear":
            # the paper's model: written as before the map-based models existed, so a set's record (and every
            # run identity hashed from it) is unchanged
            del out["primary_source"]["model"]
        if out["motor"].get("model") == "dq":
            del out["motor"]["model"]          # likewise the paper's d-q motor
        if out["battery"].get("model") == "constant":
            del out["battery"]["model"]        # and the paper's constant-voltage battery
        return out

    def replace(self, **dotted: float) -> "ParameterSet":
        """Return a copy with ``section.key`` (or ``section.table.key``, a map's key) values replaced (validated as
        on load)."""
        d = self.to_dict()
        for key, value in dotted.items():
            sec, *path = key.split(".")
            if sec not in SECTIONS or not path or not all(path):
                raise InputError(f"unknown parameter {key!r}; expected 'section.key' with section in {', '.join(SECTIONS)}")
            table = d[sec]
            for part in path[:-1]:
                if not isinstance(table.get(part), dict):
                    raise InputError(f"unknown parameter {key!r}: [{sec}] has no table {part!r} in set {self.name!r}")
                table = table[part]
            table[path[-1]] = value
        return parameters_from_dict(d, where="override")

    def transmission_efficiency(self, transmission: str) -> float:
        """Efficiency of ``"ft"`` or ``"cvt"``."""
        return self.transmission.ft_efficiency if transmission == "ft" else self.transmission.cvt_efficiency

    def kernel_constants(self, transmission: str) -> KernelConstants:
        """The scalar bundle for the Numba kernels, for transmission ``"ft"`` or ``"cvt"``."""
        v, p, b, mo, mi = self.vehicle, self.primary_source, self.battery, self.motor, self.mission
        c2, c1, c0 = mo.dissipation_torque_coefficients
        if b.table is None:
            voc_mid, r_mid = b.open_circuit_voltage_V, b.internal_resistance_ohm
        else:
            voc_mid, r_mid, _ = (float(x) for x in b.at(0.5 * (b.soc_min + b.soc_max)))
        line_p, line_q = (np.ascontiguousarray(a, dtype=np.float64) for a in p.operating_line())
        if p.model == "linear":
            idle, f_eff = p.idle_fuel_rate_kg_per_s, p.fuel_heating_value_J_per_kg * p.conversion_coefficient
        else:
            idle, f_eff = float(line_q[0]), float(line_p[-1] / max(line_q[-1] - line_q[0], 1e-300))
        return KernelConstants(
            mass_kg=v.mass_kg, rolling_N=v.rolling_resistance_N, drag_N_s2_per_m2=v.drag_coefficient_N_s2_per_m2,
            wheel_radius_m=v.wheel_radius_m, gravity_m_per_s2=v.gravity_m_per_s2,
            idle_fuel_kg_per_s=idle, fuel_J_per_kg_eff=f_eff,
            eta_r=p.rectifier_efficiency, pg_max_W=p.generator_power_max_W,
            capacity_C=b.capacity_C, voc_V=float(voc_mid), rb_ohm=float(r_mid),
            ib_min_A=-b.charge_current_max_A, ib_max_A=b.discharge_current_max_A,
            eta_dc=self.dcdc.efficiency, eta_i=self.inverter.efficiency,
            pole_pairs=float(mo.pole_pairs), flux_Wb=mo.flux_linkage_Wb, rm_ohm=mo.resistance_ohm,
            lq_H=mo.inductance_q_H, ld_H=mo.inductance_d_H, field_weakening=float(mo.field_weakening),
            imax_A=mo.current_max_A, v_phase_max_V=mo.dc_link_voltage_V / 3 ** 0.5,
            tdm_c2=c2, tdm_c1=c1, tdm_c0=c0,
            eta_t=self.transmission_efficiency(transmission),
            accel_long_max=mi.accel_long_max_m_per_s2, accel_lat_max=mi.accel_lat_max_m_per_s2,
            ratio_rate_max_per_s=self.transmission.cvt_ratio_rate_max_per_s,
            start_stop=float(p.start_stop), start_penalty_kg=p.start_penalty_kg,
            fuel_model=0.0 if p.model == "linear" else 1.0, fuel_n=int(line_p.size), mmap_off=2 * int(line_p.size),
            pbl_max_W=b.power_low_side_max_W, soc_ref=0.5 * (b.soc_min + b.soc_max),
            **_battery_constants(b, _motor_map_constants(mo, line_p, line_q)),
        )


def _battery_constants(b: "Battery", motor: dict[str, Any]) -> dict[str, Any]:
    """The battery fields of :class:`KernelConstants`, its table appended to the packed ``tables``."""
    if b.table is None:
        return dict(motor, battery_model=0.0, bat_off=int(motor["tables"].size), bat_n=0)
    t = b.table
    soc = np.asarray(t.soc, float)
    voc, r_dis, r_chg = t.at(soc)
    return dict(motor, battery_model=1.0, bat_off=int(motor["tables"].size), bat_n=int(soc.size),
                tables=_pack(motor["tables"], soc, voc, r_dis, r_chg))


def _motor_map_constants(mo: "Motor", line_p: np.ndarray, line_q: np.ndarray) -> dict[str, Any]:
    """The motor-map fields of :class:`KernelConstants` and the packed ``tables`` (the operating line, then the map;
    a placeholder 2 x 2 map for the d-q model, same types)."""
    if mo.model != "map":
        w, t = np.array([0.0, 1.0]), np.array([-1.0, 1.0])
        return dict(motor_model=0.0, tables=_pack(line_p, line_q, w, t, np.zeros((2, 2)), np.zeros(2), np.zeros(2)),
                    mmap_nw=2, mmap_nt=2, mmap_convex=0.0, mmap_w_step=1.0, mmap_t_step=2.0, mmap_j0=0)
    tmin, tmax = mo.map.envelope()
    w, t = np.asarray(mo.map.speed_rad_per_s, float), mo.map.torques()
    j0 = min(int(np.searchsorted(t, 0.0, side="right")) - 1, t.size - 2)
    return dict(motor_model=1.0, tables=_pack(line_p, line_q, w, t, mo.map.loss_grid(), tmin, tmax),
                mmap_nw=int(w.size), mmap_nt=int(t.size), mmap_convex=float(mo.map.braking_loss_convex()),
                mmap_w_step=_even_step(w), mmap_t_step=_even_step(t), mmap_j0=j0)


def _pack(*arrays) -> np.ndarray:
    return np.ascontiguousarray(np.concatenate([np.asarray(a, float).ravel() for a in arrays]), dtype=np.float64)


def unpack_motor_map(c: KernelConstants) -> tuple[np.ndarray, ...]:
    """Views of the packed motor map of ``c``: (speeds (nw,), torques (nt,), loss (nw, nt), t_min (nw,), t_max (nw,))."""
    nw, nt = c.mmap_nw, c.mmap_nt
    d = c.tables[c.mmap_off:]
    return (d[:nw], d[nw:nw + nt], d[nw + nt:nw + nt + nw * nt].reshape(nw, nt),
            d[nw + nt + nw * nt:2 * nw + nt + nw * nt], d[2 * nw + nt + nw * nt:2 * nw + nt + nw * nt + nw])


def _even_step(axis: np.ndarray) -> float:
    """The spacing of an evenly spaced axis (to 1e-9 of it), else 0."""
    d = np.diff(axis)
    return float(d[0]) if np.all(np.abs(d - d[0]) <= 1e-9 * abs(d[0])) else 0.0


def _plain(v: Any) -> Any:
    """Tuples (also nested, also inside a block's dict) as lists: the TOML/JSON form."""
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items() if x is not None}
    return v


def parameters_from_dict(d: dict[str, Any], where: str) -> ParameterSet:
    """Build a :class:`ParameterSet` from a nested dict (a parsed TOML file)."""
    reject_unknown(d, ["name", "description", *SECTIONS], where)
    blocks = {}
    for sec, cls in SECTIONS.items():
        if sec not in d:
            raise InputError(f"{where}: missing section [{sec}]")
        blocks[sec] = record_from_table(cls, d[sec], f"{where}: [{sec}]")
    name = d.get("name", "unnamed")
    if not isinstance(name, str):
        raise InputError(f"{where}: name = {name!r}: allowed a string")
    try:
        return ParameterSet(name=name, description=str(d.get("description", "")), **blocks)
    except FieldError as err:
        raise err.located(where) from None


def resolve_parameters_path(name_or_path: str | Path) -> Path:
    """Path of a named shipped parameter set, or the given path (:func:`dp_hev.base.resources.resolve_named_file`)."""
    return resolve_named_file(name_or_path, "parameters")


def load_parameters(name_or_path: str | Path = DEFAULT_PARAMETERS) -> ParameterSet:
    """Load and validate a parameter set by shipped name or by path.

    Raises
    ------
    InputError
        With a one-line message naming the file, the key, the value and what is allowed.
    """
    path = resolve_parameters_path(name_or_path)
    return parameters_from_dict(_merged_table(path), where=str(path))


def _merged_table(path: Path, chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The parameter file at ``path`` as one table: with ``extends = "NAME"`` (a shipped set) or ``"FILE.toml"``
    (relative to this file), the extended set's tables with this file's keys replacing theirs, recursively.

    Only what changes needs writing, also inside a map's sub-table (``[motor.map] torque_max_N_m = [...]`` keeps the
    extended map's other keys); a sub-table given by a file (``file = ...``) is a whole map and replaces the extended
    set's. The merged set is the parameter set (what every store records).
    """
    table = read_toml(path, "parameter")
    # sub-tables given by a file are whole maps: they replace the extended set's, never merge key by key
    whole = {(sec, name) for sec in ("primary_source", "motor", "battery") if isinstance(table.get(sec), dict)
             for name, sub in table[sec].items() if isinstance(sub, dict) and "file" in sub}
    if isinstance(table.get("primary_source"), dict):
        # maps in files beside this one: read now, relative to this file (the merged set holds the arrays)
        table["primary_source"] = inline_map_files(table["primary_source"], path.parent, str(path), "primary_source",
                                                   MAP_TABLES)
    if isinstance(table.get("motor"), dict):
        table["motor"] = inline_map_files(table["motor"], path.parent, str(path), "motor", MOTOR_MAP_TABLES)
    if isinstance(table.get("battery"), dict):
        table["battery"] = inline_map_files(table["battery"], path.parent, str(path), "battery", BATTERY_TABLES)
    base = table.pop("extends", None)
    if base is None:
        return table
    if not isinstance(base, str) or not base:
        raise InputError(f"{path}: extends = {base!r}: allowed a parameter set name or a path to a .toml file")
    try:
        # a shipped name, or a path relative to this file (``path.parent / base`` keeps an absolute one)
        named = not base.endswith(".toml") and "/" not in base
        base_path = resolve_parameters_path(base if named else path.parent / base)
    except InputError as err:
        raise InputError(f"{path}: extends = {base!r}: {err}") from None
    here = path.resolve()
    if base_path.resolve() in chain + (here,):
        names = " -> ".join(p.name for p in chain + (here, base_path.resolve()))
        raise InputError(f"{path}: extends = {base!r} makes a cycle ({names}); allowed a chain that ends in a "
                         f"complete set")
    merged = _merged_table(base_path, chain + (here,))
    for key, value in table.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            section = {**merged[key]}
            for name, sub in value.items():
                # a sub-table ([motor.map], [primary_source.engine_map]) merges key by key too, unless a file gave it
                if isinstance(sub, dict) and isinstance(section.get(name), dict) and (key, name) not in whole:
                    section[name] = {**section[name], **sub}
                else:
                    section[name] = sub
            merged[key] = section
        else:
            merged[key] = value
    if "name" not in table:
        merged["name"] = path.stem
    if "description" not in table:
        merged["description"] = f"{merged['name']}: {base} with {path.name}'s changes"
    return merged
