"""A dp_hev parameter set from a MATLAB map file (``.mat``, the QSS/ADVISOR convention DPM users keep their maps in).

The file holds any of three groups of variables, named as ADVISOR names them (``fc_`` the engine, ``mc_`` the
traction motor, ``ess_`` the battery), in SI units except the fuel rate (g/s, as ADVISOR):

=================  ==========================  =====================================================================
variable           shape, unit                 becomes
=================  ==========================  =====================================================================
``fc_map_spd``     (n,) rad/s                  ``[primary_source.engine_map] speed_rad_per_s`` (``model = "map"``)
``fc_map_trq``     (m,) N m                    ``torque_N_m``
``fc_fuel_map``    (n, m) g/s                  ``fuel_rate_kg_per_s`` (/ 1000); rows per speed
``fc_max_trq``     (n,) N m                    ``torque_max_N_m``
``mc_map_spd``     (n,) rad/s                  ``[motor.map] speed_rad_per_s`` (``model = "map"``)
``mc_map_trq``     (m,) N m                    ``torque_N_m``, generating torques negative
``mc_eff_map``     (n, m) 1                    ``efficiency`` (or ``mc_loss_map``, (n, m) W: ``loss_W``)
``mc_max_trq``     (n,) N m                    ``torque_max_N_m``
``mc_max_gen_trq`` (n,) N m, optional          ``torque_min_N_m`` (given as magnitudes or as negative torques)
``ess_soc``        (k,) 1                      ``[battery.table] soc`` (``model = "table"``)
``ess_voc``        (k,) V, the pack's          ``open_circuit_voltage_V``
``ess_r_dis``      (k,) ohm, the pack's        ``resistance_discharge_ohm``
``ess_r_chg``      (k,) ohm, optional          ``resistance_charge_ohm``
=================  ==========================  =====================================================================

A group is taken whole or not at all (a group with some of its required variables is an error naming the missing
ones); at least one group must be there. The written file extends a base set (everything else, e.g. the chassis,
stays the base's and the file says so) and holds the maps inline, so it stands alone. The engine needs a generator
efficiency (an **assumption**, a command option, as for a FASTSim import). ADVISOR's per-module battery values and
its tables over temperature are not converted: give the pack's values over SoC alone (a 2-D table is refused).
Every value is then checked by the parameter loader as any hand-written set is (a bad map is one line naming the key).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["MAT_GROUPS", "mat_parameter_text"]

#: The variables of each group: (name, required, ndim).
MAT_GROUPS = {
    "engine": (("fc_map_spd", True, 1), ("fc_map_trq", True, 1), ("fc_fuel_map", True, 2), ("fc_max_trq", True, 1)),
    "motor": (("mc_map_spd", True, 1), ("mc_map_trq", True, 1), ("mc_eff_map", False, 2), ("mc_loss_map", False, 2),
              ("mc_max_trq", True, 1), ("mc_max_gen_trq", False, 1)),
    "battery": (("ess_soc", True, 1), ("ess_voc", True, 1), ("ess_r_dis", True, 1), ("ess_r_chg", False, 1)),
}


def _load(path: Path) -> dict:
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError
    if not path.is_file():
        raise InputError(f"{path}: MATLAB map file not found")
    try:
        data = loadmat(str(path), squeeze_me=True)
    except (MatReadError, ValueError, NotImplementedError, OSError, TypeError) as exc:
        # NotImplementedError: a v7.3 (HDF5) file, which scipy does not read
        why = "a MATLAB v7.3 file: save it with -v7" if isinstance(exc, NotImplementedError) else str(exc).split("\n")[0]
        raise InputError(f"{path}: not a readable MATLAB .mat file ({why})") from None
    return {k: v for k, v in data.items() if not k.startswith("__")}


def _array(data: dict, name: str, ndim: int, path: Path) -> np.ndarray:
    try:
        a = np.asarray(data[name], dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{path}: {name}: allowed numbers") from None
    a = np.atleast_1d(a)
    if a.ndim != ndim:
        shape = "x".join(map(str, a.shape))
        extra = "; a table over temperature and SoC: give one temperature's row" if name.startswith("ess_") else ""
        raise InputError(f"{path}: {name} has shape {shape}: allowed a {ndim}-D array{extra}")
    return a


def _groups(data: dict, path: Path) -> dict:
    """``{group: {variable: array}}`` of the groups the file has (each whole)."""
    out = {}
    for group, variables in MAT_GROUPS.items():
        present = [v for v, _, _ in variables if v in data]
        if not present:
            continue
        missing = [v for v, required, _ in variables if required and v not in data]
        if group == "motor" and "mc_eff_map" not in data and "mc_loss_map" not in data:
            missing.append("mc_eff_map or mc_loss_map")
        if missing:
            raise InputError(f"{path}: the {group} variables {', '.join(present)} without {', '.join(missing)}; "
                             f"allowed the whole group or none of it (docs/vehicle.md)")
        out[group] = {v: _array(data, v, nd, path) for v, _, nd in variables if v in data}
    if not out:
        names = ", ".join(sorted(data)) or "none"
        raise InputError(f"{path}: no engine (fc_), motor (mc_) or battery (ess_) map variables (it has: {names}); "
                         f"allowed ADVISOR's names (docs/vehicle.md)")
    return out


def _toml_list(a: np.ndarray, indent: str = "") -> str:
    if a.ndim == 1:
        return "[" + ", ".join(repr(float(x)) for x in a) + "]"
    rows = [indent + "    " + _toml_list(r) for r in a]
    return "[\n" + ",\n".join(rows) + ",\n" + indent + "]"


def mat_parameter_text(path: str | Path, *, base: str = "series-hev", generator_efficiency: float = 0.93,
                       name: str | None = None) -> str:
    """The text of a parameter file that extends ``base`` with the maps of the ``.mat`` file at ``path``.

    Parameters
    ----------
    path : str or Path
        A MATLAB ``.mat`` file (v4-v7) with the variables of :data:`MAT_GROUPS` (module docstring).
    base : str
        The shipped parameter set the file extends (everything the maps do not give).
    generator_efficiency : float
        The generator's shaft-to-electrical efficiency, in (0, 1], for an engine map (an assumption the file records).
    name : str, optional
        The set's name (default: the file's stem).

    Raises
    ------
    InputError
        One line naming the file, the variable and what is allowed.
    """
    path = Path(path)
    if not (0.0 < generator_efficiency <= 1.0):
        raise InputError(f"--generator-efficiency {generator_efficiency!r}: allowed in (0, 1]")
    groups = _groups(_load(path), path)
    taken = ", ".join(groups)
    lines = [f"# dp_hev parameter set imported from the MATLAB map file {path.name} by `dp-hev vehicle import mat`:",
             f"# its {taken} map{'s' if len(groups) > 1 else ''} (ADVISOR's variable names, docs/vehicle.md); everything "
             f"else is {base}'s.",
             f'extends = "{base}"',
             f'name = "{name or path.stem}"',
             f'description = "{path.name}: {taken} from the map file, the rest {base}"', ""]
    if "engine" in groups:
        g = groups["engine"]
        lines += ["[primary_source]", 'model = "map"', "", "[primary_source.engine_map]",
                  f"speed_rad_per_s = {_toml_list(g['fc_map_spd'])}",
                  f"torque_N_m = {_toml_list(g['fc_map_trq'])}",
                  f"torque_max_N_m = {_toml_list(g['fc_max_trq'])}",
                  f"fuel_rate_kg_per_s = {_toml_list(g['fc_fuel_map'] / 1e3)}      # fc_fuel_map, g/s / 1000",
                  f"generator_efficiency = {generator_efficiency!r}      # ASSUMPTION (--generator-efficiency): "
                  "shaft -> electrical, constant", ""]
    if "motor" in groups:
        g = groups["motor"]
        lines += ["[motor]", 'model = "map"', "", "[motor.map]",
                  f"speed_rad_per_s = {_toml_list(g['mc_map_spd'])}",
                  f"torque_N_m = {_toml_list(g['mc_map_trq'])}",
                  f"torque_max_N_m = {_toml_list(g['mc_max_trq'])}"]
        if "mc_max_gen_trq" in g:
            gen = g["mc_max_gen_trq"]
            lines.append(f"torque_min_N_m = {_toml_list(-np.abs(gen))}"
                         + ("      # mc_max_gen_trq, given as magnitudes" if np.all(gen >= 0) and np.any(gen > 0) else ""))
        lines.append(f"efficiency = {_toml_list(g['mc_eff_map'])}" if "mc_eff_map" in g
                     else f"loss_W = {_toml_list(g['mc_loss_map'])}")
        lines.append("")
    if "battery" in groups:
        g = groups["battery"]
        lines += ["[battery]", 'model = "table"', "", "[battery.table]",
                  f"soc = {_toml_list(g['ess_soc'])}",
                  f"open_circuit_voltage_V = {_toml_list(g['ess_voc'])}",
                  f"resistance_discharge_ohm = {_toml_list(g['ess_r_dis'])}"]
        if "ess_r_chg" in g:
            lines.append(f"resistance_charge_ohm = {_toml_list(g['ess_r_chg'])}")
        lines.append("")
    return "\n".join(lines)
