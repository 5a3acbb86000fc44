"""``python -m mtran_jax.cli``: the ``mtran`` command."""

from .main import main

raise SystemExit(main())
