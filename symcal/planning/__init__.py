"""Pose planning: optimal experiment design for point and distance campaigns.

- :mod:`.candidates`: camera views of each sphere and gauge pairs, reached in
  every IK branch inside the joint limits, filtered by a table plane and the
  wrist singularity.
- :mod:`.design`: per-candidate information blocks from the solve's own row
  functions, the criteria (D_s with the sphere centres as nuisance, A, task,
  E), the convex relaxation with its certified bound, and the exchange with
  low-rank updates.
- :mod:`.plan`: the whole plan (sphere choice, augmentation, execution order,
  report against random campaigns).
- :mod:`.contact`: contact campaigns (a ball in sockets) for any chain: the
  numerical IK's candidates, the socket centres eliminated jointly through
  the spacings.
- :mod:`.choose`: which K rows of a recorded campaign would have been enough.

Takes a model and the sphere positions; gives a campaign to measure
(``plan.csv``). Imports the stages below it (``fit``'s row functions and
information layer, ``sim`` for the random baselines); never ``cli`` or
``plots``. Nothing heavy is imported here.
"""
