"""``python -m nlgoals`` = the ``nlgoals`` command."""

from nlgoals.cli import main

raise SystemExit(main())
