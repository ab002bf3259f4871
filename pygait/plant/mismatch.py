"""A plant that differs from the controller's model: its segments' masses, centres of mass
and inertias and its passive parameters each scaled by a random factor.

The controller's internal models keep the nominal subject and parameters; only the plant
is built from the scaled ones (:class:`~pygait.sim.walker.Walker`'s ``plant_mismatch``).
The segment lengths, and so the kinematics the controller measures, are unchanged.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace

import numpy as np

from pygait.core.errors import InputError
from pygait.core.seeded import parse_seeded, seeded_fields
from pygait.plant.parameters import JOINTS, SIDES, PlantParameters

__all__ = ["PlantMismatch", "parse_mismatch"]

_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_CONTACT = ("vertical_stiffness", "vertical_damping", "horizontal_stiffness",
            "horizontal_damping")


@dataclass(frozen=True)
class PlantMismatch:
    """Independent factors drawn uniformly in ``[1 - fraction, 1 + fraction]`` with ``seed``.

    One factor each scales, per segment, its mass, its centre-of-mass offset and its inertia
    tensor; per joint and side, its stiffness and its damping; per contact point kind (heel,
    toe), its four stiffness and damping coefficients. The segments' draws (in the URDF's
    link order) and the passive parameters' (joints, then contact) come from two streams of
    the seed, so a seed names one plant.

    Raises
    ------
    InputError
        A fraction outside ``[0, 1)`` or a negative seed.
    """

    fraction: float
    seed: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.fraction, (int, float)) and math.isfinite(self.fraction)
                and 0.0 <= self.fraction < 1.0):
            raise InputError(f"a plant mismatch's fraction must be in [0, 1), got "
                             f"{self.fraction!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"a plant mismatch's seed must be an integer >= 0, got "
                             f"{self.seed!r}")

    def _rng(self, stream: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, stream])

    def _factor(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(1.0 - self.fraction, 1.0 + self.fraction))

    def urdf(self, text: str) -> str:
        """The plant URDF ``text`` with every link's inertial scaled."""
        root = ET.fromstring(text)
        rng = self._rng(0)
        for inertial in root.iter("inertial"):
            mass, com, inertia = (self._factor(rng) for _ in range(3))
            tag = inertial.find("mass")
            tag.set("value", repr(float(tag.get("value")) * mass))
            origin = inertial.find("origin")
            if origin is not None:
                xyz = [float(v) * com for v in origin.get("xyz", "0 0 0").split()]
                origin.set("xyz", " ".join(repr(v) for v in xyz))
            tag = inertial.find("inertia")
            for key in _INERTIA:
                if tag.get(key) is not None:
                    tag.set(key, repr(float(tag.get(key)) * inertia))
        return ET.tostring(root, encoding="unicode")

    def params(self, params: PlantParameters) -> PlantParameters:
        """``params`` with each joint's stiffness and damping, per side, and the heel's and
        the toe's contact coefficients scaled.

        Raises
        ------
        InputError
            A set whose joint values follow the foot load (its loaded and unloaded values
            would need factors of their own).
        """
        if params.load_dependent:
            raise InputError("--plant-mismatch needs a parameter set whose joint values do "
                             "not follow the foot load (not table2.3-load)")
        rng = self._rng(1)
        out = params
        for joint in JOINTS:
            for side in SIDES:
                p = params.joint(joint, side)
                out = out.with_joint(joint, side, stiffness=p.stiffness * self._factor(rng),
                                     damping=p.damping * self._factor(rng))
        contact = {}
        for point in ("heel", "toe"):
            p = getattr(params, point)
            contact[point] = replace(p, **{key: getattr(p, key) * self._factor(rng)
                                           for key in _CONTACT})
        return replace(out, **contact)

    def to_dict(self) -> dict:
        """The plain form a walk's JSON records (:meth:`from_dict` reads it back)."""
        return {"fraction": self.fraction, "seed": self.seed}

    @classmethod
    def from_dict(cls, data: dict) -> PlantMismatch:
        """Inverse of :meth:`to_dict` (``seed`` may be left out).

        Raises
        ------
        InputError
            No ``fraction``, a key other than ``fraction`` and ``seed``, or values
            :class:`PlantMismatch` rejects.
        """
        return cls(*seeded_fields(data, "fraction", "plant mismatch"))


def parse_mismatch(text: str) -> PlantMismatch:
    """A :class:`PlantMismatch` of ``pygait walk --plant-mismatch FRACTION[:SEED]``.

    Raises
    ------
    InputError
        Not a number and an optional integer separated by a colon, or values
        :class:`PlantMismatch` rejects.
    """
    return PlantMismatch(*parse_seeded(text, "--plant-mismatch",
                                        "FRACTION[:SEED] (a number in [0, 1), an integer)"))
