"""Kinematics: the robot model and its chain.

Takes a model file (TOML) or a ``RobotModel``; gives the symbolic MDH chain
(CasADi), closed-form and numerical inverse kinematics, and a plain-numpy
reference forward kinematics. The ground floor of the house: it never imports
anything else of symcal but ``errors`` and ``_io``.
"""
