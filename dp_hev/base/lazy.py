"""Imports deferred until they are needed: what keeps ``import dp_hev`` and ``dp-hev --help`` fast.

``import dp_hev`` must not pay for xarray, Numba, zarr and SciPy (about 1.3 s on a 2-core machine) when
the caller only wants the command line's help or a pytest plugin hook. Two tools:

* :func:`after_import` runs an action once a module has been imported, now if it already is, or right
  after its first import otherwise. The ``.hev`` xarray accessor is registered this way: whoever imports
  dp_hev and then xarray (``xr.open_zarr(...).hev``) still finds it, without dp_hev importing xarray.
* :func:`lazy_module` puts a module into ``sys.modules`` under an extra name without executing it; its
  code runs on the first attribute access (:class:`importlib.util.LazyLoader`).
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from types import ModuleType
from typing import Callable

__all__ = ["after_import", "lazy_module"]


class _ThenLoader(importlib.abc.Loader):
    """A loader that executes the real loader's module, then the actions waiting for it."""

    def __init__(self, loader, actions: list[Callable[[], None]]):
        self._loader = loader
        self._actions = actions

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module):
        self._loader.exec_module(module)
        for action in self._actions:
            action()


class _AfterImportFinder(importlib.abc.MetaPathFinder):
    """Finds nothing itself: for a watched top-level module it asks the other finders and wraps their loader."""

    def __init__(self):
        self.actions: dict[str, list[Callable[[], None]]] = {}

    def find_spec(self, fullname, path=None, target=None):
        actions = self.actions.pop(fullname, None)
        if actions is None:
            return None
        if not self.actions:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)   # the finders after this one (it has just been taken out)
        if spec is None or spec.loader is None:
            return spec
        spec.loader = _ThenLoader(spec.loader, actions)
        return spec


_FINDER = _AfterImportFinder()


def after_import(module_name: str, action: Callable[[], None]) -> None:
    """Run ``action()`` once ``module_name`` (a top-level module) is imported: now if it is already.

    Parameters
    ----------
    module_name : str
        A top-level module name, e.g. ``"xarray"``.
    action : callable
        Called without arguments, after the module's code has run.
    """
    if "." in module_name:
        raise ValueError(f"after_import watches top-level modules only, not {module_name!r}")
    if module_name in sys.modules:
        action()
        return
    _FINDER.actions.setdefault(module_name, []).append(action)
    if _FINDER not in sys.meta_path:
        sys.meta_path.insert(0, _FINDER)


def lazy_module(name: str, alias: str | None = None) -> ModuleType:
    """The module ``name``, registered (also as ``alias``) but executed only on first attribute access.

    Parameters
    ----------
    name : str
        Absolute module name; its parent packages are imported now.
    alias : str, optional
        A second ``sys.modules`` name for the same module object (an old import path kept working).
    """
    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.find_spec(name)
        if spec is None:
            raise ModuleNotFoundError(name)
        spec.loader = importlib.util.LazyLoader(spec.loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        parent, _, child = name.rpartition(".")
        if parent:
            setattr(sys.modules[parent], child, module)
    if alias is not None:
        sys.modules.setdefault(alias, module)
    return module
