"""Fixtures that several test files share."""
import io
import subprocess
import tarfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FIRST_ROUND = ("c10b25c", "results/b9d0e28/records")  # the last commit whose tree holds the first round's records


@pytest.fixture(scope="session")
def first_round_records(tmp_path_factory) -> Path:
    """The folder of the first round's 56 grid records (the bounded dual with b = 1, trained by commit b9d0e28), taken
    from git history, as the tree no longer holds them; skipped in a clone without that history."""
    commit, folder = FIRST_ROUND
    out = tmp_path_factory.mktemp("first-round")
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", commit, folder], capture_output=True)
    if archive.returncode != 0:
        pytest.skip(f"this clone has no commit {commit}, whose tree holds {folder}")
    with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
        tar.extractall(out, filter="data")
    return out / folder
