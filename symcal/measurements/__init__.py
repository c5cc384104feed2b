"""Measurements: what the robot saw.

Takes campaign CSVs (point, distance, contact, spacing) and other people's
formats (``importers``); gives a validated ``Campaign``, the residual model of
each kind, the initial sphere centres, and plausibility checks (units,
duplicates, joint limits). Imports ``kinematics`` only; never ``fit``,
``planning``, ``use`` or ``cli``.
"""
