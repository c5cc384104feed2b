"""The ``symcal`` command.

One module per command group, the shared helpers in ``_common`` and the file
roles in ``_paths``; ``main`` assembles the parser from each group's
``add_parsers``. Thin: parse, call the library, print. Nothing in the
library imports ``cli``.
"""
