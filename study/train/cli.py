"""``study models PROTOCOL``: the configured networks and their parameter counts."""

from __future__ import annotations

from rich.console import Console
from rich.table import Table

from study.train.networks import build_model, count_parameters
from study.schedule.model import SCREEN_FEATURES, SCREEN_TARGETS, VR_FEATURES, VR_TARGETS

# Parameter counts the paper reports (sections 3.2.1 and 3.2.2), for the table's last column.
PAPER_COUNTS = {
    ("lstm", "screen"): 57157,
    ("lstm", "vr"): 54467,
    ("transformer", "screen", 12): 130433,
    ("transformer", "vr", 30): 81989,
}


def _layout(experiment: str, config) -> tuple[int, int, int]:
    """(persons, per-person features, targets) of an experiment's configured layout."""
    persons = len(config.schedule.person_angles_deg)
    if experiment == "screen":
        return persons, len(SCREEN_FEATURES), len(SCREEN_TARGETS)
    return persons, len(VR_FEATURES), len(VR_TARGETS)


def model_rows(protocol) -> list[dict]:
    """One row per configured network: experiment, architecture, window, input shape, targets, parameters."""
    rows = []
    for experiment, config in protocol.experiments.items():
        persons, features, targets = _layout(experiment, config)
        n_values = persons * features
        for architecture in protocol.models.architectures:
            for window in config.window_sizes:
                model = build_model(architecture, window, n_values, targets)
                paper = PAPER_COUNTS.get((architecture, experiment), PAPER_COUNTS.get((architecture, experiment, window)))
                rows.append({
                    "experiment": experiment,
                    "architecture": architecture,
                    "window": window,
                    "input": f"{window} x {n_values} ({persons} x {features})",
                    "targets": targets,
                    "parameters": count_parameters(model),
                    "paper": paper,
                })
    return rows


def print_models(protocol, console: Console) -> None:
    """Print each configured model (architecture x experiment x window) with its parameter count.

    Parameters
    ----------
    protocol : study.protocol.Protocol
    console : rich.console.Console
    """
    table = Table(title=f"models of {protocol.name}")
    for column, justify in (("experiment", "left"), ("architecture", "left"), ("window", "right"),
                            ("input (frames x values)", "left"), ("targets", "right"),
                            ("trainable parameters", "right"), ("paper", "right")):
        table.add_column(column, justify=justify)
    for row in model_rows(protocol):
        paper = "" if row["paper"] is None else f"{row['paper']:,}"
        table.add_row(row["experiment"], row["architecture"], str(row["window"]), row["input"], str(row["targets"]),
                      f"{row['parameters']:,}", paper)
    console.print(table)
