"""Fitting: the identification.

Takes a ``RobotModel`` and a ``Campaign``; gives a ``Result`` (deviations,
standard deviations, verdict). Rooms: compiled row functions, the information
layer, the NLP (``problem``), data packing (``layout``; an external
instrument's stations and targets in ``tracker_layout``, their part of the
result in ``tracker_result``), robust rounds (``robust``), the flat-direction
polish, the prior's widths (``evidence``),
result assembly (``summary``) and ``Identification``, which only orchestrates.
Imports ``kinematics`` and ``measurements``; never ``analysis``, ``planning``,
``use``, ``sim``, ``cli`` or ``plots``.
"""
