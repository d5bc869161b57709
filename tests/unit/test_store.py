"""The results store: run records with digests, atomic writes, the folder lock, path checks."""

from __future__ import annotations

import errno
import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from crosslight.errors import CrosslightError
from crosslight.experiment import store


def _finished_run(folder: Path, run_id: str = "r1") -> Path:
    folder.mkdir(parents=True)
    for name in store.RUN_REQUIRED:
        (folder / name).write_text(f"content of {name}\n")
    record = {
        "run_id": run_id, "status": "done", "scenario": "grid", "controller": "fixed-4",
        "ped_rate": "high", "seed": 1, "duration_s": 60, "train_days": 0,
    }  # fmt: skip
    store.write_record(folder, record)
    return folder


def test_a_written_record_reads_back_with_schema_version_and_digests(tmp_path: Path) -> None:
    folder = _finished_run(tmp_path / "r1")
    record = store.read_record(folder)
    assert record.schema_version == store.SCHEMA_VERSION
    assert set(record.files) == set(store.RUN_REQUIRED)
    assert store.check_run(folder, "r1") == ""
    assert store.finished_runs(tmp_path.parent / tmp_path.name) == []  # not under runs/


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        (lambda f: (f / "tripinfo.xml").write_text("<trunc"), "tripinfo.xml changed"),
        (lambda f: (f / "statistics.xml").unlink(), "statistics.xml is missing"),
        (lambda f: (f / "run.json").write_text("{"), "not valid JSON"),
        (lambda f: (f / "run.json").write_text("[]"), "not a JSON object"),
        (
            lambda f: (f / "run.json").write_text(json.dumps({"status": "done"})),
            "schema version none",
        ),
        (
            lambda f: (f / "run.json").write_text(
                json.dumps({**json.loads((f / "run.json").read_text()), "seed": "x"})
            ),
            "seed",
        ),
        (
            lambda f: (f / "run.json").write_text(
                json.dumps({**json.loads((f / "run.json").read_text()), "status": "running"})
            ),
            "status",
        ),
    ],
)
def test_a_damaged_run_is_not_trusted(tmp_path: Path, damage: object, reason: str) -> None:
    folder = _finished_run(tmp_path / "r1")
    damage(folder)  # type: ignore[operator]
    assert reason in store.check_run(folder, "r1")


def test_a_record_of_another_run_is_not_trusted(tmp_path: Path) -> None:
    folder = _finished_run(tmp_path / "r1", run_id="other")
    assert "belongs to other" in store.check_run(folder, "r1")
    assert store.check_run(tmp_path / "missing") == "not run yet"


def test_read_record_names_the_file_and_the_fix(tmp_path: Path) -> None:
    folder = _finished_run(tmp_path / "r1")
    (folder / "run.json").write_text("garbage")
    with pytest.raises(CrosslightError, match=r"run\.json is not valid JSON.*redo the run"):
        store.read_record(folder)


def test_an_atomic_write_that_fails_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "report.html"
    target.write_text("the old report")
    original = Path.write_text

    def full_disk(self: Path, data: str, *args: object, **kwargs: object) -> int:
        original(self, data[:10], encoding="utf-8")  # half written, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(Path, "write_text", full_disk)
    with pytest.raises(OSError, match="No space"):
        store.atomic_write_text(target, "the new report, much longer")
    monkeypatch.undo()
    assert target.read_text() == "the old report"
    assert [p.name for p in tmp_path.iterdir()] == ["report.html"]  # no temporary left


def test_atomic_files_get_the_mode_of_an_ordinary_file(tmp_path: Path) -> None:
    """Not mkstemp's owner-only 0600: a shared results folder stays readable."""
    old = os.umask(0o022)
    try:
        fresh = store.atomic_write_text(tmp_path / "report.md", "x")
        assert stat.S_IMODE(fresh.stat().st_mode) == 0o644
        kept = tmp_path / "summary.csv"
        kept.write_text("a")
        kept.chmod(0o640)
        store.atomic_write_text(kept, "b")
        assert stat.S_IMODE(kept.stat().st_mode) == 0o640  # a replaced file keeps its mode
    finally:
        os.umask(old)


def test_the_lock_refuses_a_second_holder(tmp_path: Path) -> None:
    with (
        store.locked(tmp_path),
        pytest.raises(CrosslightError, match="in use by another"),
        store.locked(tmp_path),
    ):
        pass
    with store.locked(tmp_path):  # released: free again
        pass


def test_a_folder_the_lock_created_and_nothing_filled_is_removed(tmp_path: Path) -> None:
    fresh = tmp_path / "fresh"
    with pytest.raises(RuntimeError), store.locked(fresh):
        (fresh / "runs").mkdir()  # folders made for the work, nothing in them
        raise RuntimeError("the work failed before writing anything")
    assert not fresh.exists()
    with store.locked(fresh):  # written into: kept, with its lock file
        (fresh / "summary.csv").write_text("x")
    assert sorted(p.name for p in fresh.iterdir()) == [store.LOCK_FILE, "summary.csv"]
    given = tmp_path / "given"
    given.mkdir()
    with store.locked(given):  # the user's own (empty) folder: never removed
        pass
    assert given.is_dir()


def test_the_lock_is_released_when_its_holder_is_killed(tmp_path: Path) -> None:
    code = (
        "import sys, time; from pathlib import Path; from crosslight.experiment import store\n"
        "with store.locked(Path(sys.argv[1])):\n    print('held', flush=True); time.sleep(60)\n"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        with pytest.raises(CrosslightError, match="in use"), store.locked(tmp_path):
            pass
    finally:
        holder.kill()
        holder.wait()
        if holder.stdout is not None:
            holder.stdout.close()
    with store.locked(tmp_path):  # the kernel dropped the dead holder's lock
        pass


def test_path_checks(tmp_path: Path) -> None:
    a_file = tmp_path / "file"
    a_file.write_text("x")
    with pytest.raises(CrosslightError, match="is a file"):
        store.check_writable_folder(a_file)
    with pytest.raises(CrosslightError, match="is a file"):
        store.check_writable_folder(a_file / "sub")
    assert store.check_writable_folder(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checking creates nothing
    with pytest.raises(CrosslightError, match="is a folder"):
        store.ensure_writable_file(tmp_path, "--save-policy")
    with pytest.raises(CrosslightError, match="does not exist"):
        store.ensure_writable_file(tmp_path / "no" / "p.npz", "--save-policy")
