"""The generated blocks of the README and docs/ are true to the records they name: every number and count in them
is remade from the records (`experiments.generated_blocks`, which `make docs` writes), so a block that drifts from
its records fails here."""
import difflib
import json
import shutil
from pathlib import Path

import pytest

import experiments

ROOT = Path(__file__).resolve().parent.parent
FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_generated_blocks_are_remade_from_their_records(path):
    text = path.read_text()
    expected = experiments.generated_blocks(text, ROOT)
    diff = "".join(difflib.unified_diff(text.splitlines(True), expected.splitlines(True), path.name, "remade"))
    assert text == expected, f"{path.name}'s generated blocks drifted from their records (`make docs` remakes them):\n{diff}"


def test_the_readme_and_the_learner_doc_have_their_generated_blocks():
    kinds = lambda path: {m[1].split()[0] for m in experiments.GENERATED.findall(path.read_text())}
    assert kinds(ROOT / "README.md") == {"table1", "frontier"} and kinds(ROOT / "docs" / "learner.md") == {"seeds"}


def test_a_changed_record_changes_the_block(tmp_path):
    text = (ROOT / "README.md").read_text()
    (_, _, records, block, _), *_ = (m for m in experiments.GENERATED.findall(text) if m[1] == "table1")
    copy = tmp_path / records
    shutil.copytree(ROOT / records, copy)
    path = copy / "car-reach-N5-td3-s1.json"
    rec = json.loads(path.read_text())
    rec["summary"]["safety_mean"] = 0.5  # GSRL-5 seed 1 on car-reach: now less safe than both CSRLs
    path.write_text(json.dumps(rec))
    changed = experiments.readme_table1([experiments.read_record(p) for p in sorted(copy.glob("*.json"))])
    assert changed != block and "on 8 of 18" in changed
