"""The package as a researcher installs it: a wheel, installed without ``-e``, run outside the repository.

The throwaway environments reuse this environment's installed dependencies
(a ``.pth`` line naming its site-packages) instead of downloading them, so the
wheel test takes seconds; the wheel itself is installed with ``--no-deps``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import time
import tomllib
import zipfile
from pathlib import Path

import pytest
import yaml

from study.errors import StudyError
from study.resources import DEFAULT_QUESTIONNAIRE, KINDS, PAPER_PLAN, bundled, bundled_dir, bundled_protocols

ROOT = Path(__file__).resolve().parents[1]
SETUPTOOLS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
PACKAGE_DIR: dict[str, str] = SETUPTOOLS["package-dir"]
"""The bundled packages and the repository folders they are built from."""


def _package_folders() -> set[str]:
    """Every folder under study/ that holds files the package needs, as a dotted package name."""
    found = set()
    for path in (ROOT / "study").rglob("*"):
        parts = path.relative_to(ROOT).parts
        if path.is_file() and path.suffix != ".pyc" and not any(p.startswith((".", "__pycache__")) for p in parts):
            found.add(".".join(parts[:-1]))
    return found


def test_every_package_under_study_is_listed_in_pyproject():
    listed = set(SETUPTOOLS["packages"])
    missing = _package_folders() - listed
    assert not missing, f"add to [tool.setuptools] packages in pyproject.toml: {sorted(missing)}"
    assert listed - _package_folders() == set(PACKAGE_DIR), "listed packages that are no folder under study/"


def test_the_bundled_packages_are_the_repository_folders_of_study_resources():
    assert sorted(PACKAGE_DIR) == sorted(f"study.bundled.{kind}" for kind in KINDS)
    for package, folder in PACKAGE_DIR.items():
        assert package == f"study.bundled.{folder}" and (ROOT / folder).is_dir()


def test_a_checkout_reads_the_repository_folders():
    # the editable install the test suite runs from, like `study run protocols/demo.yaml` in the checkout
    for kind in KINDS:
        assert bundled_dir(kind) == ROOT / kind
    assert PAPER_PLAN == ROOT / "analysis" / "paper.yaml"
    assert DEFAULT_QUESTIONNAIRE == ROOT / "questionnaires" / "nao_gaze_evaluation.yaml"
    assert bundled_protocols() == {p.stem: p for p in sorted((ROOT / "protocols").glob("*.yaml"))}
    assert bundled("protocols", "demo.yaml") == ROOT / "protocols" / "demo.yaml"


def test_an_unknown_bundled_file_is_one_line_naming_those_there_are():
    with pytest.raises(
        StudyError,
        match=r"^no bundled protocols file 'pilot.yaml' \(bundled: demo.yaml, paper-with-baseline.yaml, paper.yaml\)",
    ):
        bundled("protocols", "pilot.yaml")
    with pytest.raises(ValueError, match="unknown kind of bundled file 'plans'"):
        bundled_dir("plans")


@pytest.fixture
def source_tree(tmp_path_factory) -> Path:
    """A copy of the files a wheel is built from.

    Building in the checkout would leave ``build/`` there, whose stale copies of
    deleted modules a later build ships, and two test runs would share it.
    """
    source = tmp_path_factory.mktemp("source")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, source / name)
    for folder in ("study", *PACKAGE_DIR.values()):
        shutil.copytree(ROOT / folder, source / folder, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return source


def _environment(folder: Path) -> Path:
    """A new virtual environment that sees this one's installed packages but not its ``.pth`` files.

    A plain folder line in a ``.pth`` file puts that folder on ``sys.path`` without
    running the ``.pth`` files inside it, so the checkout's own editable install
    stays out of the new environment. Returns its Python.
    """
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True)
    python = folder / "bin" / "python"
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    reused = dict.fromkeys([sysconfig.get_path("purelib"), sysconfig.get_path("platlib")])
    (Path(site) / "_reuse_dependencies.pth").write_text("".join(f"{p}\n" for p in reused))
    return python


def _install(python: Path, *args: str) -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(python),
            "install",
            "--quiet",
            "--no-deps",
            "--no-index",
            "--no-build-isolation",
            *args,
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, f"pip install {' '.join(args)}:\n{result.stdout}\n{result.stderr}"


def _clean_env() -> dict[str, str]:
    """This process's environment without anything that would put the checkout on ``sys.path``."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}


def _where(python: Path, cwd: Path) -> dict:
    """Where the environment's ``study`` and its bundled files are, seen from ``cwd``."""
    code = (
        "import json, study, study.resources as r\n"
        "print(json.dumps({'study': study.__file__, **{k: str(r.bundled_dir(k)) for k in r.KINDS},"
        " 'protocols_found': sorted(r.bundled_protocols())}))"
    )
    result = subprocess.run(
        [str(python), "-c", code], cwd=cwd, env=_clean_env(), capture_output=True, text=True, check=True
    )
    return json.loads(result.stdout)


def _study(venv: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    result = subprocess.run(
        [str(venv / "bin" / "study"), *args], cwd=cwd, env=_clean_env(), capture_output=True, text=True
    )
    assert result.returncode == 0, f"study {' '.join(args)}: {result.stdout}\n{result.stderr}"
    return result


def _shorten_clips(protocol: Path) -> None:
    """The demo's design with 4 scenarios and 6 situations in small clips: rendered and voiced, a fraction of the work.

    What runs from the wheel is the point here, not the clips' length (tests/stimuli/ render the demo's own).
    """
    data = yaml.safe_load(protocol.read_text(encoding="utf-8"))
    screen, vr = data["experiments"]["screen"], data["experiments"]["vr"]
    screen["schedule"]["scenarios_by_people"] = {2: 2, 3: 2}
    screen["stimuli"].update(width_px=160, height_px=90)
    vr["schedule"]["permutations"] = 1
    vr["stimuli"]["width_px"] = 240
    protocol.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")


@pytest.mark.slow
def test_a_wheel_installed_without_e_runs_init_validate_and_run_outside_the_repository(source_tree, tmp_path):
    start = time.perf_counter()
    dist = tmp_path / "dist"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--quiet",
            "--no-deps",
            "--no-index",
            "--no-build-isolation",
            "--wheel-dir",
            str(dist),
            str(source_tree),
        ],
        check=True,
    )
    (wheel,) = dist.glob("study-*.whl")

    # The wheel holds every module and data file of study/ and the bundled study files, and nothing else.
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {n for n in names if ".dist-info/" not in n}
    expected = {p.relative_to(source_tree).as_posix() for p in (source_tree / "study").rglob("*") if p.is_file()}
    for package, folder in PACKAGE_DIR.items():
        expected |= {f"{package.replace('.', '/')}/{p.name}" for p in (ROOT / folder).iterdir() if p.is_file()}
    assert shipped == expected

    venv = tmp_path / "venv"
    python = _environment(venv)
    _install(python, str(wheel))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()

    # The installed package, not the checkout, and its own copies of the bundled files.
    where = _where(python, elsewhere)
    assert Path(where["study"]).is_relative_to(venv), where["study"]
    for kind in KINDS:
        assert Path(where[kind]).is_relative_to(venv) and Path(where[kind]).parts[-2:] == ("bundled", kind)
    assert where["protocols_found"] == ["demo", "paper", "paper-with-baseline"]
    # the console script runs the new environment's Python, not this one's
    assert (venv / "bin" / "study").read_text().splitlines()[0] == f"#!{python}"

    _study(venv, elsewhere, "init", "my-study", "--design", "demo")
    assert _study(venv, elsewhere, "validate", "my-study/protocol.yaml").stdout.startswith("my-study/protocol.yaml: ok")
    _shorten_clips(elsewhere / "my-study" / "protocol.yaml")
    _study(venv, elsewhere, "run", "my-study/protocol.yaml", "--until", "dataset", "--quiet")
    runs = elsewhere / "my-study" / "runs" / "my-study"
    stages = sorted(p.name for p in runs.iterdir() if p.is_dir() and not p.name.startswith("."))
    assert stages == ["dataset", "participants", "schedule", "stimuli"]
    # The run folder names the protocol file that made it (study.runner.RUN_RECORD).
    assert json.loads((runs / "run.json").read_text())["protocol"].endswith("protocol.yaml")
    assert list((runs / "dataset").glob("*.npz")) and (runs / "dataset" / "manifest.json").is_file()
    assert sorted(p.name for p in elsewhere.iterdir()) == ["my-study"], "the run wrote outside its study folder"

    # The report: a protocol that leaves out the questionnaire and the plan validates anywhere.
    (elsewhere / "bare.yaml").write_text("name: bare\nseed: 1\nexperiments:\n  screen: {}\n")
    _study(venv, elsewhere, "validate", "bare.yaml")
    # and the bundled protocols validate where they are installed (their relative paths stay inside bundled/)
    _study(
        venv,
        elsewhere,
        "validate",
        *(str(Path(where["protocols"]) / f"{n}.yaml") for n in ("demo", "paper", "paper-with-baseline")),
    )
    print(f"wheel test: {time.perf_counter() - start:.1f} s")


def test_an_editable_install_reads_the_source_folders(source_tree, tmp_path):
    # `pip install -e .`, as `make setup` does: the bundled files are the source tree's own folders.
    python = _environment(tmp_path / "venv")
    _install(python, "--editable", str(source_tree))
    where = _where(python, tmp_path)
    assert Path(where["study"]).resolve() == (source_tree / "study" / "__init__.py").resolve()
    for kind in KINDS:
        assert Path(where[kind]).resolve() == (source_tree / kind).resolve()
    assert where["protocols_found"] == ["demo", "paper", "paper-with-baseline"]
