"""The ``exuwalker`` command, thin over the library.

    exuwalker simulate MODEL --steps N [--slope DEG] [--json] [--out DIR]
    exuwalker gait MODEL [--slope DEG] [--json]
    exuwalker render MODEL (--frames FILE | --phase FILE | --gif GIF) [--steps N]
    exuwalker validate MODEL [--steps N] [--perturb REL] [--tolerance DEG] [--json] [--out DIR]
                       [--against reference|mujoco] [--contact-stiffness K] [--friction MU]
    exuwalker demo [--model MODEL] [--out DIR]
    exuwalker models
    exuwalker robustness MODEL [--slope DEG] [--json] [--workers N] [--measures LIST]
    exuwalker studies
    exuwalker study STUDY [--workers N] [--scheduler ADDRESS] [--out DIR] [--resume] [--retry-failed]
                          [--no-progress]
    exuwalker render-study OUT_DIR [--png FILE]
    exuwalker --version

MODEL is a model file or the name of a shipped model (``exuwalker models`` lists them);
STUDY a study file or the name of a shipped study (``exuwalker studies``).
Bad input (model file, arguments, output paths) ends with one line naming the field and the
value and exit status 2, before any computation: ``exuwalker: <file>: <field> <problem>, got
<value>``. Ctrl-C ends any command with ``exuwalker: interrupted`` and exit status 130.

The package: :mod:`.args` (argument types, paths checked before work), :mod:`.commands` (one
function per command), :mod:`.robustness` (the robustness command), :mod:`.exit` (exit statuses,
signals, ``--json`` errors), :mod:`.parser` (the parser and :func:`main`).
"""
import sys

try:                                     # Ctrl-C while the command starts: no traceback either
    from .parser import build_parser, main
except KeyboardInterrupt:
    sys.stderr.write("exuwalker: interrupted\n")
    sys.exit(130)

__all__ = ["main", "build_parser"]
