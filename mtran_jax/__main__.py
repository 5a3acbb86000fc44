"""``python -m mtran_jax``: the ``mtran`` command."""

import sys

from .cli import main

sys.exit(main())
