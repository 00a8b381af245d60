"""The one loader of shipped named data finds every kind, and names what is shipped when a name is unknown."""

import pytest

from dp_hev.base.resources import KINDS, resolve_named_file, shipped_names
from dp_hev.errors import InputError


@pytest.mark.parametrize("kind, expected", [("parameters", "series-hev"), ("scenarios", "rural-6.8km"),
                                            ("grids", "default"), ("cycles", "wltc3b"), ("suites", "standard")])
def test_every_kind_resolves_its_shipped_names(kind, expected):
    names = shipped_names(kind)
    assert expected in names
    for name in names:
        path = resolve_named_file(name, kind)
        assert path.is_file() and path.suffix == KINDS[kind][3]


def test_unknown_name_lists_the_shipped_ones_and_a_missing_path_is_named():
    with pytest.raises(InputError, match=r"unknown grid 'medium'; shipped: coarse, default"):
        resolve_named_file("medium", "grids")
    with pytest.raises(InputError, match=r"nowhere.toml: parameter set file not found"):
        resolve_named_file("nowhere.toml", "parameters")
    with pytest.raises(ValueError, match="unknown kind"):
        shipped_names("vehicles")
