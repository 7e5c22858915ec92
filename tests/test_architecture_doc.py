"""docs/architecture.md lists every stage's published files, under that stage."""

import re

from study.runner import STAGE_ORDER, published_files


def test_the_architecture_doc_lists_every_published_file_under_its_stage(repo_root):
    text = (repo_root / "docs" / "architecture.md").read_text(encoding="utf-8")
    sections = dict(re.findall(r"^### (\w+)\n(.*?)(?=^### |\Z)", text, flags=re.S | re.M))
    assert list(sections) == list(STAGE_ORDER)
    for stage in STAGE_ORDER:
        listed = re.findall(r"^\| `([^`]+)` \|", sections[stage], flags=re.M)
        assert listed == [f.pattern for f in published_files(stage)], stage
