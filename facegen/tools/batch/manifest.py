"""``OUT_DIR/manifest.csv``: reading it, its single writer, the lock on ``OUT_DIR``."""

from __future__ import annotations

import contextlib
import csv
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from facegen.errors import FaceGenError

MANIFEST_NAME = "manifest.csv"
LOCK_NAME = ".facegen-batch.lock"
#: Columns of the manifest, in order. Times are seconds; ``analyze_s`` is the shared analysis
#: of the input (the same on every row of that input).
MANIFEST_FIELDS: tuple[str, ...] = (
    "input", "expression", "output", "status", "error", "load_s", "analyze_s", "generate_s",
    "save_s", "total_s", "intensity", "settings", "input_sig", "worker", "finished")
STATUSES = ("ok", "failed", "skipped")


# --- the manifest --------------------------------------------------------------------------

def read_manifest(path: str | os.PathLike) -> dict[tuple[str, str], dict[str, str]]:
    """The last row of every (input, expression) in a manifest; rows torn by a kill (wrong
    number of fields, unknown status) are dropped. A missing file gives ``{}``."""
    path = Path(path)
    rows: dict[tuple[str, str], dict[str, str]] = {}
    try:
        with open(path, encoding="utf-8", newline="", errors="surrogateescape") as fh:
            text = fh.read()
    except FileNotFoundError:
        return rows
    except OSError as exc:
        raise FaceGenError(f"cannot read the manifest {path}: {exc.strerror or exc}") from None
    reader = csv.reader(text.splitlines(keepends=True))
    header = next(reader, None)
    if header is None:
        return rows
    if "input" not in header or "status" not in header:
        raise FaceGenError(f"{path} is not a facegen batch manifest; use another OUT_DIR")
    for values in reader:
        if len(values) != len(header):
            continue
        row = dict(zip(header, values, strict=True))
        if row.get("status") not in STATUSES:
            continue
        rows[row["input"], row.get("expression", "")] = {k: row.get(k, "")
                                                         for k in MANIFEST_FIELDS}
    return rows


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):  # not every platform can open a folder
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


class ManifestWriter:
    """The single writer of ``OUT_DIR/manifest.csv`` (only the driving process writes it)."""

    def __init__(self, path: Path):
        self.path = path
        self.rows = read_manifest(path)
        self._fh = None

    def rewrite(self) -> None:
        """Atomically replace the file by one row per (input, expression)."""
        self.close()
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".part",
                                   dir=self.path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8", newline="",
                           errors="surrogateescape") as fh:
                w = csv.DictWriter(fh, MANIFEST_FIELDS, lineterminator="\n")
                w.writeheader()
                for key in sorted(self.rows):
                    w.writerow(self.rows[key])
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        _fsync_dir(self.path.parent)

    def append(self, rows: Iterable[dict[str, Any]]) -> None:
        if self._fh is None:
            self._fh = open(self.path, "a", encoding="utf-8", newline="",
                            errors="surrogateescape")
            self._writer = csv.DictWriter(self._fh, MANIFEST_FIELDS, lineterminator="\n")
        for row in rows:
            row = {k: row.get(k, "") for k in MANIFEST_FIELDS}
            self._writer.writerow(row)
            self.rows[row["input"], row["expression"]] = row
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


@contextlib.contextmanager
def lock_out_dir(out_dir: Path):
    """One batch at a time per OUT_DIR (released by the OS if the process is killed)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no advisory lock
        yield
        return
    fd = os.open(out_dir / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FaceGenError(f"another facegen batch is writing to {out_dir}; wait for it "
                               "to finish or use another OUT_DIR") from None
        except OSError:  # a file system without locks (some network mounts): go on unlocked
            pass
        yield
    finally:
        os.close(fd)


def remove_stale_temporaries(out_dir: Path) -> int:
    """Delete the ``.<name>.<random>.part`` files a killed run left (we hold the lock)."""
    n = 0
    for p in out_dir.glob(".*.part"):
        if p.is_file() and not p.is_symlink():
            with contextlib.suppress(OSError):
                p.unlink()
                n += 1
    return n
