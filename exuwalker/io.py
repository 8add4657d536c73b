"""Atomic result files: write to a temporary file in the same folder, then rename."""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["atomic_write_text", "write_json", "save_npz", "save_csv"]


def _atomic(path, write, suffix=""):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix + ".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    """Write text atomically."""
    return _atomic(path, lambda f: f.write(text.encode()))


def write_json(path, obj) -> Path:
    """Write a JSON document atomically."""
    return atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False, default=_default) + "\n")


def _default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def save_npz(path, **arrays) -> Path:
    """Write a compressed .npz atomically."""
    return _atomic(path, lambda f: np.savez_compressed(f, **arrays))


def save_csv(path, header, rows) -> Path:
    """Write a CSV table atomically (header: list of names, rows: 2-D array)."""
    def w(f):
        f.write((",".join(header) + "\n").encode())
        np.savetxt(f, np.asarray(rows), delimiter=",", fmt="%.10g")
    return _atomic(path, w)
