"""``python3 -m dolfinx_leuko``: the command line (see :mod:`dolfinx_leuko.cli`)."""

from dolfinx_leuko.cli import main

raise SystemExit(main())
