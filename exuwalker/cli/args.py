"""Argument types and paths of the command line: numbers in their ranges, model names, output
files and folders checked before any work (one line naming the flag and the value, exit 2)."""
from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path


from ..walker.params import ModelError, load_model, shipped_models_dir


SHIPPED_MODELS = shipped_models_dir()

#: file types the renderers write (matplotlib savefig for figures, Pillow for the animation)
FIGURE_TYPES = (".png", ".pdf", ".svg")

ANIMATION_TYPES = (".gif",)

# ----------------------------------------------------------------------------- argument types
def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (``--steps``, ``--workers``)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return v

def _finite(text: str, lo: float, hi: float, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (math.isfinite(v) and lo < v < hi):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return v

def slope_deg(text: str) -> float:
    """argparse type: a slope [deg], finite, -45 < slope < 45 (as in the model file)."""
    return _finite(text, -45.0, 45.0, "a number of degrees between -45 and 45")

def perturbation(text: str) -> float:
    """argparse type: a relative change, finite, -1 < value < 1."""
    return _finite(text, -1.0, 1.0, "a finite number between -1 and 1")

def tolerance_deg(text: str) -> float:
    """argparse type: an angle tolerance [deg], finite and > 0."""
    return _finite(text, 0.0, math.inf, "a finite number of degrees > 0")

def positive_number(text: str) -> float:
    """argparse type: a finite number > 0 (``--contact-stiffness``, ``--friction``)."""
    return _finite(text, 0.0, math.inf, "a finite number > 0")

class _Parser(argparse.ArgumentParser):
    """argparse with errors in one line (no usage block): ``exuwalker simulate: argument
    --steps: must be an integer >= 1, got '0'``."""

    #: the last error's line (for --json's error object)
    last_error = ""

    def error(self, message):
        _Parser.last_error = f"{self.prog}: {message}"
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")

# ----------------------------------------------------------------------------- models and paths
def shipped_models() -> dict:
    """Shipped model name -> path, sorted by name."""
    from ..api.models import shipped_models as _shipped
    return _shipped()

def model_description(path: Path) -> str:
    """The first comment line of a model or study file (its one-line description), with the
    lines it runs on into (ending in a comma or a colon)."""
    text = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#") or (text and not text[-1].endswith((",", ":"))):
            break
        text.append(line.lstrip("#").strip())
    return " ".join(text)

def resolve_model(arg: str) -> Path:
    """A MODEL argument: an existing file, else the name of a shipped model (``nominal`` or
    ``nominal.yaml``); else a one-line ModelError."""
    from ..api.models import resolve_model as _resolve
    if not str(arg).strip():
        raise ModelError(f"MODEL must name a model file or a shipped model (exuwalker models), got {str(arg)!r}")
    return _resolve(arg)

def _writable_ancestor(folder: Path, flag: str, arg) -> None:
    """Check that ``folder`` (existing or not) can be created and written into: its nearest
    existing ancestor is a folder in which a file can be created; errors name ``flag arg``."""
    a = folder
    while not a.exists() and a != a.parent:
        a = a.parent
    if not a.is_dir():
        raise ModelError(f"{flag} {arg}: {a} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=a, prefix=".exuwalker-probe-"):
            pass
    except OSError as err:
        raise ModelError(f"{flag} {arg}: cannot write in {a} ({err.strerror})") from None

def out_dir(arg, flag: str = "--out") -> Path:
    """An output folder argument, checked before any work: not empty, not an existing file,
    writable."""
    if not str(arg).strip():
        raise ModelError(f"{flag} must name a folder, got {str(arg)!r}")
    path = Path(arg)
    if path.exists() and not path.is_dir():
        raise ModelError(f"{flag} {arg}: exists and is not a folder")
    _writable_ancestor(path, flag, arg)
    return path

def out_file(arg, flag: str, types) -> Path:
    """An output file argument, checked before any work: a known file type (``types``, suffixes
    with the dot), not a folder, in a writable folder."""
    if not str(arg).strip():
        raise ModelError(f"{flag} must name a file ({', '.join(types)}), got {str(arg)!r}")
    path = Path(arg)
    if path.suffix.lower() not in types:
        raise ModelError(f"{flag} {arg}: unknown file type {path.suffix or '(no extension)'}; "
                         f"use {', '.join(types)}")
    if path.is_dir():
        raise ModelError(f"{flag} {arg}: is a folder")
    _writable_ancestor(path.parent, flag, arg)
    return path

def _load(args):
    over = {}
    if getattr(args, "slope", None) is not None:
        over["slope_deg"] = args.slope
    return load_model(resolve_model(args.model), **over)

def _need_x0(p):
    if p.x0 is None:
        raise ModelError(f"{p.source}: initial_state is required for this command")
    return p.x0
