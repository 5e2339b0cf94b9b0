"""The result store: one compressed ``.npz`` per run, content-addressed by its cache key.

Files live at ``<cache>/<key[:2]>/<key>.npz``. A run is written to a temporary file in the
same folder and moved into place with ``os.replace``, so a reader sees either nothing or
a whole file, and two processes writing the same run cannot corrupt it. A file that
cannot be read back whole (truncated, bit-flipped, wrong key) is reported as corrupt and
recomputed, never trusted.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from sensecost.agents.run import RunResult

DEFAULT_CACHE = Path(".sensecost/cache")


class CorruptRun(Exception):
    """A cache file that exists but cannot be trusted."""


def path_for(cache: Path, key: str) -> Path:
    return Path(cache) / key[:2] / f"{key}.npz"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def save_run(cache: Path, key: str, result: RunResult, meta: dict) -> Path:
    """Atomically write ``result`` under ``key``; ``meta`` (JSON data) is stored beside it."""
    target = path_for(cache, key)
    target.parent.mkdir(parents=True, exist_ok=True)
    arrays = result.to_arrays()
    meta = {**meta, "key": key, "kernel_seconds": result.kernel_seconds}
    arrays["meta"] = np.array(json.dumps(meta, sort_keys=True))
    fd, tmp = tempfile.mkstemp(
        dir=target.parent, prefix=f".{key[:12]}.{os.getpid()}.", suffix=".tmp"
    )
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; cached runs are ordinary files
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def load_run(cache: Path, key: str) -> tuple[RunResult, dict]:
    """(result, meta) of a stored run.

    Raises:
        FileNotFoundError: the run is not stored.
        CorruptRun: the file exists but is unreadable, incomplete or for another key.
    """
    path = path_for(cache, key)
    if not path.exists():
        raise FileNotFoundError(path)
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}  # reads (and CRC-checks) all
        meta = json.loads(str(arrays.pop("meta")))
        result = RunResult.from_arrays(arrays, float(meta.get("kernel_seconds", 0.0)))
    except Exception as exc:
        # Damaged bytes surface as many types (BadZipFile, zlib.error, NotImplementedError
        # for a garbled compression method, tokenize.TokenError from a garbled .npy
        # header, ...): whatever stops a file from being read back whole makes it corrupt.
        raise CorruptRun(f"{path}: {type(exc).__name__}: {exc}") from None
    if meta.get("key") != key:
        raise CorruptRun(f"{path}: holds run {meta.get('key')!r}, not {key!r}")
    return result, meta


def is_stored(cache: Path, key: str) -> bool:
    return path_for(cache, key).exists()


def clean_stale_temporaries(cache: Path) -> int:
    """Remove temporary files left by processes that no longer run; returns how many."""
    removed = 0
    cache = Path(cache)
    if not cache.exists():
        return 0
    for tmp in cache.glob("*/.*.tmp"):
        try:
            pid = int(tmp.name.split(".")[2])
        except (IndexError, ValueError):
            pid = -1
        if pid <= 0 or not _pid_alive(pid):
            tmp.unlink(missing_ok=True)
            removed += 1
    return removed
