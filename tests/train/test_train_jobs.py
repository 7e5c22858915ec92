"""The train stage's jobs as cached units: killed and resumed, a protocol change, a Dask cluster, the provenance.

Every run here is the tiny protocol's (see conftest.py) through the runner, with
one architecture and the two cheap baselines so that a run is a few seconds:
3 datasets x 3 folds = 9 networks and 9 baseline folds, and 2 retrained
predictors, 20 jobs in all.
"""

import os
import shutil
import signal
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from study._manifest import read_manifest
from study._provenance import git_state
from study.cli import main
from study.protocol import load_protocol
from study.runner import run_in_progress, run_protocol
from study.train.config import EngineConfig, SlurmConfig, TrainConfig, engine_from_flag
from study.train.jobs import JobCache, cache_folder, job_status
from study.train.training import TrainSettings

from _dask_cluster import local_cluster

MODELS = (
    "{folds: 3, max_epochs: 2, patience: PATIENCE, n_jobs: 1, architectures: [lstm], "
    "baselines: [majority, nearest]ENGINE}"
)
NETWORKS, BASELINES, FINALS = 9, 9, 2
TOTAL = NETWORKS + BASELINES + FINALS


def _project(tmp_path: Path, tiny_datasets: Path, name: str, patience: int = 1, engine: str = "") -> Path:
    """A copy of the tiny run folder up to the dataset stage, with a protocol whose models section is ours."""
    source = tiny_datasets.parents[2]  # the folder holding tiny.yaml and runs/
    folder = tmp_path / name
    shutil.copytree(source / "runs", folder / "runs", ignore=shutil.ignore_patterns(".lock", "train", ".jobs"))
    text = (source / "tiny.yaml").read_text().replace(str(source / "runs"), str(folder / "runs"))
    models = MODELS.replace("PATIENCE", str(patience)).replace("ENGINE", engine)
    text = text.replace("models: {folds: 3}", f"models: {models}")
    assert models in text
    (folder / "tiny.yaml").write_text(text)
    return folder / "tiny.yaml"


def _train(path: Path, **kwargs):
    return run_protocol(load_protocol(path), until="train", **kwargs)


def _outputs(train: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(train)): p.read_bytes()
        for p in sorted(train.rglob("*"))
        if p.is_file() and p.name != "manifest.json"
    }


def _jobs(path: Path) -> dict:
    return read_manifest(path.parent / "runs" / "tiny" / "train")["provenance"]["jobs"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory, tiny_datasets) -> Path:
    """An uninterrupted run of the train stage (protocol file path)."""
    path = _project(tmp_path_factory.mktemp("jobs"), tiny_datasets, "reference")
    reports = _train(path)
    assert [r.status for r in reports] == ["skipped", "skipped", "skipped", "skipped", "ran"]
    return path


def test_an_uninterrupted_run_keeps_every_job_and_records_it(reference):
    jobs = _jobs(reference)
    assert (jobs["total"], jobs["ran"], jobs["kept"]) == (TOTAL, TOTAL, 0)
    labels = [row["label"] for row in jobs["each"]]
    assert sum("baselines" in label for label in labels) == BASELINES
    assert sum("final" in label for label in labels) == FINALS
    assert all(row["wall_s"] > 0 and row["cpu_s"] > 0 for row in jobs["each"])
    assert jobs["wall_s"] == pytest.approx(sum(row["wall_s"] for row in jobs["each"]), abs=0.01)
    cache = JobCache(cache_folder(reference.parent / "runs" / "tiny", "train"))
    assert len(cache.keys()) == TOTAL
    # The cache is outside the stage folder, which holds only its declared files.
    train = reference.parent / "runs" / "tiny" / "train"
    assert not any(p.suffix == ".pkl" for p in train.rglob("*"))


def test_a_killed_stage_reruns_only_the_missing_jobs_and_writes_the_same_bytes(tmp_path, tiny_datasets, reference):
    path = _project(tmp_path, tiny_datasets, "killed")
    run_dir = path.parent / "runs" / "tiny"
    folder = cache_folder(run_dir, "train")
    code = "import sys; from study.protocol import load_protocol; from study.runner import run_protocol; "
    code += "run_protocol(load_protocol(sys.argv[1]), until='train')"
    child = subprocess.Popen([sys.executable, "-c", code, str(path)], env={**os.environ, "PYTHONHASHSEED": "0"})
    try:
        deadline = time.monotonic() + 120
        while len(list(folder.glob("*.pkl"))) < 6:
            assert child.poll() is None, "the stage ended before it could be killed"
            assert time.monotonic() < deadline, "no job results after two minutes"
            time.sleep(0.05)
        assert run_in_progress(run_dir)  # what study run --jobs asks before calling a job running
        child.send_signal(signal.SIGKILL)
    finally:
        child.wait()
    assert child.returncode == -signal.SIGKILL
    kept = len(list(folder.glob("*.pkl")))
    assert 6 <= kept < TOTAL
    assert read_manifest(run_dir / "train") is None  # nothing that looks complete
    assert not run_in_progress(run_dir)

    # study run --jobs: what the killed run had done and had left; nothing runs now. A retrained
    # predictor is planned once its experiment's networks are in, so some may be listed already.
    rows = job_status(run_dir, live=False)
    assert NETWORKS + BASELINES <= len(rows) <= TOTAL
    assert sum(r.status == "done" for r in rows) == kept
    assert sum(r.status == "left" for r in rows) == len(rows) - kept
    for final in (r for r in rows if r.label.endswith(" final")):
        experiment = final.label.split()[0]
        # Listed only once every network of its experiment was done.
        folds = [r for r in rows if r.label.startswith(f"{experiment} lstm") and " fold " in r.label]
        assert len(folds) == {"screen": 6, "vr": 3}[experiment]  # its datasets x 3 folds
        assert all(r.status == "done" for r in folds), final

    reports = _train(path)
    assert reports[-1].status == "ran"
    jobs = _jobs(path)
    assert (jobs["kept"], jobs["ran"]) == (kept, TOTAL - kept)
    assert _outputs(run_dir / "train") == _outputs(reference.parent / "runs" / "tiny" / "train")
    assert not (run_dir / ".train.partial").exists()
    assert not list(folder.glob(".*.tmp"))
    assert all(r.status == "done" for r in job_status(run_dir, live=False))


def test_jobs_flag_prints_done_running_and_left(reference, capsys):
    assert main(["run", str(reference), "--jobs"]) == 0
    out = capsys.readouterr().out
    assert f"{TOTAL} jobs: {TOTAL} done, 0 running, 0 left" in out
    assert "screen lstm w6 fold 1" in out


def test_changing_patience_reruns_the_networks_not_the_baselines(tmp_path, tiny_datasets, reference):
    path = _project(tmp_path, tiny_datasets, "patience", patience=2)
    shutil.rmtree(path.parent / "runs")
    shutil.copytree(reference.parent / "runs", path.parent / "runs", ignore=shutil.ignore_patterns(".lock"))
    reports = _train(path)
    assert reports[-1].status == "ran"
    jobs = _jobs(path)
    ran = [row["label"] for row in jobs["each"] if not row["cached"]]
    assert (jobs["ran"], jobs["kept"]) == (NETWORKS + FINALS, BASELINES)
    assert not any("baselines" in label for label in ran)
    # The networks' old results are gone, the baselines' stay: exactly this protocol's jobs are kept.
    assert len(JobCache(cache_folder(path.parent / "runs" / "tiny", "train")).keys()) == TOTAL


def test_an_unchanged_stage_is_skipped_whatever_the_provenance(reference):
    before = read_manifest(reference.parent / "runs" / "tiny" / "train")
    assert [r.status for r in _train(reference)] == ["skipped"] * 5
    assert read_manifest(reference.parent / "runs" / "tiny" / "train") == before


def test_manifests_record_the_machine_and_the_library_versions(reference):
    for stage in ("schedule", "train"):
        provenance = read_manifest(reference.parent / "runs" / "tiny" / stage)["provenance"]
        assert provenance["python"] == ".".join(map(str, sys.version_info[:3]))
        assert provenance["cpu_count"] == os.cpu_count()
        assert provenance["processor"] and provenance["platform"]
        for name in ("numpy", "scipy", "pandas", "torch", "pingouin", "statsmodels", "mujoco"):
            assert provenance["versions"][name] == metadata.version(name)
        assert provenance["git"] is None  # the protocol is in no git repository
        assert provenance["stage_wall_s"] >= 0
    train = read_manifest(reference.parent / "runs" / "tiny" / "train")["provenance"]
    assert train["engine"] == {"kind": "local", "workers": 1, "backend": "serial"}
    assert train["device"] == "cpu"


def test_git_state_names_the_commit_and_a_dirty_tree(tmp_path):
    def git(*args):
        return subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True, text=True).stdout

    git("init", "-q")
    (tmp_path / "p.yaml").write_text("name: x\n")
    git("add", "p.yaml")
    git("-c", "user.name=t", "-c", "user.email=t@example.org", "commit", "-qm", "protocol")
    commit = git("rev-parse", "HEAD").strip()
    assert git_state(tmp_path / "p.yaml") == {"commit": commit, "dirty": False}
    (tmp_path / "p.yaml").write_text("name: y\n")
    assert git_state(tmp_path / "p.yaml") == {"commit": commit, "dirty": True}
    assert git_state(tmp_path.parent / "nowhere") is None or git_state(tmp_path.parent) is not None


@pytest.mark.slow  # two worker processes importing torch: about a minute on a busy 2-core machine
def test_a_local_dask_cluster_gives_the_same_bytes(tmp_path, tiny_datasets, reference):
    _same_bytes_on_a_local_cluster(tmp_path, tiny_datasets, reference, processes=True)


def test_a_local_dask_worker_thread_gives_the_same_bytes(tmp_path, tiny_datasets, reference):
    # The same path as worker processes (tasks, scattered data, results coming back), without their start-up.
    # One worker: torch's thread count is the process's, so two training threads in one process could
    # change each other's (what docs/cluster.md says: one thread per worker process).
    _same_bytes_on_a_local_cluster(tmp_path, tiny_datasets, reference, processes=False)


def _same_bytes_on_a_local_cluster(tmp_path, tiny_datasets, reference, processes):
    workers = 2 if processes else 1
    with local_cluster(workers, processes) as cluster:
        path = _project(
            tmp_path, tiny_datasets, "dask", engine=f", engine: {{kind: dask, address: {cluster.scheduler_address}}}"
        )
        reports = _train(path)
    assert reports[-1].status == "ran"
    train = path.parent / "runs" / "tiny" / "train"
    assert _outputs(train) == _outputs(reference.parent / "runs" / "tiny" / "train")
    manifest = read_manifest(train)
    assert manifest["config_hash"] == read_manifest(reference.parent / "runs" / "tiny" / "train")["config_hash"]
    engine = manifest["provenance"]["engine"]
    assert (engine["kind"], engine["workers"], engine["threads"]) == ("dask", workers, workers)
    assert engine["hosts"] == ["127.0.0.1"]
    # Every job ran on a worker (with processes: both of them), none in this process.
    ran_on = {row["worker"].split(":")[1] for row in manifest["provenance"]["jobs"]["each"]}
    assert len(ran_on) == workers and (str(os.getpid()) not in ran_on) == processes


@pytest.mark.parametrize(
    ("kind", "missing", "package"),
    [("dask", "distributed", "distributed"), ("slurm", "dask_jobqueue", "dask-jobqueue")],
)
def test_a_cluster_engine_without_its_package_is_one_line_naming_the_extra(monkeypatch, kind, missing, package):
    from study.errors import StudyError
    from study.train.cluster import dask_client

    monkeypatch.setitem(sys.modules, missing, None)  # what an environment without the cluster extra imports
    engine = EngineConfig(kind=kind, address="tcp://127.0.0.1:1" if kind == "dask" else None)
    message = rf"^models.engine kind {kind} needs the `{package}` package: pip install 'study\[cluster\]'$"
    with pytest.raises(StudyError, match=message), dask_client(engine):
        pass


def test_scheduler_flag_chooses_the_engine():
    current = EngineConfig(slurm=SlurmConfig(queue="gpu"))
    assert engine_from_flag("local", current).kind == "local"
    assert engine_from_flag("slurm", current).slurm.queue == "gpu"
    dask = engine_from_flag("tcp://127.0.0.1:8786", current)
    assert (dask.kind, dask.address, dask.slurm.queue) == ("dask", "tcp://127.0.0.1:8786", "gpu")
    with pytest.raises(ValueError, match="no models.engine.address"):
        engine_from_flag("dask", current)
    with pytest.raises(ValueError, match="expected local, slurm, dask"):
        engine_from_flag("cloud", current)
    with pytest.raises(ValueError, match="address of a running scheduler"):
        EngineConfig(kind="dask")


def test_scheduler_flag_with_a_bad_value_is_one_error_line(reference, capsys):
    assert main(["run", str(reference), "--scheduler", "cloud"]) == 2
    assert "--scheduler cloud: expected local" in capsys.readouterr().err


def test_the_slurm_job_script(tmp_path):
    pytest.importorskip("dask_jobqueue")
    from study.train.cluster import make_slurm_cluster

    slurm = SlurmConfig(
        cores=4,
        memory="16GB",
        walltime="01:30:00",
        queue="short",
        account="lab",
        job_script_prologue=["module load python/3.12", "source ~/study/.venv/bin/activate"],
    )
    cluster = make_slurm_cluster(
        EngineConfig(kind="slurm", slurm=slurm),
        scheduler_options={"host": "127.0.0.1", "dashboard_address": "127.0.0.1:0"},
        log_directory=str(tmp_path),
    )
    try:
        script = cluster.job_script()
    finally:
        cluster.close()
    for line in (
        "#SBATCH -p short",
        "#SBATCH -A lab",
        "#SBATCH -n 1",
        "#SBATCH --cpus-per-task=4",
        "#SBATCH -t 01:30:00",
    ):
        assert line in script
    assert "#SBATCH --mem=15G" in script
    assert script.index("module load python/3.12") < script.index("distributed.cli.dask_worker")
    assert "--nthreads 1 " in script and "--nworkers 4 " in script
    assert "--resources cores=1,memory=4000000000" in script


def test_engine_and_device_are_settings_the_results_do_or_do_not_depend_on():
    local, dask = TrainConfig(), TrainConfig(engine=EngineConfig(kind="dask", address="tcp://h:1"))
    from study._manifest import hash_config

    assert hash_config(local) == hash_config(dask)  # where the jobs run reruns nothing
    assert hash_config(local) != hash_config(TrainConfig(device="cuda"))
    import torch

    assert TrainSettings.from_config(local).device == ("cuda" if torch.cuda.is_available() else "cpu")
    assert TrainSettings.from_config(TrainConfig(device="cpu")).device == "cpu"
    assert np.isfinite(TrainConfig().learning_rate)


def test_the_report_shows_the_machine_and_every_job(tmp_path, reference):
    from study.report.build import _provenance
    from study.report.tables import TableWriter
    from study.runner import stage_config

    protocol = load_protocol(reference)
    run_dir = reference.parent / "runs" / "tiny"
    inputs = {stage: run_dir / stage for stage in ("schedule", "participants", "dataset", "train")}
    stage_table, versions_table, _ = _provenance(stage_config(protocol, "report"), inputs, TableWriter(tmp_path), None)
    stages = pd.read_csv(tmp_path / "tables" / "stages.csv")
    train = read_manifest(run_dir / "train")["provenance"]
    row = stages.set_index("stage").loc["train"]
    assert (row["cpu_s"], row["host"], row["engine"]) == (train["stage_cpu_s"], train["hostname"], "local, 1 workers")
    jobs = pd.read_csv(tmp_path / "tables" / "train_jobs.csv")
    assert len(jobs) == TOTAL and {"label", "wall_s", "cpu_s", "worker", "cached"} <= set(jobs.columns)
    assert f"The train stage's {TOTAL} jobs ({TOTAL} run, 0 kept" in stage_table.note
    versions = pd.read_csv(tmp_path / "tables" / "versions.csv").set_index("package")["version"]
    assert versions["processor"] == train["processor"] and versions["CPU cores"] == str(os.cpu_count())
    assert versions["git commit"] == "not in a git repository"
    assert versions["numpy"] == metadata.version("numpy")


def test_cuda_without_a_gpu_is_one_protocol_error(tmp_path, tiny_datasets, monkeypatch):
    import torch

    from study.context import StageContext
    from study.errors import ProtocolError
    from study.progress import Progress
    from study.train.stage import run

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    ctx = StageContext("train", 1, {"dataset": tiny_datasets}, tmp_path, Progress(quiet=True), "tiny")
    with pytest.raises(ProtocolError, match=r"^models.device: cuda, but torch sees no CUDA device"):
        run(TrainConfig(device="cuda", folds=3), ctx)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow  # retrains all 20 jobs (10 s): the cache's other tests keep the default suite's share small
def test_a_forced_stage_recomputes_every_job(tmp_path, tiny_datasets, reference):
    path = _project(tmp_path, tiny_datasets, "forced")
    shutil.rmtree(path.parent / "runs")
    shutil.copytree(reference.parent / "runs", path.parent / "runs", ignore=shutil.ignore_patterns(".lock"))
    assert run_protocol(load_protocol(path), only="train", force=["train"])[-1].status == "ran"
    jobs = _jobs(path)
    assert (jobs["ran"], jobs["kept"]) == (TOTAL, 0)
    assert _outputs(path.parent / "runs" / "tiny" / "train") == _outputs(reference.parent / "runs" / "tiny" / "train")


def test_a_stage_rerun_from_kept_results_alone_writes_the_same_bytes(tmp_path, tiny_datasets, reference):
    path = _project(tmp_path, tiny_datasets, "kept")
    shutil.rmtree(path.parent / "runs")
    shutil.copytree(reference.parent / "runs", path.parent / "runs", ignore=shutil.ignore_patterns(".lock"))
    shutil.rmtree(path.parent / "runs" / "tiny" / "train")  # the stage folder, not its kept results
    assert _train(path)[-1].status == "ran"
    jobs = _jobs(path)
    assert (jobs["ran"], jobs["kept"]) == (0, TOTAL)
    # The retrained predictors' weights too come back from the cache bit for bit.
    assert _outputs(path.parent / "runs" / "tiny" / "train") == _outputs(reference.parent / "runs" / "tiny" / "train")
