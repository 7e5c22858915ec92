"""The package's layers, read from its modules' imports: ground floor, stages in order, orchestration on top.

Every ``import`` and ``from ... import`` in ``study/`` counts, at module level,
inside functions and under ``TYPE_CHECKING`` alike, and so does every module
named in a subpackage's lazy export table (``study/_lazy.py``).
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "study"

GROUND = {
    "study",
    "study.errors",
    "study.seeds",
    "study._lazy",
    "study._address",
    "study._stream",
    "study._files",
    "study._config",
    "study._yaml",
    "study._records",
    "study._textio",
    "study._manifest",
    "study._provenance",
    "study.context",
    "study.progress",
    "study._svg",
    "study._mujoco",
    "study._video",
    "study.paper",
    "study.resources",
}
"""Modules every layer may import; they import only each other."""

# Libraries used by stages, then the stages in pipeline order, then the orchestration.
LAYERS = (
    "study.ingest",
    "study.people",
    "study.perception",
    "study.schedule",
    "study.stimuli",
    "study.participants",
    "study.dataset",
    "study.train",
    "study.robot",
    "study.survey",
    "study.analysis",
    "study.report",
    "study.bids",
    "study.protocol",
    "study.runner",
    "study.commands",
    "study.cli",
)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(path: Path, known: set[str]) -> set[str]:
    """The ``study`` modules ``path`` imports or names, by absolute name."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                module = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.add(module)
            # `from study.x import y` imports the module study.x.y when there is one
            found.update(f"{module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            # lazy export tables and the runner's "module:function" stage functions
            found.add(node.value.partition(":")[0])
    return {m for m in found if m in known and m != name}


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(path, set(modules)) for name, path in modules.items()}


def _layer(module: str) -> int:
    if module in GROUND:
        return -1
    for rank, top in enumerate(LAYERS):
        if module == top or module.startswith(top + "."):
            return rank
    raise AssertionError(f"{module} is in no layer: add it to tests/test_layers.py")


def _unit(module: str) -> str:
    """The layer unit a module belongs to (its stage package, or itself on the ground floor)."""
    return module if module in GROUND else LAYERS[_layer(module)]


def _upward(graph: dict[str, set[str]]) -> list[str]:
    found = []
    for module, targets in graph.items():
        for target in sorted(targets):
            if _unit(target) == _unit(module):
                continue
            ground = module in GROUND
            if (ground and target not in GROUND) or (not ground and _layer(target) >= _layer(module)):
                found.append(f"{module} imports {target}")
    return found


def test_every_module_is_in_a_layer():
    for module in _graph():
        _layer(module)


def test_no_module_imports_a_later_stage_or_the_orchestration():
    upward = _upward(_graph())
    assert not upward, "\n".join(upward)


def test_no_import_cycle():
    graph = _graph()
    # A package naming its own modules in its lazy export table imports none of them at load time.
    for module in graph:
        if (PACKAGE.parent / module.replace(".", "/") / "__init__.py").is_file():
            graph[module] = {t for t in graph[module] if not t.startswith(module + ".")}
    state: dict[str, int] = {}
    cycles: list[str] = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for target in sorted(graph[node]):
            if state.get(target) == 1:
                cycles.append(" -> ".join(path[path.index(target) :] + [target]))
            elif target not in state:
                visit(target, path + [target])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, "\n".join(cycles)


def test_the_layer_check_sees_an_upward_import():
    # The check is only worth something if it fails: a stage module that imports the runner.
    graph = _graph()
    graph["study.schedule._probe"] = {"study.runner"}
    graph["study._probe_ground"] = {"study.ingest.eyelink"}
    GROUND.add("study._probe_ground")
    try:
        found = _upward(graph)
        assert "study.schedule._probe imports study.runner" in found
        assert "study._probe_ground imports study.ingest.eyelink" in found
    finally:
        GROUND.discard("study._probe_ground")


@pytest.mark.parametrize(
    "statement",
    [
        "from study.protocol import load_protocol; load_protocol(sys.argv[1])",
        "import study.robot, study.survey, study.train, study.analysis, study.report, study.ingest",
    ],
)
def test_loading_a_protocol_imports_no_heavy_library_and_changes_no_environment(statement, repo_root):
    code = (
        "import json, os, sys\n"
        "before = dict(os.environ)\n"
        f"{statement}\n"
        "heavy = sorted(m for m in ('torch', 'mujoco', 'sqlalchemy', 'pingouin', 'matplotlib', 'starlette')"
        " if m in sys.modules)\n"
        "changed = sorted(k for k in set(before) | set(os.environ) if before.get(k) != os.environ.get(k))\n"
        "print(json.dumps({'heavy': heavy, 'changed': changed}))\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    result = subprocess.run(
        [sys.executable, "-c", code, str(repo_root / "protocols" / "paper.yaml")],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    assert json.loads(result.stdout.splitlines()[-1]) == {"heavy": [], "changed": []}
