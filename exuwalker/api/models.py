"""Models of the public API: :func:`load_model` and :func:`shipped_models`.

A model is a :class:`~exuwalker.walker.params.WalkerParams` record (immutable, SI units and
radians), read from a model file (docs: "Model files") or from a model shipped with the
package (``nominal``, ``nominal_stop``, ...), optionally changed by dotted model-file names
as in a study's ``model_overrides``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Optional, Union

from ..walker.params import ModelError, WalkerParams, shipped_model, shipped_models_dir
from ..walker.params import load_model as _load_model_file

__all__ = ["load_model", "shipped_models", "resolve_model", "ModelError", "WalkerParams"]


def shipped_models() -> dict:
    """The models shipped with exuwalker.

    Returns
    -------
    dict
        Model name (``str``, e.g. ``"nominal"``) -> path of its YAML file (``pathlib.Path``),
        sorted by name. Any of the names can be given to :func:`load_model` and to every
        command's MODEL argument.
    """
    return {f.stem: f for f in sorted(shipped_models_dir().glob("*.yaml"))}


def resolve_model(model: Union[str, Path]) -> Path:
    """The model file of a MODEL argument: an existing file, else a shipped model's name
    (``nominal`` or ``nominal.yaml``).

    Raises
    ------
    ModelError
        One line naming the argument and the shipped names, if it is neither.
    """
    path = Path(model)
    if path.is_file():
        return path
    found = shipped_model(str(model))
    if found is not None:
        return found
    if path.exists():
        raise ModelError(f"MODEL {model}: not a file")
    raise ModelError(f"MODEL {model}: no such file and no shipped model of that name "
                     f"(shipped: {', '.join(shipped_models())}; exuwalker models lists them)")


def load_model(model: Union[str, Path, WalkerParams], overrides: Optional[Mapping] = None,
               **more) -> WalkerParams:
    """Read and validate a model.

    Parameters
    ----------
    model : str, pathlib.Path or WalkerParams
        A model file (YAML), the name of a shipped model (:func:`shipped_models`, e.g.
        ``"nominal"``), or a model already loaded (then only the overrides are applied).
    overrides : mapping, optional
        Changes by dotted model-file name, in model-file units (angles in degrees), e.g.
        ``{"knee.cap_in_impact": "stop", "thigh.inertia": 0.01, "slope_deg": -3.0}``, or by
        the paper's symbols (``I_a``, ``k``, ``l_bx``; ``slope`` and ``psi0`` in rad). A slope
        change turns the initial state's thigh angles with the ground.
    **more
        More overrides, merged after ``overrides`` (``slope_deg=-3.0``; dotted names through
        ``**{"knee.damping": 2.0}``).

    Returns
    -------
    WalkerParams
        The validated model (immutable; ``.replace(**changes)`` makes a changed copy).

    Raises
    ------
    ModelError
        One line naming the file, the field and the value, for a missing file, an unknown
        name or an invalid value.
    """
    changes = dict(overrides or {})
    changes.update(more)
    if isinstance(model, WalkerParams):
        p = model
        if changes:
            try:
                p = p.replace(**changes)
            except ModelError as err:
                raise ModelError(f"{p.source or p.name}: {err}") from None
        return p
    if not isinstance(model, (str, Path)):
        raise TypeError(f"load_model: model must be a file, a shipped model's name or a WalkerParams, "
                        f"got {type(model).__name__}")
    return _load_model_file(resolve_model(model), **changes)
