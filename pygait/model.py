"""HumanModel: the Pinocchio model of a subject's plant plus named frames and state layout.

As in Pinocchio, the model is an immutable description; algorithms take a ``pinocchio.Data``
(workspace) that the caller owns. :class:`HumanModel` keeps one default ``data`` for
convenience functions that are not on a hot path.

State layout: Pinocchio's generalised coordinates ``q`` (nq = 9) and velocities ``v``
(nv = 9). Pinocchio orders joints depth first as its URDF parser meets them, which is
*not* the :data:`~pygait.core.coordinates.COORDINATES` order (it puts the left leg first),
so every access goes through names: :meth:`HumanModel.index`, :meth:`to_coordinates` and
:meth:`from_coordinates`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from pygait.core.coordinates import COORDINATES
from pygait.core.sides import LETTER, SIDES
from pygait.subject.anthropometry import Subject
from pygait.urdf import plant_urdf

__all__ = ["HumanModel", "CONTACT_POINTS", "FOOT_POINTS", "foot_points", "ACTUATED_JOINTS",
           "joint_values", "actuated_values", "default_subject"]

#: The six actuated joints (the base is unactuated).
ACTUATED_JOINTS = COORDINATES[3:]
#: Contact frames, in the order used for contact arrays everywhere.
CONTACT_POINTS = ("heel_r", "toe_r", "heel_l", "toe_l")
#: Each side's heel and toe: their indices in :data:`CONTACT_POINTS`.
FOOT_POINTS: dict[str, tuple[int, int]] = {
    side: tuple(CONTACT_POINTS.index(f"{point}_{LETTER[side]}") for point in ("heel", "toe"))
    for side in SIDES}


def joint_values(tau: np.ndarray, joints: Sequence[str]) -> np.ndarray:
    """The entries of the named joints out of six actuated values (ACTUATED_JOINTS order)."""
    return np.array([tau[ACTUATED_JOINTS.index(name)] for name in joints])


def actuated_values(joints: Sequence[str], values: Sequence[float]) -> np.ndarray:
    """Six actuated values (ACTUATED_JOINTS order) with ``values`` at the named joints and
    zero elsewhere."""
    tau = np.zeros(len(ACTUATED_JOINTS))
    for name, value in zip(joints, values, strict=True):
        tau[ACTUATED_JOINTS.index(name)] = value
    return tau


def foot_points(side: str) -> list[int]:
    """Indices of ``side``'s heel and toe in :data:`CONTACT_POINTS` (a list, for indexing
    arrays)."""
    return list(FOOT_POINTS[side])

#: Embedded default subject: Winter's tables at subject01's mass and height, so that
#: ``pygait walk`` runs with no data.
DEFAULT_MASS = 72.6
DEFAULT_HEIGHT = 1.8034


def default_subject() -> Subject:
    """The embedded default walker (Winter anthropometry, 72.6 kg, 1.8034 m)."""
    return Subject.winter(DEFAULT_MASS, DEFAULT_HEIGHT, name="pygait_default")


@dataclass(frozen=True)
class HumanModel:
    """Pinocchio model of a subject's 9-DOF sagittal plant.

    Parameters
    ----------
    subject
        The anthropometry the URDF is generated from.
    urdf
        URDF text; generated from ``subject`` when omitted.
    """

    subject: Subject
    urdf: str = field(default="", repr=False)

    def __post_init__(self) -> None:
        if not self.urdf:
            object.__setattr__(self, "urdf", plant_urdf(self.subject))

    @classmethod
    def from_subject(cls, subject: Subject | None = None) -> HumanModel:
        """Model of ``subject`` (the embedded default subject when None)."""
        return cls(subject or default_subject())

    # ------------------------------------------------------------------ pinocchio objects
    @cached_property
    def model(self) -> pin.Model:
        """The Pinocchio model (gravity -9.81 m/s^2 along z)."""
        model = pin.buildModelFromXML(self.urdf)
        if model.nq != 9 or model.nv != 9:
            raise ValueError(f"plant URDF gives nq={model.nq}, nv={model.nv}; expected 9")
        return model

    @cached_property
    def data(self) -> pin.Data:
        """A default workspace (not thread safe; hot paths create their own)."""
        return self.model.createData()

    @cached_property
    def _index(self) -> dict[str, int]:
        model = self.model
        return {name: model.joints[model.getJointId(name)].idx_q for name in COORDINATES}

    def index(self, coordinate: str) -> int:
        """Position of ``coordinate`` in q (and v: every joint has nq = nv = 1)."""
        try:
            return self._index[coordinate]
        except KeyError:
            raise KeyError(f"unknown coordinate {coordinate!r}; known: {COORDINATES}") from None

    @cached_property
    def permutation(self) -> np.ndarray:
        """``q[permutation] == coordinates`` (COORDINATES order) for a Pinocchio vector q."""
        return np.array([self._index[name] for name in COORDINATES])

    @cached_property
    def actuated(self) -> np.ndarray:
        """Indices in v of the six actuated joints, in ACTUATED_JOINTS order."""
        return np.array([self._index[name] for name in ACTUATED_JOINTS])

    @cached_property
    def contact_frames(self) -> tuple[int, ...]:
        """Pinocchio frame ids of :data:`CONTACT_POINTS`."""
        return tuple(self.model.getFrameId(name) for name in CONTACT_POINTS)

    @property
    def total_mass(self) -> float:
        """Total mass from the Pinocchio model, kg."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    # ------------------------------------------------------------------ conversions
    def from_coordinates(self, values: Sequence[float] | Mapping[str, float]) -> np.ndarray:
        """Pinocchio vector from values in COORDINATES order (or a name -> value mapping).

        Works for positions, velocities, accelerations and generalised forces alike, and for
        arrays of shape (..., 9).
        """
        if isinstance(values, Mapping):
            missing = [name for name in COORDINATES if name not in values]
            if missing:
                raise KeyError(f"missing coordinates: {missing}")
            values = [values[name] for name in COORDINATES]
        arr = np.asarray(values, dtype=float)
        if arr.shape[-1] != 9:
            raise ValueError(f"expected 9 coordinates, got shape {arr.shape}")
        out = np.empty_like(arr)
        out[..., self.permutation] = arr
        return out

    def to_coordinates(self, vector: np.ndarray) -> np.ndarray:
        """Values in COORDINATES order from a Pinocchio vector (or array (..., 9))."""
        arr = np.asarray(vector, dtype=float)
        return arr[..., self.permutation]

    def named(self, vector: np.ndarray) -> dict[str, float]:
        """``{coordinate: value}`` from a Pinocchio vector."""
        return dict(zip(COORDINATES, self.to_coordinates(vector).tolist(), strict=True))

    # ------------------------------------------------------------------ kinematics
    def standing_configuration(self, height_clearance: float = 0.0) -> np.ndarray:
        """q with every joint at zero and the soles ``height_clearance`` above the ground."""
        q = np.zeros(9)
        q[self.index("pelvis_ty")] = self.subject.leg_length - self.subject.hip_offset[2] + \
            height_clearance
        return q

    def contact_positions(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """World positions (4 x 3) of the heel/toe points, CONTACT_POINTS order."""
        data = data or self.data
        pin.framesForwardKinematics(self.model, data, q)
        return np.array([data.oMf[f].translation for f in self.contact_frames])

    def ankle_positions(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """World positions (2 x 3) of the right and left ankle joints."""
        data = data or self.data
        pin.forwardKinematics(self.model, data, q)
        return np.array([data.oMi[self.model.getJointId(f"ankle_angle_{s}")].translation
                         for s in ("r", "l")])

    def contact_velocities(self, q: np.ndarray, v: np.ndarray,
                           data: pin.Data | None = None) -> np.ndarray:
        """World linear velocities (4 x 3) of the contact points."""
        data = data or self.data
        pin.forwardKinematics(self.model, data, q, v)
        return np.array([
            pin.getFrameVelocity(self.model, data, f, pin.LOCAL_WORLD_ALIGNED).linear
            for f in self.contact_frames
        ])

    def com(self, q: np.ndarray, v: np.ndarray | None = None,
            data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Whole-body centre of mass position and velocity (world), m and m/s."""
        data = data or self.data
        v = np.zeros(9) if v is None else v
        pin.centerOfMass(self.model, data, q, v)
        return data.com[0].copy(), data.vcom[0].copy()

    def com_acceleration(self, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                         data: pin.Data | None = None) -> np.ndarray:
        """Whole-body COM acceleration (world), m/s^2."""
        data = data or self.data
        pin.centerOfMass(self.model, data, q, v, a)
        return data.acom[0].copy()

    def frame_position(self, q: np.ndarray, frame: str, data: pin.Data | None = None
                       ) -> np.ndarray:
        """World position of a named frame (e.g. ``"hat"``, ``"heel_l"``)."""
        data = data or self.data
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.model.getFrameId(frame)].translation.copy()

    def mechanical_energy(self, q: np.ndarray, v: np.ndarray,
                          data: pin.Data | None = None) -> float:
        """Kinetic plus gravitational potential energy, J (joint and contact springs excluded)."""
        data = data or self.data
        return float(pin.computeKineticEnergy(self.model, data, q, v) +
                     pin.computePotentialEnergy(self.model, data, q))
