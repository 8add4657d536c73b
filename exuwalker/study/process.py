"""The state of one worker process: its step maps, built once per parameter set and reused
(an LRU of 64), the parsed models, the base gaits, and the interrupt flag the driver sets."""
from __future__ import annotations

__all__ = ["step_map", "INTERRUPTED", "check_interrupt"]

import threading
from collections import OrderedDict
from pathlib import Path

import yaml

from ..walker.params import model_from_dict


_MAPS: "OrderedDict" = OrderedDict()       # per worker process: (WalkerParams, folder) -> StepMap

_ANCHORS: dict = {}                         # base model -> (x*, J) of the base gait

_PARAMS: dict = {}

_MAX_MAPS = 64

#: set by the driver's SIGINT handler: the task stops at its next solve (Exudyn may turn an
#: interrupt inside its solver into a failed solve; this makes sure it still stops the task)
INTERRUPTED = threading.Event()

def check_interrupt() -> None:
    """Raise KeyboardInterrupt if the driver was interrupted."""
    if INTERRUPTED.is_set():
        raise KeyboardInterrupt

def _params(base_dict, base_dir, changes):
    key = (yaml.safe_dump(base_dict, sort_keys=True), base_dir, tuple(sorted(changes.items())))
    p = _PARAMS.get(key)
    if p is None:
        base = model_from_dict(base_dict, base_dir=Path(base_dir))
        p = base.replace(**changes, x0=None) if changes else base.replace(x0=None)
        if len(_PARAMS) > 4096:
            _PARAMS.clear()
        _PARAMS[key] = p
    return p

def _map_key(params):
    """Cache key of a step map: the parameters and the folder relative file names (a points
    foot's CSV) are resolved against; WalkerParams equality alone ignores the folder."""
    return params, str(Path(params.base_dir).resolve())

def step_map(params):
    """The worker's StepMap for ``params`` (built once, reused; LRU of 64)."""
    from ..exudyn import make_step_map
    key = _map_key(params)
    P = _MAPS.get(key)
    if P is None:
        P = make_step_map(params)
        _MAPS[key] = P
        if len(_MAPS) > _MAX_MAPS:
            _MAPS.popitem(last=False)
    else:
        _MAPS.move_to_end(key)
    return P
