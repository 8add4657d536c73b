"""The public API's implementation, one module per topic; use it as ``import exuwalker as ew``
(:mod:`exuwalker` re-exports every name lazily)."""
