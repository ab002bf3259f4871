"""A unilateral transtibial amputee with a passive prosthetic ankle (dissertation Sec. 7.2).

The prosthetic ankle has no active moment (the MPC bound on it is zero in every role,
:class:`pygait.sim.walker.Walker` ``prosthesis_side``); its passive law is either nothing
(``passive``: a revolute joint without a spring) or a linear torsional spring about the
neutral ankle (``spring:K``, K in N m/rad), set in the plant's and the internal models'
parameters (``pygait walk --prosthesis``) by :func:`prosthetic_parameters`. The joint keeps
the subject's passive ankle damping in both: bearing and foot-shell losses, and without any
damping the free foot's range-of-motion stop makes the MPC's predictor unstable at the
1/120 s sample.

**Default spring stiffness.**
The dissertation takes its spring from the prototype of B. J. Bergelin and P. A. Voglewede,
*Design of an active ankle-foot prosthesis utilizing a four-bar mechanism*, J. Mech. Des.
134(6), 2012 (its reference [55]), but prints no value, and that paper's value is not
available to us. We therefore choose a stiffness with a stated, reproducible source: the
**quasi-stiffness of the intact ankle in controlled dorsiflexion**, the stiffness a single
passive spring in a prosthetic ankle is designed to reproduce (the slope of the best-fit
line of ankle moment vs. ankle angle from the end of the first plantarflexion after heel
strike to peak dorsiflexion, as defined by K. Shamaei, G. S. Sawicki and A. M. Dollar,
*Estimation of quasi-stiffness and propulsive work of the human ankle in the stance phase
of walking*, PLoS ONE 8(3): e59935, 2013), measured on the reference subject
gait10dof18musc-subject01 (72.6 kg, 1.8034 m, the default walker's mass and height) by
:func:`ankle_quasi_stiffness`: 618 N m/rad on the right stance, 461 N m/rad on the left,
mean 540 N m/rad. The spring's rest angle is the plant's neutral ankle (``q_eq = 0``), so at
the subject's ~12 deg peak dorsiflexion it returns ~113 N m plantarflexion, close to the
~110-130 N m the intact ankle produces there.

Another subject's default spring is that one scaled by body mass x height
(:func:`default_spring_stiffness`): the ankle's moment grows with the body weight and the
foot's lever (the foot's length, about proportional to height) at the same angles, which
is how Shamaei et al. regress the controlled-dorsiflexion quasi-stiffness on body size.
"""

from __future__ import annotations

import math

from pygait.core.errors import InputError

__all__ = ["parse_prosthesis", "prosthetic_parameters", "default_spring_stiffness",
           "DEFAULT_SPRING_STIFFNESS", "DEFAULT_SPRING_SOURCE", "SPRING_REFERENCE_SUBJECT"]

#: Default torsional spring of ``--prosthesis spring`` (N m/rad) for a subject of the mass
#: and height of :data:`SPRING_REFERENCE_SUBJECT`; see the module docstring.
DEFAULT_SPRING_STIFFNESS = 540.0
#: Mass (kg) and height (m) of the subject :data:`DEFAULT_SPRING_STIFFNESS` was measured on.
SPRING_REFERENCE_SUBJECT = (72.6, 1.8034)
#: Where :data:`DEFAULT_SPRING_STIFFNESS` comes from.
DEFAULT_SPRING_SOURCE = (
    "quasi-stiffness of subject01's intact ankle in controlled dorsiflexion (mean of both "
    "stances, 618 and 461 N m/rad; definition of Shamaei, Sawicki & Dollar, PLoS ONE "
    "8(3):e59935, 2013); the dissertation's source, Bergelin & Voglewede 2012, gives no "
    "value in the dissertation's text")


def default_spring_stiffness(mass: float, height: float) -> float:
    """The default prosthetic ankle spring (N m/rad) of a subject of ``mass`` (kg) and
    ``height`` (m): :data:`DEFAULT_SPRING_STIFFNESS` scaled by mass x height from
    :data:`SPRING_REFERENCE_SUBJECT` (module docstring)."""
    reference_mass, reference_height = SPRING_REFERENCE_SUBJECT
    return DEFAULT_SPRING_STIFFNESS * ((mass * height) / (reference_mass * reference_height))


def parse_prosthesis(spec: str) -> tuple[str, str, float | None] | None:
    """``(kind, side, stiffness)`` of a ``--prosthesis`` value, or ``None`` for ``none``.

    ``passive[:SIDE]`` has stiffness 0; ``spring:K`` and ``spring:K:SIDE`` take K in
    N m/rad; ``spring``, ``spring:`` and ``spring::SIDE`` have stiffness ``None``: the
    subject's default (:func:`default_spring_stiffness`). SIDE defaults to right.
    """
    parts = spec.split(":")
    kind = parts[0]
    if kind == "none" and len(parts) == 1:
        return None
    if kind == "passive" and len(parts) <= 2:
        side = parts[1] if len(parts) == 2 else "right"
        stiffness = 0.0
    elif kind == "spring" and len(parts) <= 3:
        text = parts[1].strip() if len(parts) >= 2 else ""
        if text == "":
            stiffness = None
        else:
            try:
                stiffness = float(text)
            except ValueError:
                raise InputError(f"--prosthesis spring stiffness must be a number, got "
                                 f"{text!r}") from None
            if not (math.isfinite(stiffness) and stiffness >= 0):
                raise InputError(f"--prosthesis spring stiffness must be >= 0, got "
                                 f"{stiffness}")
        side = parts[2] if len(parts) == 3 else "right"
    else:
        raise InputError(f"--prosthesis must be none, passive[:SIDE] or spring[:K[:SIDE]] "
                         f"(spring::SIDE for the default K), got {spec!r}")
    if side not in ("right", "left"):
        raise InputError(f"--prosthesis side must be right or left, got {side!r}")
    return kind, side, stiffness


def prosthetic_parameters(params, side: str, stiffness: float):
    """``params`` with ``side``'s ankle a prosthesis: spring ``stiffness`` (N m/rad, 0 for
    ``passive``), the ankle damping kept (module docstring).

    ``params`` is a :class:`~pygait.plant.parameters.PlantParameters` or a per-phase
    callable ``(phase, stance_side) -> PlantParameters`` (``--params table2.3-phases``); the
    result is of the same kind.
    """
    if callable(params):
        base = params

        def per_phase(phase: str, stance: str):
            return base(phase, stance).with_joint("ankle", side[0], stiffness=stiffness)
        return per_phase
    return params.with_joint("ankle", side[0], stiffness=stiffness)
