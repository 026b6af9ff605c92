"""Fixtures that several test files share."""
import io
import subprocess
import tarfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FIRST_ROUND = ("c10b25c", "results/b9d0e28/records")  # the last commit whose tree holds the first round's records
PID = ("7660457", "results/61d6c33/records")  # the last commit whose tree holds the PID learner's records


def from_history(tmp_path_factory, commit: str, folder: str) -> Path:
    """`folder` as commit `commit`'s tree holds it, extracted with git archive; skipped in a clone without it."""
    out = tmp_path_factory.mktemp(folder.replace("/", "-"))
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", commit, folder], capture_output=True)
    if archive.returncode != 0:
        pytest.skip(f"this clone has no commit {commit}, whose tree holds {folder}")
    with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
        tar.extractall(out, filter="data")
    return out / folder


@pytest.fixture(scope="session")
def first_round_records(tmp_path_factory) -> Path:
    """The folder of the first round's 56 grid records (the bounded dual with b = 1, trained by commit b9d0e28), taken
    from git history, as the tree no longer holds them."""
    return from_history(tmp_path_factory, *FIRST_ROUND)


@pytest.fixture(scope="session")
def pid_records(tmp_path_factory) -> Path:
    """The PID learner's grid records (commit 61d6c33), taken from git history, so that the tests comparing with them
    do not depend on the folder staying in the tree."""
    return from_history(tmp_path_factory, *PID)
