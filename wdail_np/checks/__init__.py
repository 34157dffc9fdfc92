"""Gradient checks: every hand-written gradient of the package against central finite differences
(``python -m wdail_np gradcheck`` runs them all)."""
