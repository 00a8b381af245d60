"""A text file written atomically: under a temporary name beside it, then renamed into place.

A reader never sees a half-written file and a failed write leaves the old one as it was. For the scenario, route and
suite files and the study's results (the stores' own primitives are in :mod:`dp_hev.base.zarr_io`, which needs
Zarr; this needs nothing).
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

__all__ = ["write_text_atomically"]


def write_text_atomically(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically, replacing an existing file."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
