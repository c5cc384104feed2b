"""Real robots: URDF in and out.

Takes a URDF; gives a ``RobotModel`` (URDF -> MDH-with-beta, exact), and writes
a calibrated model back into its URDF. Imports ``kinematics`` only; never
``fit``, ``analysis``, ``planning``, ``use`` or ``cli``.
"""
