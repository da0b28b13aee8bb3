"""Files of a run: atomic writes, the JSONL metrics log, checkpoints, optional TensorBoard.

Every results file and checkpoint is written to a temporary file in the same directory
and moved into place with ``os.replace``, so a killed run leaves either the old file or
the new one, never half of one. The files get the permissions a plain ``open(path, "w")``
of a new file would give them (0666 less the umask: 0644 under the usual umask 022).

Faults a long run meets get errors that name the file: a full disk (or a quota, or a file-size
limit) during a write is a ``RunWriteError`` and leaves the file as it was; a truncated or
corrupt checkpoint or model file is a ``RunFileError`` (the zip checksums torch writes are
verified before anything is unpickled: ``torch.load`` itself does not check them and would load
flipped bits silently); one that holds anything but tensors and plain data is an
``UnsafeRunFileError`` and runs no code.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import io
import json
import os
import re
import secrets
import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

#: File names inside a run directory.
CONFIG_FILE = "config.json"
METRICS_FILE = "metrics.jsonl"
CHECKPOINT_FILE = "checkpoint.pt"
#: The checkpoint before the last one, kept so that a resume can fall back to it.
CHECKPOINT_PREV_FILE = "checkpoint.prev.pt"
MODEL_FILE = "model.pt"
BEST_MODEL_FILE = "best.pt"
BEST_JSON = "best.json"
EVAL_JSON = "eval.json"
EVAL_CSV = "eval.csv"
FIGURES_DIR = "figures"


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, previous: str | os.PathLike | None = None) -> None:
    """Writes ``data`` to ``path`` through a temporary file and ``os.replace``.

    The file gets the mode a plain ``open()`` of a new file gives under the current umask. With
    ``previous``, the file that ``path`` held (if any) becomes ``previous`` once the new content
    is safely on disk, so that at every moment one complete version is under one of the two
    names. A full disk, a quota or a file-size limit raises ``RunWriteError`` naming ``path``;
    the file keeps its old content and no temporary file is left.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = _create_temp_file(path)
    except OSError as error:
        raise _write_error(path, error) from error
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        # The complete new file exists: the old one moves aside (a rename needs no space), then the new one in.
        if previous is not None and path.exists():
            os.replace(path, previous)
        os.replace(tmp, path)
    except BaseException as error:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(error, OSError):
            raise _write_error(path, error) from error
        raise


#: errno values that mean "the disk cannot take this write", with the words of the error message.
_NO_ROOM = {
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large (a file-size limit is reached)",
}


def _write_error(path: Path, error: OSError) -> OSError:
    """The error to raise for a failed write of ``path``: a RunWriteError for a full disk, else ``error``."""
    if error.errno not in _NO_ROOM:
        return error
    out = RunWriteError(
        f"{path}: {_NO_ROOM[error.errno]} while writing it "
        f"({errno.errorcode[error.errno]}); the file on disk is unchanged"
    )
    # errno only: OSError's str() would replace the message once filename is set.
    out.errno = error.errno
    return out


def _create_temp_file(path: Path) -> tuple[int, str]:
    """Creates a new, uniquely named temporary file beside ``path``; returns its descriptor and name.

    ``tempfile.mkstemp`` would create it with mode 0600; ``os.open`` with 0666 lets the kernel
    apply the umask (and a directory's default ACL) exactly as for ``open()``, with no
    process-wide ``os.umask`` call that other threads could race with.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    # A random name; on the rare clash with an existing file, draw another.
    for _ in range(100):
        tmp = str(path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"path: expected a free temporary name beside {str(path)!r}, got 100 clashes")


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Writes UTF-8 text atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """Writes ``obj`` as indented JSON atomically."""
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def atomic_write_csv(path: str | os.PathLike, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    """Writes a CSV file (header row, then rows) atomically."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    atomic_write_text(path, buffer.getvalue())


def atomic_torch_save(path: str | os.PathLike, obj: Any, *, previous: str | os.PathLike | None = None) -> None:
    """``torch.save`` into a temporary file, then ``os.replace`` onto ``path``.

    ``previous`` as in atomic_write_bytes.
    """
    import torch

    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue(), previous=previous)


#: The names atomic_write_bytes gives its temporary files (``.<target>.<12 hex digits>.tmp``).
_TEMP_NAME = re.compile(r"^\..+\.[0-9a-f]{12}\.tmp$")


def remove_stale_temporaries(run_dir: str | os.PathLike) -> list[Path]:
    """Deletes the temporary files that killed writers left in ``run_dir``; returns them.

    Only safe while holding the run's lock: no other process is writing into the directory then.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return []
    stale = [entry for entry in run_dir.iterdir() if _TEMP_NAME.match(entry.name) and entry.is_file()]
    for entry in stale:
        entry.unlink()
    return stale


def read_json(path: str | os.PathLike) -> Any:
    """Reads a JSON file; a truncated or corrupt one gets a RunFileError naming it."""
    with open(path, encoding="utf-8") as handle:
        try:
            return json.load(handle)
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise RunFileError(f"{path}: truncated or corrupt JSON ({error})") from None


class MetricsLog:
    """Appends one JSON object per line to ``metrics.jsonl`` (and to TensorBoard if asked).

    ``offset`` is the file size after the last complete line; a checkpoint stores it and
    a resumed run truncates the file back to it, so no line is written twice. ``digest`` is the
    SHA-256 of the file up to ``offset``; a checkpoint stores it too, so that a resume can tell
    whether the records it continues are the ones it wrote.
    """

    def __init__(self, run_dir: str | os.PathLike, *, offset: int | None = None, tensorboard: bool = False):
        self.path = Path(run_dir) / METRICS_FILE
        self.path.parent.mkdir(parents=True, exist_ok=True)
        mode = "r+b" if self.path.exists() else "w+b"
        self._handle = open(self.path, mode)
        offset = 0 if offset is None else offset
        size = self._handle.seek(0, os.SEEK_END)
        # Truncating to a larger offset would pad the file with NUL bytes: records are missing.
        if offset > size:
            self._handle.close()
            raise RunFileError(f"{self.path}: truncated, {size} bytes where the checkpoint expects {offset}")
        self._handle.truncate(offset)
        self._hash = _prefix_hash(self._handle, offset)
        self._handle.seek(0, os.SEEK_END)
        self._writer = _tensorboard_writer(Path(run_dir) / "tensorboard") if tensorboard else None

    @property
    def offset(self) -> int:
        """Bytes written so far (the end of the last complete line)."""
        return self._handle.tell()

    @property
    def digest(self) -> str:
        """SHA-256 (hex) of the file's bytes up to ``offset``."""
        return self._hash.hexdigest()

    def write(self, record: dict[str, Any], step: int | None = None) -> None:
        """Appends ``record`` as one line; numbers also go to TensorBoard under their key.

        A full disk raises RunWriteError; the line may then be partly written, beyond ``offset``,
        where a resume truncates it.
        """
        line = (json.dumps(record, sort_keys=True) + "\n").encode("utf-8")
        try:
            self._handle.write(line)
            self._handle.flush()
        except OSError as error:
            raise _write_error(self.path, error) from error
        self._hash.update(line)
        if self._writer is not None and step is not None:
            for key, value in record.items():
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    self._writer.add_scalar(key, value, step)

    def close(self) -> None:
        """Closes the log file (and the TensorBoard writer)."""
        self._handle.close()
        if self._writer is not None:
            self._writer.close()


def _prefix_hash(handle: Any, size: int) -> Any:
    """A SHA-256 object fed with the first ``size`` bytes of an open binary file."""
    digest = hashlib.sha256()
    handle.seek(0)
    left = size
    while left > 0:
        chunk = handle.read(min(left, 1 << 20))
        if not chunk:
            break
        digest.update(chunk)
        left -= len(chunk)
    return digest


def metrics_digest(run_dir: str | os.PathLike, offset: int) -> str | None:
    """SHA-256 (hex) of the first ``offset`` bytes of a run's metrics.jsonl; None when it is shorter."""
    path = Path(run_dir) / METRICS_FILE
    if not path.exists() or path.stat().st_size < offset:
        return None
    with open(path, "rb") as handle:
        return _prefix_hash(handle, offset).hexdigest()


def read_metrics(run_dir: str | os.PathLike) -> list[dict[str, Any]]:
    """Every record of a run's ``metrics.jsonl``."""
    path = Path(run_dir) / METRICS_FILE
    if not path.exists():
        return []
    records = []
    with open(path, encoding="utf-8") as handle:
        for number, line in enumerate(handle, 1):
            if not line.strip():
                continue
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError as error:
                raise RunFileError(f"{path}: line {number} is truncated or corrupt ({error})") from None
    return records


class RunFileError(ValueError):
    """A file of a run directory is missing, truncated, corrupt or unsafe to load; the message names it."""


class UnsafeRunFileError(RunFileError):
    """A checkpoint or model file holds objects other than tensors and plain data; it was not loaded."""


class RunWriteError(RunFileError, OSError):
    """A file of a run could not be written: the disk is full (or a quota or file-size limit is reached).

    The message names the file and says what happened; ``errno`` is the system's (ENOSPC, EDQUOT,
    EFBIG). The file keeps its previous content.
    """


def load_torch(path: str | os.PathLike) -> Any:
    """Reads a checkpoint or model file with ``torch.load(..., weights_only=True)``.

    Only tensors and plain data (dicts, lists, tuples, numbers, strings) load: a file that holds
    anything else (a pickled callable, say) is refused with UnsafeRunFileError and runs no code.
    A truncated or corrupt file gets a RunFileError naming it: the CRC-32 of every part of the
    archive is checked first, since ``torch.load`` does not check them and reads flipped bits as
    they are.
    """
    import pickle

    import torch

    path = Path(path)
    _check_archive(path)
    try:
        return torch.load(path, weights_only=True, map_location="cpu")
    except FileNotFoundError:
        raise
    except pickle.UnpicklingError as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise UnsafeRunFileError(
            f"{path}: refused to load, it holds objects other than tensors and plain data ({first})"
        ) from None
    except (RuntimeError, EOFError, OSError, ValueError, KeyError, AttributeError) as error:
        raise RunFileError(f"{path}: truncated or corrupt, cannot be read ({type(error).__name__}: {error})") from None


def _check_archive(path: Path) -> None:
    """Raises RunFileError naming ``path`` unless it is a zip archive whose every part matches its CRC-32."""
    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
    except FileNotFoundError:
        raise
    except (
        zipfile.BadZipFile,
        zipfile.LargeZipFile,
        OSError,
        EOFError,
        ValueError,
        KeyError,
        NotImplementedError,
        RuntimeError,
    ) as error:
        raise RunFileError(f"{path}: truncated or corrupt, cannot be read ({type(error).__name__}: {error})") from None
    if bad is not None:
        raise RunFileError(f"{path}: corrupt, its part {bad!r} does not match its checksum")


class RunLock:
    """An exclusive lock on a run directory (``.lock`` inside it), so that one process trains it at a time.

    ``flock`` locks die with their process, so a killed run never leaves a stale lock. The file
    holds the owner's pid for the error message of the process that is refused.
    """

    FILE = ".lock"

    def __init__(self, run_dir: str | os.PathLike):
        self.path = Path(run_dir) / self.FILE
        self._fd: int | None = None

    def acquire(self) -> None:
        """Takes the lock; RunLockedError if another process holds it."""
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            raise RunLockedError(
                f"run_dir: {str(self.path.parent)!r} is in use by another pcrl process "
                f"(pid {owner}); wait for it to finish or stop it"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        self._fd = fd

    def release(self) -> None:
        """Releases the lock (closing the file releases it)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()


class RunLockedError(RuntimeError):
    """Another process is training into the same run directory."""


def _tensorboard_writer(log_dir: Path) -> Any:
    """A TensorBoard SummaryWriter, or None when tensorboard is not installed."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(log_dir=str(log_dir))


__all__ = [
    "CONFIG_FILE",
    "METRICS_FILE",
    "CHECKPOINT_FILE",
    "CHECKPOINT_PREV_FILE",
    "MODEL_FILE",
    "BEST_MODEL_FILE",
    "BEST_JSON",
    "EVAL_JSON",
    "EVAL_CSV",
    "FIGURES_DIR",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_write_json",
    "atomic_write_csv",
    "atomic_torch_save",
    "remove_stale_temporaries",
    "read_json",
    "MetricsLog",
    "read_metrics",
    "metrics_digest",
    "RunFileError",
    "UnsafeRunFileError",
    "RunWriteError",
    "RunLockedError",
    "RunLock",
    "load_torch",
]
