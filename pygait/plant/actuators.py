"""The joints' moment generators: a commanded moment is produced in full only at rest.

A joint's active moment is ``u fv(w)``: ``u`` the command (activation times the isometric
strength, what the controllers compute and bound) and ``fv`` the torque-velocity factor of
the muscles that produce it at the joint's angular velocity ``w``. A moment that shortens its
muscles (flexion moment while the joint flexes, extension moment while it extends) falls with
the speed along Hill's hyperbola and vanishes at the joint's maximum shortening velocity; one
that lengthens them rises to an eccentric plateau:

``fv(x) = (1 - x) / (1 + x / k)`` for a shortening velocity ``x = w / w_max`` in [0, 1]
(0 beyond), ``fv(x) = e - (e - 1) * 0.05 / (0.05 - x)`` for ``x < 0``,

continuous at rest. Per joint and direction the hyperbola passes through the maximum
shortening velocity ``w_max`` and the factor at half of it (which fix ``k``), and ``e`` is
the eccentric plateau, of the joint-level muscle-torque generators of Millard, Emonds,
Harant & Mombaur (2019, *J. Biomech.* 89:11-20; their whole-body set, as RBDL's
``Millard2016TorqueMuscle`` ships it), fitted to dynamometer data. They are joint
properties (fibre velocity over moment arm, and for the plantar flexors the compliant
Achilles tendon that flattens their curve), not scaled with the subject. The factor is
what keeps an unloaded foot from spinning at push-off: the plantar flexors cannot follow a
foot that plantarflexes at 10 rad/s.

The plant applies it (:class:`~pygait.plant.dynamics.Plant`) and the MPCs' internal models
predict with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["TorqueVelocity", "TORQUE_VELOCITY", "fv_numeric", "fv_symbolic", "curvature"]

#: Per joint, for its (flexion, extension) moment: maximum shortening velocity (rad/s),
#: factor at half of it, eccentric plateau (Millard et al. 2019). Flexion: hip flexion,
#: knee flexion, ankle dorsiflexion; extension: hip extension, knee extension, plantar
#: flexion.
TORQUE_VELOCITY = {
    "hip": ((9.18, 0.250, 1.119), (9.02, 0.164, 1.100)),
    "knee": ((16.63, 0.197, 1.120), (19.22, 0.115, 1.133)),
    "ankle": ((17.27, 0.112, 1.266), (11.76, 0.411, 1.159)),
}
#: How fast the eccentric plateau is reached (fraction of the maximum velocity).
ECCENTRIC_WIDTH = 0.05


def curvature(half: float) -> float:
    """Hill's curvature ``k`` whose hyperbola is ``half`` at half the maximum velocity."""
    return 0.5 * half / (0.5 - half)


def fv_numeric(x, k, eccentric) -> np.ndarray:
    """The torque-velocity factor at shortening velocities ``x`` (fractions of the
    maximum; negative: lengthening) for curvature ``k`` and eccentric plateau
    ``eccentric``."""
    x = np.asarray(x, dtype=float)
    concentric = np.clip(1.0 - x, 0.0, None) / (1.0 + np.clip(x, 0.0, None) / k)
    # both branches are evaluated; the lengthening one's pole at x = 0.05 is never selected
    with np.errstate(divide="ignore", invalid="ignore"):
        lengthening = eccentric - (eccentric - 1.0) * ECCENTRIC_WIDTH / (ECCENTRIC_WIDTH - x)
    return np.where(x >= 0.0, concentric, lengthening)


def fv_symbolic(x, k, eccentric):
    """:func:`fv_numeric` in CasADi (``x`` an SX or MX expression)."""
    import casadi as cs

    concentric = cs.fmax(1.0 - x, 0.0) / (1.0 + cs.fmax(x, 0.0) / k)
    lengthening = eccentric - (eccentric - 1.0) * ECCENTRIC_WIDTH / (ECCENTRIC_WIDTH - x)
    return cs.if_else(x >= 0.0, concentric, lengthening)


@dataclass(frozen=True)
class TorqueVelocity:
    """The torque-velocity factor of named joints (``hip_flexion_r``, ``knee_angle_l``,
    ...), in their order."""

    joints: tuple[str, ...]

    @cached_property
    def _tables(self) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
        """(w_max, k, e) arrays of the flexion and of the extension moments."""
        out = []
        for direction in (0, 1):
            rows = [TORQUE_VELOCITY[j.split("_")[0]][direction] for j in self.joints]
            w_max, half, ecc = (np.array(c) for c in zip(*rows, strict=True))
            out.append((w_max, curvature(half), ecc))
        return out[0], out[1]

    def factors(self, moments: np.ndarray, rates: np.ndarray) -> np.ndarray:
        """``fv`` of each joint for its commanded moment's direction at its rate."""
        (wf, kf, ef), (we, ke, ee) = self._tables
        positive = np.asarray(moments) >= 0.0
        rates = np.asarray(rates, dtype=float)
        x = np.where(positive, rates / wf, -rates / we)
        # one evaluation with each joint's curve for its direction (the plant's hot path)
        return fv_numeric(x, np.where(positive, kf, ke), np.where(positive, ef, ee))

    @cached_property
    def _rows(self) -> list[tuple[float, ...]]:
        """Per joint ``(w_max, k, e)`` of its flexion then extension moment, as floats."""
        (wf, kf, ef), (we, ke, ee) = self._tables
        return list(zip(*(a.tolist() for a in (wf, kf, ef, we, ke, ee)), strict=True))

    def apply(self, moments: np.ndarray, rates: np.ndarray) -> np.ndarray:
        """The moments the joints produce for the commands ``moments`` at ``rates``.

        The value of ``moments * factors(moments, rates)`` to the last bit, in float
        arithmetic: the plant calls this at every integrator stage, and for six joints
        numpy's per-call overhead costs several times the arithmetic.
        """
        produced = []
        width = ECCENTRIC_WIDTH
        for u, w, (wf, kf, ef, we, ke, ee) in zip(np.asarray(moments, dtype=float).tolist(),
                                                    np.asarray(rates, dtype=float).tolist(),
                                                    self._rows, strict=True):
            x, k, e = (w / wf, kf, ef) if u >= 0.0 else (-w / we, ke, ee)
            if x >= 0.0:
                f = max(1.0 - x, 0.0) / (1.0 + x / k)
            else:
                f = e - (e - 1.0) * width / (width - x)
            produced.append(u * f)
        return np.array(produced)

    def symbolic(self, moments, rates):
        """:meth:`apply` in CasADi (column vectors in :attr:`joints` order)."""
        import casadi as cs

        (wf, kf, ef), (we, ke, ee) = self._tables
        out = []
        for j in range(len(self.joints)):
            u, w = moments[j], rates[j]
            flexing = fv_symbolic(w / wf[j], kf[j], ef[j])
            extending = fv_symbolic(-w / we[j], ke[j], ee[j])
            out.append(u * cs.if_else(u >= 0.0, flexing, extending))
        return cs.vertcat(*out)
