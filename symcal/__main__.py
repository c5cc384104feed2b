"""``python -m symcal``: the ``symcal`` command."""

from .cli.main import main

raise SystemExit(main(process=True))
