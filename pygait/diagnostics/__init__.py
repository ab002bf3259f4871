"""Diagnostics of a saved walk (``pygait diagnose``): where its energy went
(:mod:`~pygait.diagnostics.energy`), how far each internal model's one-sample prediction is
from the plant (:mod:`~pygait.diagnostics.mismatch`) and over a whole single support
(:mod:`~pygait.diagnostics.rollout`), and its joint angles against a trial's, phase by phase
(:mod:`~pygait.diagnostics.angles`)."""
