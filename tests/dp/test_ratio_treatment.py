"""Every combination of transmission, ratio mode, rate-limit method and domain is decided in one function."""

import dataclasses
import re

import pytest

from dp_hev.dp.grid import load_grid
from dp_hev.dp.ratio_treatment import RatioTreatment, ratio_treatment
from dp_hev.errors import InputError

DEFAULT = load_grid("default")          # banded, rate_limit_method = "repair"
PLAIN = load_grid("coarse")             # plain, "lattice"


@pytest.mark.parametrize("transmission, mode, grid, domain, expected", [
    ("ft", None, None, "route", RatioTreatment("ft", "fixed")),
    ("ft", "fixed", DEFAULT, "route", RatioTreatment("ft", "fixed")),
    ("cvt", None, DEFAULT, "route", RatioTreatment("cvt", "state", "repair")),
    ("cvt", None, PLAIN, "route", RatioTreatment("cvt", "state", "lattice")),
    ("cvt", "state", None, "route", RatioTreatment("cvt", "state", "lattice")),
    ("cvt", "free", DEFAULT, "route", RatioTreatment("cvt", "free")),
    ("ft", None, None, "cycle", RatioTreatment("ft", "fixed")),
    ("cvt", None, None, "cycle", RatioTreatment("cvt", "free")),
    ("cvt", "free", None, "cycle", RatioTreatment("cvt", "free")),
])
def test_allowed_combinations(transmission, mode, grid, domain, expected):
    t = ratio_treatment(transmission, mode, grid, domain)
    assert t == expected
    assert t.repaired == (expected.rate_limit == "repair")


@pytest.mark.parametrize("transmission, mode, domain, fragment", [
    ("ft", "free", "route", "needs a CVT"),
    ("ft", "state", "route", "needs a CVT"),
    ("cvt", "fixed", "route", "'fixed' is the FT"),
    ("cvt", "gears", "route", "allowed fixed, free, state"),
    ("amt", None, "route", "allowed ft, cvt"),
    ("cvt", "state", "cycle", "cycles use 'fixed' (FT) or 'free' (CVT)"),
    ("ft", "free", "cycle", "cycles use"),
])
def test_every_refused_combination_is_one_line(transmission, mode, domain, fragment):
    with pytest.raises(InputError, match=re.escape(fragment)) as err:
        ratio_treatment(transmission, mode, DEFAULT, domain)
    assert "\n" not in str(err.value)


def test_the_grid_decides_how_state_mode_meets_the_rate_limit():
    lattice = dataclasses.replace(DEFAULT, rate_limit_method="lattice")
    assert not ratio_treatment("cvt", "state", lattice).repaired
    assert ratio_treatment("cvt", "state", DEFAULT).repaired
