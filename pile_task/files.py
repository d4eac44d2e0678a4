"""Small file helpers every floor uses: atomic writes, content hashes, the package version.

One copy of each, here on the ground floor, where the robot model, the object cache, the
model files, the datasets and the run records all reach it without importing anything heavy.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

__all__ = ["write_atomic", "sha256_hex", "file_sha256", "package_version"]


def write_atomic(path: str | os.PathLike, data: bytes | str, skip_unchanged: bool = False,
                 fsync: bool = True) -> None:
    """Write ``data`` (bytes, or text as UTF-8) to ``path`` through a temporary file in the
    same folder, so that a reader never sees half a file; ``skip_unchanged``: leave a file
    that already holds exactly this content alone (its time stamp too); ``fsync``: flush the
    bytes to the disk before the rename, so that a crash of the machine (not only of the
    process) leaves the old file or the new one.

    The temporary file is ``.NAME.XXXX.tmp``: no pattern on the file's own suffix (a run's
    ``*.jsonl``, ``*.json``) picks up one left behind by a killed process."""
    path = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    if skip_unchanged and path.is_file() and path.read_bytes() == raw:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        # mkstemp makes the file private (0600); a run's files are as readable as any other
        # the process writes: the old file's mode, or the umask's
        os.chmod(tmp, path.stat().st_mode & 0o7777 if path.exists() else 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
            if fsync:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _umask() -> int:
    """The process's umask, read without setting it (os.umask would change it for every
    thread for a moment)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


def sha256_hex(data: bytes) -> str:
    """SHA-256 hex digest of ``data``."""
    return hashlib.sha256(data).hexdigest()


def file_sha256(path: str | os.PathLike | None) -> str | None:
    """SHA-256 of a file's bytes; None for no path or a missing file (which fails later with
    its own error where it is read)."""
    if path is None or not Path(path).is_file():
        return None
    return sha256_hex(Path(path).read_bytes())


def package_version() -> str:
    """Installed version of ``pile-task``, or ``"unknown"`` when it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pile-task")
    except PackageNotFoundError:
        return "unknown"
