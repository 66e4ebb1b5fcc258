"""The package's imports run one way: the layers contract (``lint-imports``, pyproject.toml), no
module importing from the package root's facade, and facades that hand on every name they list."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import admpcc

PACKAGE = Path(admpcc.__file__).parent
REPO = PACKAGE.parents[1]


def _modules():
    return [m.name for m in pkgutil.walk_packages([str(PACKAGE)], "admpcc.")]


def test_no_module_imports_from_the_root_facade():
    submodules = {m.split(".")[1] for m in _modules()} | {"_sim"}
    bad = []
    for path in PACKAGE.rglob("*.py"):
        if path == PACKAGE / "__init__.py":
            continue
        depth = len(path.relative_to(PACKAGE).parts) - (1 if path.name == "__init__.py" else 0)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == depth and not node.module:
                bad += [f"{path.relative_to(PACKAGE)}: {a.name}" for a in node.names if a.name not in submodules]
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module == "admpcc":
                bad.append(f"{path.relative_to(PACKAGE)}: from admpcc import ...")
            if isinstance(node, ast.Import) and any(a.name == "admpcc" for a in node.names):
                bad.append(f"{path.relative_to(PACKAGE)}: import admpcc")
    assert not bad, bad


@pytest.mark.parametrize("name", ["admpcc"] + [m for m in _modules() if importlib.util.find_spec(m).submodule_search_locations])
def test_every_listed_name_is_handed_on(name):
    module = importlib.import_module(name)
    for attr in getattr(module, "__all__", ()):
        assert getattr(module, attr) is not None, f"{name}.{attr}"


def test_star_import_of_the_model():
    namespace: dict = {}
    exec("from admpcc.model import *", namespace)
    assert {"peak_slip", "slip_angles", "ReferencePath"} <= set(namespace)


def test_the_package_root_loads_no_solver():
    code = "import sys, admpcc, admpcc.scenarios; print('casadi' in sys.modules or 'xgboost' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_the_layers_contract_holds():
    lint = shutil.which("lint-imports")  # import-linter, of the test extra
    assert lint, "lint-imports not found: pip install -e '.[test]'"
    out = subprocess.run([lint], cwd=REPO, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout[-3000:]
