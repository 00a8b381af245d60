"""How the transmission's ratio is treated in a solve: one setting, every combination checked in one place.

The treatment follows from three inputs: the scenario's ``transmission`` (``"ft"``, one ratio; ``"cvt"``), the
solve's ``ratio_mode`` (:class:`dp_hev.dp.settings.SolverSettings`; None: the transmission's default) and, in
``state`` mode, the grid's ``rate_limit_method``:

=========  ==========  ====================  ====================================================================
trans.     ratio_mode  rate limit            what is solved
=========  ==========  ====================  ====================================================================
``ft``     ``fixed``   -                     the one ratio (the default)
``cvt``    ``free``    -                     the best ratio per stage, no rate limit (a lower bound)
``cvt``    ``state``   ``lattice``           the ratio as a DP state, the rate limit between stages
``cvt``    ``state``   ``repair``            the ``free`` relaxation, repaired onto the rate limit (the ratio, then
                                             speeds and ratio together; banded grids; the default grid); the
                                             lattice state where no repair exists
=========  ==========  ====================  ====================================================================

A drive cycle (the speed prescribed, ``dp-hev solve --cycle``) is solved ``fixed`` (FT) or ``free`` (CVT).
:func:`ratio_treatment` is the one function that checks a combination; its errors are one line each.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError

__all__ = ["RATIO_MODES", "RATE_LIMIT_METHODS", "TRANSMISSIONS", "RatioTreatment", "ratio_treatment",
           "default_ratio_mode"]

TRANSMISSIONS = ("ft", "cvt")
RATIO_MODES = ("fixed", "free", "state")
#: ``state`` mode's ways of meeting the ratio-rate limit (:attr:`dp_hev.dp.grid.Grid.rate_limit_method`).
RATE_LIMIT_METHODS = ("lattice", "repair")


@dataclass(frozen=True)
class RatioTreatment:
    """A checked ratio treatment (module docstring).

    Attributes
    ----------
    transmission : {"ft", "cvt"}
    mode : {"fixed", "free", "state"}
    rate_limit : {"lattice", "repair"} or None
        How ``state`` mode meets the rate limit; None in the other modes.
    """
    transmission: str
    mode: str
    rate_limit: str | None = None

    @property
    def repaired(self) -> bool:
        """``state`` mode solved as the ``free`` relaxation and repaired onto the rate limit."""
        return self.rate_limit == "repair"


def default_ratio_mode(transmission: str) -> str:
    """``fixed`` for the FT, ``state`` (rate-limited ratio) for the CVT."""
    return "fixed" if transmission == "ft" else "state"


def ratio_treatment(transmission: str, ratio_mode: str | None = None, grid=None,
                    domain: str = "route") -> RatioTreatment:
    """Check a combination of transmission, ratio mode (None: the default) and grid; return the treatment.

    Parameters
    ----------
    transmission : {"ft", "cvt"}
    ratio_mode : {"fixed", "free", "state"} or None
    grid : dp_hev.dp.grid.Grid, optional
        Its ``rate_limit_method`` decides how ``state`` mode meets the rate limit (without a grid: ``lattice``).
    domain : {"route", "cycle"}
        A drive cycle allows ``fixed`` (FT) and ``free`` (CVT) only.

    Raises
    ------
    InputError
        One line naming the combination and what is allowed.
    """
    if transmission not in TRANSMISSIONS:
        raise InputError(f"transmission {transmission!r}: allowed {', '.join(TRANSMISSIONS)}")
    if domain == "cycle":
        allowed = "fixed" if transmission == "ft" else "free"
        if ratio_mode not in (None, allowed):
            raise InputError(f"--ratio-mode {ratio_mode} with --cycle: cycles use 'fixed' (FT) or 'free' (CVT)")
        return RatioTreatment(transmission, allowed)
    mode = ratio_mode or default_ratio_mode(transmission)
    if mode not in RATIO_MODES:
        raise InputError(f"ratio mode {mode!r}: allowed {', '.join(RATIO_MODES)}")
    if transmission == "ft" and mode != "fixed":
        raise InputError(f"ratio mode {mode!r} needs a CVT; the FT has one ratio: use --ratio-mode fixed")
    if transmission == "cvt" and mode == "fixed":
        raise InputError("ratio mode 'fixed' is the FT; for the CVT use 'free' or 'state'")
    rate_limit = None
    if mode == "state":
        rate_limit = grid.rate_limit_method if grid is not None else "lattice"
        if rate_limit not in RATE_LIMIT_METHODS:
            raise InputError(f"rate_limit_method {rate_limit!r}: allowed {', '.join(RATE_LIMIT_METHODS)}")
    return RatioTreatment(transmission, mode, rate_limit)
