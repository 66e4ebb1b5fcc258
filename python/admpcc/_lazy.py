"""Names a package hands on from its modules, imported on first use (PEP 562).

A package's ``__init__`` then imports nothing heavy (CasADi, XGBoost, Dask) and nothing above
it: ``import admpcc.scenarios`` does not load the solvers, and a module deep in the package never
reaches back up through a facade.
"""

from __future__ import annotations

import importlib


def lazy(package_globals: dict, exports: dict[str, str]):
    """``(__getattr__, __dir__)`` for a package whose public ``name`` lives in its module
    ``exports[name]`` (a submodule's name, or a relative module path such as ``"..runs"``)."""
    package = package_globals["__name__"]

    def __getattr__(name: str):
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        path = module if module.startswith(".") else f".{module}"
        value = getattr(importlib.import_module(path, package), name)
        package_globals[name] = value  # found once, then a plain attribute
        return value

    def __dir__():
        return sorted(set(package_globals) | set(exports))

    return __getattr__, __dir__
