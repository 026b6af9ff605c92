"""The README's generated blocks are true to the records they name: every number and count in them is remade
from the records (`experiments.readme_blocks`, which `make readme` writes), so a block that drifts from its
records fails here."""
import difflib
import json
import shutil
from pathlib import Path

import experiments

ROOT = Path(__file__).resolve().parent.parent


def test_readme_blocks_are_generated_from_their_records():
    text = (ROOT / "README.md").read_text()
    markers = experiments.README_BLOCK.findall(text)
    assert {m[1].split()[0] for m in markers} == {"table1", "frontier"}, "the README lacks a generated block"
    expected = experiments.readme_blocks(text, ROOT)
    diff = "".join(difflib.unified_diff(text.splitlines(True), expected.splitlines(True), "README.md", "remade"))
    assert text == expected, f"README's generated blocks drifted from their records (`make readme` remakes them):\n{diff}"


def test_a_changed_record_changes_the_block(tmp_path):
    text = (ROOT / "README.md").read_text()
    (_, _, _, records, block, _), *_ = (m for m in experiments.README_BLOCK.findall(text) if m[1] == "table1")
    copy = tmp_path / records
    shutil.copytree(ROOT / records, copy)
    path = copy / "car-reach-N5-td3-s1.json"
    rec = json.loads(path.read_text())
    rec["summary"]["safety_mean"] = 0.5  # GSRL-5 seed 1 on car-reach: now less safe than both CSRLs
    path.write_text(json.dumps(rec))
    changed = experiments.readme_table1([experiments.read_record(p) for p in sorted(copy.glob("*.json"))])
    assert changed != block and "on 8 of 18" in changed
