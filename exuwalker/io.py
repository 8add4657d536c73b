"""File input and output: atomic result files (write a temporary file in the same folder, then
rename) and safe YAML input (one-line errors, no aliases, no duplicate keys)."""
from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path

import numpy as np
import yaml

__all__ = ["atomic_write_text", "write_json", "save_npz", "save_csv", "write_csv", "load_yaml", "parse_yaml", "read_yaml_text", "MAX_YAML_BYTES",
           "check_writable_folder"]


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
    except BaseException as err:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(err, OSError) and not err.filename:     # name the file (disk full, size limit)
            raise OSError(err.errno, err.strerror, str(path)) from err
        raise
    return path


def check_writable_folder(folder, error=ValueError, what: str = "this folder") -> Path:
    """Create ``folder`` if needed and prove that files can be written into it (before any
    work); else raise ``error`` with one line ``<folder>: cannot write <what> (<reason>)``."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise error(f"{folder}: exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".write-test.", suffix=".tmp")
        os.close(fd)
        os.unlink(tmp)
    except OSError as err:
        raise error(f"{folder}: cannot write {what} ({err.strerror or err})") from None
    return folder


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


# ----------------------------------------------------------------------------- YAML input
# ----------------------------------------------------------------------------- YAML input
#: largest YAML file read [bytes]; the model and study files shipped are < 2 KB
MAX_YAML_BYTES = 1_000_000


class _YamlInputError(yaml.YAMLError):
    """A rule of the safe loader broken; ``str()`` is the one-line message."""


class _SafeLoader(yaml.SafeLoader):
    """PyYAML's SafeLoader without aliases (no alias bombs), with duplicate keys refused (no
    silent last-one-wins), merge keys ``<<`` refused (without aliases they only hide which
    value wins) and YAML 1.2 floats (``1e-9`` is a number)."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            ev = self.peek_event()
            raise _YamlInputError(f"line {ev.start_mark.line + 1}: YAML aliases are not allowed, got *{ev.anchor}")
        return super().compose_node(parent, index)

    def construct_document(self, node):
        _check_duplicate_keys(node, [])
        return super().construct_document(node)


# YAML 1.2 floats without a dot or with an unsigned exponent (1e3, 2.5e-4, 1E+9); YAML 1.1 reads them as strings
_SafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789"))


def _check_duplicate_keys(node, path) -> None:
    """Refuse a mapping with the same key twice (PyYAML keeps the last one silently)."""
    if isinstance(node, yaml.MappingNode):
        seen = {}
        for k, v in node.value:
            key = k.value if isinstance(k, yaml.ScalarNode) else None
            if k.tag == "tag:yaml.org,2002:merge":
                where = ".".join(path) or "the top level"
                raise _YamlInputError(f"line {k.start_mark.line + 1}: YAML merge keys are not supported, got "
                                      f"'<<' in {where} (write the keys out)")
            if key is not None:
                if key in seen:
                    name = ".".join(path + [key])
                    raise _YamlInputError(f"line {k.start_mark.line + 1}: duplicate key {name} "
                                          f"(first on line {seen[key]})")
                seen[key] = k.start_mark.line + 1
            _check_duplicate_keys(v, path + [str(key)])
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            _check_duplicate_keys(v, path + [str(i)])


def parse_yaml(text: str, where, error=ValueError):
    """Parse YAML text with the safe loader (no aliases, no duplicate keys, no Python tags);
    any problem raises ``error`` with one line ``"<where>: line N: ..."``."""
    if len(text) > MAX_YAML_BYTES:
        raise error(f"{where}: file too large ({len(text)} characters, at most {MAX_YAML_BYTES})")
    try:
        return yaml.load(text, Loader=_SafeLoader)  # noqa: S506 - _SafeLoader is a SafeLoader
    except _YamlInputError as err:
        raise error(f"{where}: {err}") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f" line {mark.line + 1}" if mark else ""
        what = " ".join(str(getattr(err, "problem", None) or err).split())
        raise error(f"{where}:{line} invalid YAML ({what})") from None
    except RecursionError:
        raise error(f"{where}: invalid YAML (nested too deeply)") from None


def read_yaml_text(path, error=ValueError) -> str:
    """The text of a UTF-8 file of at most MAX_YAML_BYTES; else ``error`` in one line."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise error(f"{path}: file too large ({size} bytes, at most {MAX_YAML_BYTES})")
        raw = path.read_bytes()
    except OSError as err:
        raise error(f"{path}: cannot read ({err.strerror})") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = raw[:err.start].count(b"\n") + 1
        raise error(f"{path}: not UTF-8 text (byte 0x{raw[err.start]:02x} at offset {err.start}, "
                    f"line {line})") from None


def load_yaml(path, error=ValueError):
    """Read a YAML input file safely: returns (text, data); every problem (unreadable, too
    large, not UTF-8, invalid YAML, duplicate keys, aliases) raises ``error`` in one line."""
    text = read_yaml_text(path, error)
    return text, parse_yaml(text, path, error)


def _cell(v):
    if isinstance(v, np.generic):
        v = v.item()
    if v is None:
        return ""
    return repr(v) if isinstance(v, float) else v


def write_csv(path, header, rows) -> Path:
    """Write a CSV table of mixed values atomically (csv module quoting; None -> empty cell,
    floats with full precision)."""
    import csv
    import io as _io
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([_cell(v) for v in r])
    return atomic_write_text(path, buf.getvalue())
