"""Analysis: what a campaign can identify.

Takes a model and a campaign (and optionally a result); gives the rank, the
unidentifiable directions in words, pivoted-QR base parameters, O1..O5 and the
parameter selection for imported arms, and the joint-error terms the data ask for
(:mod:`.nongeometric`). Imports ``fit`` below it; never
``planning``, ``use``, ``sim`` or ``cli``.
"""
