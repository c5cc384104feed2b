"""``python -m symcal.cli``."""

from .main import main

raise SystemExit(main())
