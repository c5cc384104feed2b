"""The calibration report: one self-contained HTML page a person reads.

- :mod:`.content`: what the report says, computed from the result and the
  files beside it (residuals per group, correlations, predicted accuracy,
  file hashes).
- :mod:`.figures`: the figures, as PNG bytes, sized for a printed page.
- :mod:`.tables`: the verification (with ISO 9283's names) and plan tables.
- :mod:`.page`: the HTML page (inline CSS, data-URI images, nothing external).

Takes a result (and optionally the model, campaign, verification, held-out
evaluation and plan); gives ``report.html``. Imports the stages below it;
never ``cli``. Nothing heavy is imported here.
"""
