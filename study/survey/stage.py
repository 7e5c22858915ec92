"""The survey stage: forms, manifest, response database and long export."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy.engine import make_url

from study.context import StageContext
from study.errors import DataError
from study.survey.config import SurveyConfig
from study.survey.forms import write_forms
from study.survey.importer import import_csv
from study.survey.simulate import simulate_respondents
from study.survey.storage import SurveyStore, database_url, display_url, settle_sqlite, write_csv_atomically
from study.robot.files import read_blinding


def run(config: SurveyConfig, ctx: StageContext) -> str:
    """The survey stage: forms, manifest, response database and long export.

    Parameters
    ----------
    config : SurveyConfig
        The protocol's ``survey`` section.
    ctx : StageContext
        ``ctx.inputs["robot"]`` is the robot stage's folder (``videos/``,
        ``blinding.json``); its parent is the run folder, where the web
        database lives by default.

    Returns
    -------
    str
        One summary line: respondents per group and sequence, answers, source.

    Raises
    ------
    ProtocolError
        A malformed questionnaire or simulation table.
    DataError
        A malformed ``blinding.json``, a bad row of an imported CSV, or no web database.
    """
    # Imported here: study.survey.cli needs study.protocol, which imports this package's config.
    from study.survey.cli import load_survey, planned

    questionnaire = load_survey(config)
    robot_dir = ctx.inputs.get("robot")
    videos = read_blinding(robot_dir, config.conditions)
    plan = planned(config, questionnaire, ctx.seed)
    with ctx.progress.task("survey: forms", total=None):
        write_forms(ctx.output / "forms", questionnaire, plan, videos, config.forms.embed_videos,
                    manifest=ctx.output / "manifest.csv")

    names = {c: v.name for c, v in videos.items()} if videos else None
    database = ctx.output / "responses.sqlite"
    store = SurveyStore(f"sqlite:///{database.resolve()}", questionnaire, config.conditions, ctx.seed, videos=names)
    try:
        with ctx.progress.task(f"survey: responses ({config.source})", total=None), store.batch():
            if config.source == "simulate":
                simulate_respondents(store, plan, config.simulate, ctx.seed)
            elif config.source == "import":
                import_csv(store, config.import_.file, config.import_, {a.code: a for a in plan})
            else:
                _snapshot_web(store, config, ctx)
        table = store.long_table()
        people = store.respondents(complete_only=True)
    finally:
        store.close()
    settle_sqlite(database)
    write_csv_atomically(table, ctx.output / "responses.csv")

    groups = ", ".join(f"{sum(p.knowledge == g for p in people)} {g}s" for g in config.respondents.counts())
    sequences = " / ".join(f"{sum(p.sequence == s for p in people)} {s}"
                           for s in sorted({p.sequence for p in people if p.sequence}))
    return f"{len(people)} respondents ({groups}; {sequences or 'none'}), {len(table)} answers, source {config.source}"


def _snapshot_web(store: SurveyStore, config: SurveyConfig, ctx: StageContext) -> None:
    run_dir = ctx.inputs["robot"].parent if "robot" in ctx.inputs else ctx.output.parent
    url = database_url(config.web.database, run_dir)
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite" and not Path(parsed.database or "").is_file():
        raise DataError(f"{display_url(url)}: no web survey database (survey.source is web); "
                        "collect answers with `study serve` first")
    with SurveyStore(url, store.questionnaire, store.conditions, store.seed) as web:
        store.copy_from(web)
