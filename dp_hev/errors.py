"""Exceptions that reach the user as one-line messages.

Every problem with user input (a parameter, scenario, grid or route file, a CLI argument, an
infeasible mission) is raised as :class:`InputError` (or a subclass) whose ``str`` is the complete
one-line message; the CLI prints it and exits non-zero, without a traceback.
"""

from __future__ import annotations

__all__ = ["InputError", "FieldError", "InfeasibleMissionError", "SolveFailedError", "StoreError"]


class InputError(ValueError):
    """Bad user input; ``str(err)`` is the one-line message shown to the user."""


class FieldError(InputError):
    """A field of a record holds a value outside its allowed range.

    Parameters
    ----------
    field : str
        Field name (``section.key`` once the loader knows the section).
    value : object
        The offending value.
    allowed : str
        Human-readable allowed range, e.g. ``"> 0"`` or ``"in [0, 1]"``.
    """

    def __init__(self, field: str, value: object, allowed: str):
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {value!r}: allowed {allowed}")

    def located(self, where: str) -> "FieldError":
        """Return a copy whose message is prefixed with ``where`` (file and section)."""
        err = FieldError(self.field, self.value, self.allowed)
        err.args = (f"{where}: {self.args[0]}",)
        return err


class InfeasibleMissionError(InputError):
    """No trajectory satisfies the mission's constraints; the message says where and why."""


class SolveFailedError(InputError):
    """The solve could not meet the trip time or the final SoC on this grid (the message says which and
    what to refine); the mission itself may be feasible."""


class StoreError(InputError):
    """A Zarr store is missing, incomplete, already exists, or comes from an incompatible version."""
