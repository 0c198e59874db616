"""``python -m engine`` is the ``ppc-swarm`` command."""

from .cli import main

raise SystemExit(main())
