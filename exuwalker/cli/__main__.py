"""``python -m exuwalker.cli``: the ``exuwalker`` command."""
import sys

from .parser import main

sys.exit(main())
