"""The README's generated blocks are true to the records they name: every number and count in them is remade
from the records (`experiments.readme_table1`), so a block that drifts from its records fails here."""
import json
import re
import shutil
from pathlib import Path

import experiments

ROOT = Path(__file__).resolve().parent.parent
BLOCK = re.compile(r"<!-- table1 from (\S+): [^\n]*-->\n(.*?)<!-- /table1 -->", re.S)
FRONTIER = re.compile(r"<!-- frontier of (\S+) from (\S+): [^\n]*-->\n(.*?)<!-- /frontier -->", re.S)


def records_in(folder: Path) -> list[experiments.Run]:
    return [experiments.read_record(p) for p in sorted(folder.glob("*.json"))]


def table1_from(records: Path) -> str:
    return experiments.readme_table1(records_in(records))


def test_readme_table1_block_is_generated_from_its_records():
    blocks = BLOCK.findall((ROOT / "README.md").read_text())
    assert blocks, "the README has no generated Table 1 block"
    for records, text in blocks:
        expected = table1_from(ROOT / records)
        assert text == expected, f"README's block from {records} drifted from its records; it should read:\n{expected}"


def test_readme_frontier_blocks_are_generated_from_their_records():
    blocks = FRONTIER.findall((ROOT / "README.md").read_text())
    assert blocks, "the README has no generated frontier block"
    for env, records, text in blocks:
        expected = experiments.readme_frontier(records_in(ROOT / records), env)
        assert text == expected, f"README's {env} frontier drifted from {records}; it should read:\n{expected}"


def test_a_changed_record_changes_the_block(tmp_path):
    (records, text), *_ = BLOCK.findall((ROOT / "README.md").read_text())
    copy = tmp_path / "records"
    shutil.copytree(ROOT / records, copy)
    path = copy / "car-reach-N5-td3-s1.json"
    rec = json.loads(path.read_text())
    rec["summary"]["safety_mean"] = 0.5  # GSRL-5 seed 1 on car-reach: now less safe than both CSRLs
    path.write_text(json.dumps(rec))
    changed = table1_from(copy)
    assert changed != text and "on 8 of 18" in changed
