"""``study models PROTOCOL``: the printed table of configured networks, against the paper's parameter counts."""

import io

import pytest
from rich.console import Console

from study.commands.models import print_models
from study.paper import PARAMETER_COUNTS
from study.protocol import load_protocol


def _printed(protocol) -> tuple[str, list[list[str]]]:
    """The title line and the body rows of the table ``print_models`` prints, cell by cell."""
    console = Console(file=io.StringIO(), width=200, color_system=None)
    print_models(protocol, console)
    lines = console.file.getvalue().splitlines()
    # Body rows are the lines drawn between vertical rules (│), the header uses ┃.
    body = [line.strip() for line in lines if line.lstrip().startswith("│")]
    rows = [[cell.strip() for cell in line.strip("│").split("│")] for line in body]
    return lines[0].strip(), rows


def _number(text: str) -> int | None:
    return int(text.replace(",", "")) if text else None


def test_the_paper_protocol_prints_the_papers_parameter_counts(repo_root):
    protocol = load_protocol(repo_root / "protocols" / "paper.yaml")
    title, rows = _printed(protocol)
    assert title == "models of paper"
    networks = {(e, a, int(w)): (inputs, int(t), _number(p), _number(paper)) for e, a, w, inputs, t, p, paper in rows}
    # Every configured network once: each architecture for every window of each experiment.
    expected = {
        (e, a, w)
        for e, exp in protocol.experiments.items()
        for a in protocol.models.architectures
        for w in exp.window_sizes
    }
    assert set(networks) == expected and len(rows) == len(expected)
    # Each count the paper reports is printed, and the configured network has exactly that many parameters.
    compared = 0
    for key, count in PARAMETER_COUNTS.items():
        architecture, experiment = key[:2]
        matching = [
            v
            for (e, a, w), v in networks.items()
            if (a, e) == (architecture, experiment) and (len(key) == 2 or w == key[2])
        ]
        assert matching, key
        for _, _, parameters, paper in matching:
            assert paper == count and parameters == count, key
            compared += 1
    assert compared == 6  # three screen LSTMs (one per window), the VR LSTM, the two Transformers the paper gives
    assert networks[("screen", "lstm", 24)][:2] == ("24 x 28 (4 x 7)", 5)
    assert networks[("vr", "transformer", 30)][:2] == ("30 x 18 (3 x 6)", 3)


def test_a_window_the_paper_gives_no_count_for_prints_an_empty_paper_cell(repo_root):
    _, rows = _printed(load_protocol(repo_root / "protocols" / "paper.yaml"))
    by_network = {(e, a, int(w)): (_number(p), paper) for e, a, w, _, _, p, paper in rows}
    parameters, paper = by_network[("screen", "transformer", 48)]
    assert paper == ""
    # The positional embedding adds 36 frames x 28 values over the 12-frame Transformer the paper counts.
    assert parameters == PARAMETER_COUNTS[("transformer", "screen", 12)] + 36 * 28


def test_the_command_line_prints_the_table(repo_root, monkeypatch):
    import study.cli

    console = Console(file=io.StringIO(), width=200, color_system=None)
    monkeypatch.setattr(study.cli, "console", console)
    assert study.cli.main(["models", str(repo_root / "protocols" / "demo.yaml")]) == 0
    text = console.file.getvalue()
    assert text.splitlines()[0].strip() == "models of demo"
    assert f"{PARAMETER_COUNTS[('lstm', 'vr')]:,}" in text


@pytest.mark.parametrize("architectures", [["lstm"], ["transformer"]])
def test_only_the_configured_architectures_are_listed(tmp_path, architectures):
    path = tmp_path / "one.yaml"
    path.write_text(
        f"name: one\nseed: 1\nexperiments:\n  vr: {{window_sizes: [30]}}\nmodels:\n  architectures: {architectures}\n"
    )
    _, rows = _printed(load_protocol(path))
    assert [(row[0], row[1], row[2]) for row in rows] == [("vr", architectures[0], "30")]
