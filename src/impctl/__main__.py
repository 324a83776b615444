"""``python -m impctl``: the same command line as the ``impctl`` console script."""

from impctl.cli import main

raise SystemExit(main())
