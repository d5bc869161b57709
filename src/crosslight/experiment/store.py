"""The results folder: its layout, the run record, atomic writes and the folder lock.

One module owns ``DIR/``: every other module asks it for paths, writes through
:func:`atomic_write_text` / :func:`atomic_path` (a temporary file in the same folder, then
``os.replace``: a reader, a crash or a full disk never leaves half a file under the final
name) and reads a run's ``run.json`` through :func:`read_record`, which validates it.

A run folder is trusted (resumed, summarised, reported) only when :func:`check_run` finds
nothing wrong: ``run.json`` parses as a :class:`RunRecord` of the current
:data:`SCHEMA_VERSION`, says ``status: done``, names the folder's run id, and every file it
lists has the size and SHA-256 it had when the run finished. A training folder is checked
the same way (:func:`check_training`).

:func:`locked` takes an exclusive ``flock`` on ``DIR/.crosslight.lock``: two crosslight
processes never write one results folder; the second gets a one-line error.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from crosslight.errors import CrosslightError
from crosslight.files import give_default_mode
from crosslight.sim import simulation

if TYPE_CHECKING:
    import pandas as pd

# --- layout ---------------------------------------------------------------------------------

RUNS_DIR: Final = "runs"
TRAINING_DIR: Final = "training"  # training runs' folders, beside "runs"
FAILED_DIR: Final = "failed"  # one traceback file per failed run, for debugging
FIGURES_DIR: Final = "figures"
SUMMARY_CSV: Final = "summary.csv"
REPORT_MD: Final = "report.md"
REPORT_HTML: Final = "report.html"
LOCK_FILE: Final = ".crosslight.lock"

RUN_JSON: Final = "run.json"
TRAIN_JSON: Final = "train.json"
TRIPINFO_XML: Final = simulation.TRIPINFO_XML  # SUMO's, named where SUMO is started
STATISTICS_XML: Final = simulation.STATISTICS_XML
COLLISIONS_XML: Final = simulation.COLLISIONS_XML
NOISE_XML: Final = "noise.xml"
DETECTORS_XML: Final = "detectors.xml"
TIMESERIES_PARQUET: Final = "timeseries.parquet"
TRAINING_CSV: Final = "training.csv"
POLICY_NPZ: Final = "policy.npz"
PARTIAL_SUFFIX: Final = ".partial"  # a run being written; renamed into place when complete

# Files without which a finished run cannot be measured (metrics.compute_run_metrics).
RUN_REQUIRED: Final[tuple[str, ...]] = (TRIPINFO_XML, STATISTICS_XML, TIMESERIES_PARQUET)
TRAINING_REQUIRED: Final[tuple[str, ...]] = (POLICY_NPZ, TRAINING_CSV)

# 2: content-hashed run ids, file digests and this field (version 1 had none of them).
SCHEMA_VERSION: Final = 2


def runs_dir(results: Path) -> Path:
    return results / RUNS_DIR


def run_folder(results: Path, run_id: str) -> Path:
    return results / RUNS_DIR / run_id


def partial_run_folder(results: Path, run_id: str) -> Path:
    """Where a run is written until it is complete (then renamed to :func:`run_folder`)."""
    return results / RUNS_DIR / (run_id + PARTIAL_SUFFIX)


def training_folder(results: Path, run_id: str) -> Path:
    return results / TRAINING_DIR / run_id


def failed_log(results: Path, run_id: str) -> Path:
    return results / FAILED_DIR / f"{run_id}.txt"


# --- atomic writes --------------------------------------------------------------------------

_TMP: Final = ".tmp"  # in the name of every temporary file (never a result)


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically.

    On any error (a full disk included) the temporary file is removed and ``path`` keeps its
    previous content."""
    path.parent.mkdir(parents=True, exist_ok=True)
    # the final suffix kept last: writers that add a missing one (numpy's .npz) keep the name
    handle, name = tempfile.mkstemp(
        prefix=f".{path.stem}.", suffix=f"{_TMP}{path.suffix}", dir=path.parent
    )
    os.close(handle)
    tmp = Path(name)
    try:
        yield tmp
        give_default_mode(tmp, path)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` (UTF-8) atomically; return ``path``."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def atomic_write_json(path: Path, data: Mapping[str, Any]) -> Path:
    return atomic_write_text(path, json.dumps(data, indent=2, default=str))


# --- the run record -------------------------------------------------------------------------


class FileDigest(BaseModel):
    """Size and SHA-256 of one file of a finished run, taken when it finished."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    size: int = Field(ge=0)
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")


class RunRecord(BaseModel):
    """``run.json`` of a finished run (README, "Outputs"). Fields beyond these (the shield
    audit, timings, controller statistics) are kept as they are."""

    model_config = ConfigDict(extra="allow", frozen=True)

    schema_version: Literal[2]
    run_id: str = Field(min_length=1)
    status: Literal["done"]
    scenario: str
    controller: str
    ped_rate: str
    seed: int = Field(ge=0)
    duration_s: int = Field(gt=0)
    train_days: int = Field(ge=0)
    begin_s: float = 0.0
    settings: dict[str, Any] = Field(default_factory=dict)
    versions: dict[str, str] = Field(default_factory=dict)
    identity: dict[str, Any] = Field(default_factory=dict)
    files: dict[str, FileDigest] = Field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """Every field, the extra ones included, as plain JSON values."""
        return self.model_dump(mode="json")


class TrainingRecord(BaseModel):
    """``train.json`` of a finished training run."""

    model_config = ConfigDict(extra="allow", frozen=True)

    schema_version: Literal[2]
    run_id: str = Field(min_length=1)
    status: Literal["done"]
    controller: str
    train_days: int = Field(ge=1)
    files: dict[str, FileDigest] = Field(default_factory=dict)


def file_digest(path: Path) -> FileDigest:
    sha = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            sha.update(block)
    return FileDigest(size=path.stat().st_size, sha256=sha.hexdigest())


def folder_digests(folder: Path, skip: str) -> dict[str, FileDigest]:
    """Digests of every file directly in ``folder`` but ``skip`` (the record itself)."""
    return {
        p.name: file_digest(p)
        for p in sorted(folder.iterdir())
        if p.is_file() and p.name != skip and _TMP not in p.name
    }


def write_record(folder: Path, data: Mapping[str, Any], name: str = RUN_JSON) -> Path:
    """Complete ``data`` with the schema version and the digests of the folder's files, check
    it against its model and write it atomically as ``folder/name`` (run.json or train.json)."""
    record = {**data, "schema_version": SCHEMA_VERSION}
    record["files"] = {k: v.model_dump() for k, v in folder_digests(folder, name).items()}
    model = RunRecord if name == RUN_JSON else TrainingRecord
    model.model_validate(record)  # a writer's mistake fails here, not in the next reader
    return atomic_write_json(folder / name, record)


def _load(path: Path, model: type[BaseModel], fix: str) -> BaseModel:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CrosslightError(f"{path} is missing; {fix}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CrosslightError(f"{path} is unreadable ({exc}); {fix}") from None
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise CrosslightError(f"{path} is not valid JSON ({exc}); {fix}") from None
    if not isinstance(data, dict):
        raise CrosslightError(f"{path} is not a JSON object; {fix}")
    if data.get("schema_version") != SCHEMA_VERSION:
        found = data.get("schema_version", "none")
        raise CrosslightError(
            f"{path} has schema version {found}, this crosslight writes {SCHEMA_VERSION}: "
            f"it was written by another version; {fix}"
        )
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "(top level)"
        raise CrosslightError(f"{path}: {where}: {first['msg']}; {fix}") from None


_RERUN: Final = "delete the folder or rerun the same command to redo the run"


def read_record(folder: Path) -> RunRecord:
    """The validated ``run.json`` of ``folder``; a :class:`CrosslightError` naming the file
    and the fix if it is missing, malformed, unfinished or of another schema version."""
    record = _load(folder / RUN_JSON, RunRecord, _RERUN)
    assert isinstance(record, RunRecord)
    return record


def read_training_record(folder: Path) -> TrainingRecord:
    record = _load(folder / TRAIN_JSON, TrainingRecord, _RERUN)
    assert isinstance(record, TrainingRecord)
    return record


def _damage(folder: Path, files: Mapping[str, FileDigest], required: tuple[str, ...]) -> str:
    for name in required:
        if name not in files:
            return f"its record lists no {name}"
    for name, want in files.items():
        path = folder / name
        try:
            got = file_digest(path)
        except FileNotFoundError:
            return f"{name} is missing"
        except OSError as exc:
            return f"{name} is unreadable ({exc.strerror})"
        if got != want:
            return f"{name} changed since the run finished ({got.size} bytes, was {want.size})"
    return ""


def check_run(folder: Path, run_id: str | None = None) -> str:
    """Why the run folder cannot be trusted ("" if it can): see the module docstring."""
    if not folder.is_dir():
        return "not run yet"
    return _check(folder, run_id, read_record, RUN_REQUIRED)


def check_training(folder: Path, run_id: str | None = None) -> str:
    """Why the training folder cannot be trusted ("" if it can)."""
    if not (folder / TRAIN_JSON).is_file():
        return "not trained yet"
    return _check(folder, run_id, read_training_record, TRAINING_REQUIRED)


def _check(
    folder: Path,
    run_id: str | None,
    read: Callable[[Path], RunRecord | TrainingRecord],
    required: tuple[str, ...],
) -> str:
    try:
        record = read(folder)
    except CrosslightError as exc:
        return str(exc).split("; ")[0]
    if run_id is not None and record.run_id != run_id:
        return f"its record belongs to {record.run_id}"
    return _damage(folder, record.files, required)


def finished_runs(results: Path) -> list[Path]:
    """Every trusted run folder under ``results/runs``, sorted by name."""
    folder = runs_dir(results)
    if not folder.is_dir():
        return []
    return sorted(
        p
        for p in folder.iterdir()
        if p.is_dir() and not p.name.endswith(PARTIAL_SUFFIX) and not check_run(p, p.name)
    )


def local_files() -> Any:
    """pyarrow's local file system, given with every Parquet path (:func:`local_path`)."""
    from pyarrow import fs

    return fs.LocalFileSystem()


def local_path(path: Path) -> str:
    """``path`` as pyarrow is given it: absolute, with :func:`local_files`. Left to guess,
    pyarrow reads a relative path with a ':' (``results:v2/...``) as a URI of an unknown
    file system. (Open Python files instead are read by pyarrow's I/O threads, which then
    need the interpreter at its exit: "terminate called" when two runs shared the cores.)"""
    return os.path.abspath(path)


def read_parquet(path: Path, columns: list[str]) -> pd.DataFrame:
    """``columns`` of a stored Parquet file; one error line naming the file if it is not a
    readable Parquet file with those columns."""
    import pandas as pd

    try:
        return pd.read_parquet(local_path(path), columns=columns, filesystem=local_files())
    except Exception as exc:  # pyarrow raises several unrelated types for a damaged file
        raise _unreadable_parquet(path, columns, exc) from None


def _unreadable_parquet(path: Path, columns: list[str], exc: Exception) -> CrosslightError:
    reason = " ".join(str(exc).split())[:120]
    return CrosslightError(
        f"{path} is not a readable Parquet file with columns {', '.join(columns)} "
        f"({reason}); rerun the run"
    )


def sum_parquet_columns(path: Path, columns: list[str]) -> list[int]:
    """The sum of each integer column of a stored Parquet file, with pyarrow alone (the calls
    used here do not import pandas; ``pa.array``, ``read_table`` and ``to_numpy`` do), so
    ``crosslight run`` never loads pandas; the error line of :func:`read_parquet` otherwise.
    The sums are taken by numpy on the columns' buffers: ``pyarrow.compute`` alone costs
    ``run`` ~0.05 s to import."""
    import numpy as np
    import pyarrow.parquet as pq

    def column_sum(name: str) -> int:
        total = 0
        for chunk in table.column(name).chunks:
            if chunk.null_count:
                raise ValueError(f"column {name} has missing values")
            kind = _INT_TYPES[str(chunk.type)]  # KeyError: not an integer column
            values = np.frombuffer(chunk.buffers()[1], dtype=kind)
            total += int(values[chunk.offset : chunk.offset + len(chunk)].sum(dtype=np.int64))
        return total

    try:
        source = pq.ParquetFile(local_path(path), filesystem=local_files())
        table = source.read(columns, use_pandas_metadata=False)
        return [column_sum(name) for name in columns]
    except Exception as exc:  # pyarrow raises several unrelated types for a damaged file
        raise _unreadable_parquet(path, columns, exc) from None


_INT_TYPES = {"int8": "i1", "int16": "i2", "int32": "i4", "int64": "i8"}


# --- checks before work starts --------------------------------------------------------------


def ensure_writable_folder(path: Path, option: str = "--out") -> Path:
    """Create ``path`` (and its parents) if needed and check a file can be written in it;
    a :class:`CrosslightError` naming ``option`` otherwise. Existing content is untouched."""
    if path.exists() and not path.is_dir():
        raise CrosslightError(f"{option} {path} is a file, not a folder: give a folder path")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CrosslightError(
            f"{option} {path} cannot be created ({exc.strerror}): give a writable folder"
        ) from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise CrosslightError(f"{option} {path} is not writable: give a writable folder")
    return path


def check_writable_folder(path: Path, option: str = "--out") -> Path:
    """Check that ``path`` is, or can be created as, a writable folder, creating nothing."""
    if path.exists() and not path.is_dir():
        raise CrosslightError(f"{option} {path} is a file, not a folder: give a folder path")
    existing = path.absolute()
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise CrosslightError(f"{option} {path}: {existing} is a file, not a folder: fix the path")
    if not os.access(existing, os.W_OK | os.X_OK):
        here = existing == path.absolute()
        what = "is not writable" if here else f"cannot be created in {existing}"
        raise CrosslightError(f"{option} {path} {what}: give a writable folder")
    return path


def ensure_writable_file(path: Path, option: str) -> Path:
    """Check that ``path`` can be written (its folder exists and is writable, it is not a
    folder) without creating or changing it."""
    if path.is_dir():
        raise CrosslightError(f"{option} {path} is a folder: give a file path")
    parent = path.parent if str(path.parent) else Path()
    if not parent.is_dir():
        raise CrosslightError(f"{option} {path}: folder {parent} does not exist: create it first")
    if not os.access(parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise CrosslightError(f"{option} {path} is not writable: give a writable path")
    return path


# --- the lock -------------------------------------------------------------------------------


@contextlib.contextmanager
def locked(results: Path) -> Iterator[Path]:
    """Hold the results folder's lock (created if needed) for the ``with`` block.

    The lock is ``flock`` on ``results/.crosslight.lock``: the kernel drops it when the
    holder exits, even after ``kill -9``, so a stale lock never blocks the next run. A
    folder the block created and left empty (its work failed before writing anything, e.g.
    a network without traffic lights) is removed again with its lock file."""
    created = not results.exists()
    ensure_writable_folder(results)
    path = results / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise CrosslightError(f"cannot open the lock {path} ({exc.strerror})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            raise CrosslightError(
                f"results folder {results} is in use by another crosslight process: wait "
                "for it to finish or give another --out"
            ) from None
        yield results
    finally:
        if created:
            _remove_if_unfilled(results, path)
        os.close(fd)  # closing the descriptor releases the lock


def _remove_if_unfilled(folder: Path, lock: Path) -> None:
    """Remove ``folder`` if it holds nothing but ``lock`` and empty folders (the lock file
    unlinked while still held: no second holder can share it)."""
    try:
        entries = list(folder.rglob("*"))
        if any(p != lock and not p.is_dir() for p in entries):
            return
        for sub in sorted((p for p in entries if p.is_dir()), key=lambda p: -len(p.parts)):
            sub.rmdir()  # empty, deepest first; fails (and stops) if something appeared
        lock.unlink()
        folder.rmdir()
    except OSError:
        return
