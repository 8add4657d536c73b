"""The error of bad input (model, study, command line): one line naming the field and the value."""
from __future__ import annotations

__all__ = ["ModelError"]


class ModelError(ValueError):
    """Invalid model or study input; ``str()`` is one line naming the field and the value."""
