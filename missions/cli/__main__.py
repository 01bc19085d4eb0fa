"""``python -m missions.cli``: the ``dngvf`` command."""

from missions.cli.main import main

raise SystemExit(main())
