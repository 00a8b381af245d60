"""The package layout is a checked contract: rooms by role, imports only downwards (pyproject.toml's
``[tool.importlinter]``), nothing but the public face at the top of ``dp_hev/``."""

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import dp_hev

REPO = Path(__file__).resolve().parent.parent
PACKAGE = Path(dp_hev.__file__).resolve().parent
PUBLIC_FACE = {"__init__", "__main__", "_version", "errors", "testing", "gym"}
ROOMS = {"base", "model", "mission", "dp", "analysis", "runs", "continuous", "validate", "closed_loop", "controllers",
         "studies", "cli", "simulate"}


def _lint_imports(config: Path, cwd: Path, pythonpath: Path | None = None) -> subprocess.CompletedProcess:
    env = None
    if pythonpath is not None:
        import os
        env = dict(os.environ, PYTHONPATH=str(pythonpath))
    exe = Path(sys.executable).parent / "lint-imports"
    return subprocess.run([str(exe), "--config", str(config), "--no-cache"], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


def test_import_contract_holds():
    proc = _lint_imports(REPO / "pyproject.toml", REPO)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 broken" in proc.stdout


@pytest.mark.parametrize("module, upward", [
    ("model/powertrain_reference.py", "from ..studies import sweep"),         # a low room reaching the top
    ("dp/grid.py", "    from ..runs.store import open_run  # noqa"),          # a function-level import counts too
])
def test_import_contract_catches_an_upward_import(tmp_path, module, upward):
    """The contract is not vacuous: the same check on a copy with one upward import fails and names it."""
    shutil.copytree(PACKAGE, tmp_path / "dp_hev", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    target = tmp_path / "dp_hev" / module
    text = target.read_text()
    if upward.startswith("    "):   # inside the first function of the module
        lines = text.splitlines()
        i = next(k for k, line in enumerate(lines) if line.startswith("def "))
        while not lines[i].rstrip().endswith(":"):
            i += 1
        lines.insert(i + 1, upward)
        text = "\n".join(lines) + "\n"
    else:
        text += "\n" + upward + "\n"
    target.write_text(text)
    proc = _lint_imports(tmp_path / "pyproject.toml", tmp_path, pythonpath=tmp_path)
    assert proc.returncode != 0, proc.stdout
    assert "BROKEN" in proc.stdout
    room = module.split("/")[0]
    assert f"dp_hev.{room} is not allowed to import" in proc.stdout, proc.stdout


def test_import_contract_catches_a_production_import_of_a_twin(tmp_path):
    """The twins stay test oracles: a production module importing one (here the stepper) breaks the contract."""
    shutil.copytree(PACKAGE, tmp_path / "dp_hev", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    target = tmp_path / "dp_hev" / "closed_loop" / "stepper.py"
    target.write_text(target.read_text() + "\nfrom ..model.powertrain_reference import split_fuel  # noqa\n")
    proc = _lint_imports(tmp_path / "pyproject.toml", tmp_path, pythonpath=tmp_path)
    assert proc.returncode != 0, proc.stdout
    assert "The NumPy twins are test oracles" in proc.stdout and "BROKEN" in proc.stdout, proc.stdout
    assert "dp_hev.closed_loop.stepper -> dp_hev.model.powertrain_reference" in proc.stdout, proc.stdout


def _private_imports(tree: ast.AST) -> list[str]:
    """``from <a dp_hev module> import _name`` statements in a module's syntax tree."""
    return [f"{node.module}.{alias.name}" for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and (node.level > 0 or (node.module or "").startswith("dp_hev"))
            for alias in node.names if alias.name.startswith("_") and not alias.name.startswith("__")]


def test_no_private_name_is_imported_across_modules():
    assert _private_imports(ast.parse("from .solver import _solve_level, solve")) == ["solver._solve_level"]
    found = {str(p.relative_to(PACKAGE)): _private_imports(ast.parse(p.read_text())) for p in PACKAGE.rglob("*.py")}
    assert not {k: v for k, v in found.items() if v}


def _import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Cycles of a module graph (depth-first search; each cycle reported once from where it was entered)."""
    cycles, state = [], {}

    def visit(node, stack):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    return cycles


def test_no_import_cycle_inside_a_room():
    """Function-level imports count too: a room whose modules import each other in a circle (the solver and the
    refinement once did, inside functions) is one idea split badly."""
    assert _import_cycles({"a": {"b"}, "b": {"a"}}) == [["a", "b", "a"]]
    for room in ROOMS:
        graph = {}
        for p in (PACKAGE / room).glob("*.py"):
            deps = set()
            for node in ast.walk(ast.parse(p.read_text())):
                if isinstance(node, ast.ImportFrom) and node.level == 1:
                    if node.module:
                        deps.add(node.module.split(".")[0])
                    else:
                        deps.update(alias.name for alias in node.names)
            graph[p.stem] = deps & {q.stem for q in (PACKAGE / room).glob("*.py")}
        assert not _import_cycles(graph), (room, _import_cycles(graph))


def test_only_the_public_face_at_the_top():
    modules = {p.stem for p in PACKAGE.glob("*.py")}
    assert modules == PUBLIC_FACE, modules ^ PUBLIC_FACE
    rooms = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    assert rooms == ROOMS, rooms ^ ROOMS


@pytest.mark.parametrize("room", sorted(ROOMS))
def test_each_room_says_what_it_holds_and_may_use(room):
    doc = ast.get_docstring(ast.parse((PACKAGE / room / "__init__.py").read_text()))
    assert doc and "May use" in doc, room


def test_every_room_is_in_the_layers_contract():
    import tomllib
    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    layers = next(c for c in cfg if c["type"] == "layers")["layers"]
    named = {m.strip().removeprefix("dp_hev.") for layer in layers for m in layer.replace(":", "|").split("|")}
    assert ROOMS | PUBLIC_FACE - {"__init__", "__main__"} <= named, (ROOMS | PUBLIC_FACE) - named


def test_every_module_imports():
    """A moved module with a stale relative import fails here, not in the one test that happens to reach it."""
    import importlib
    import pkgutil
    failed = {}
    for info in pkgutil.walk_packages(dp_hev.__path__, "dp_hev."):
        if info.name != "dp_hev.__main__":          # that one runs the command line
            try:
                importlib.import_module(info.name)
            except Exception as err:                  # noqa: BLE001 - every failure is the finding
                failed[info.name] = repr(err)
    assert not failed, failed
