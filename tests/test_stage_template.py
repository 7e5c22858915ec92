"""Every stage has the same shape: config.py, stage.py with run(config, ctx) -> str, files.py, a lazy __init__.py."""

from __future__ import annotations

import ast
import importlib
import inspect
from pathlib import Path

import pytest

from study.context import Published
from study.runner import STAGE_ORDER, STAGES

PACKAGE = Path(__file__).resolve().parents[1] / "study"


@pytest.mark.parametrize("name", STAGE_ORDER)
def test_the_stage_package_has_the_four_parts(name):
    folder = PACKAGE / name
    assert sorted(
        p.name for p in folder.glob("*.py") if p.name in {"__init__.py", "config.py", "stage.py", "files.py"}
    ) == ["__init__.py", "config.py", "files.py", "stage.py"]


@pytest.mark.parametrize("name", STAGE_ORDER)
def test_run_takes_its_typed_slice_and_the_context(name):
    run = importlib.import_module(f"study.{name}.stage").run
    signature = inspect.signature(run)
    assert list(signature.parameters) == ["config", "ctx"]
    config_type = signature.parameters["config"].annotation
    assert config_type == f"{name.capitalize()}Config", config_type
    assert hasattr(importlib.import_module(f"study.{name}.config"), config_type)
    assert signature.parameters["ctx"].annotation == "StageContext"
    assert signature.return_annotation == "str"


@pytest.mark.parametrize("name", STAGE_ORDER)
def test_the_runner_calls_the_stage_module_and_the_package_exports_it(name):
    stage = next(s for s in STAGES if s.name == name)
    assert stage.function == f"study.{name}.stage:run"
    package = importlib.import_module(f"study.{name}")
    assert package.run is importlib.import_module(f"study.{name}.stage").run
    assert "run" in package.__all__ and "PUBLISHES" in package.__all__


@pytest.mark.parametrize("name", STAGE_ORDER)
def test_files_declares_what_the_stage_publishes(name):
    published = importlib.import_module(f"study.{name}.files").PUBLISHES
    assert isinstance(published, tuple) and published
    assert all(isinstance(entry, Published) for entry in published)
    assert len({entry.pattern for entry in published}) == len(published)


@pytest.mark.parametrize("name", [*STAGE_ORDER, "ingest"])
def test_the_package_init_imports_nothing_but_the_lazy_exports(name):
    tree = ast.parse((PACKAGE / name / "__init__.py").read_text(encoding="utf-8"))
    imports = [node for node in tree.body if isinstance(node, (ast.Import, ast.ImportFrom))]
    modules = {node.module for node in imports if isinstance(node, ast.ImportFrom)} - {"__future__"}
    assert modules == {"study._lazy"}
