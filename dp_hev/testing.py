"""Public face of the test helpers: ``from dp_hev.testing import assert_near_baseline``.

The implementation lives in :mod:`dp_hev.validate.baseline`; this module only re-exports it, so the
import path users write in their test suites stays stable.
"""

from .validate.baseline import *  # noqa: F401,F403
from .validate.baseline import __all__  # noqa: F401
