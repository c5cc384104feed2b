"""Using a calibration.

Takes a calibrated model (and the nominal one); gives joint commands or
corrected targets (``compensate``), the verification protocols, error maps and
held-out evaluation. Never imports ``planning``, ``sim`` or ``cli``.
"""
