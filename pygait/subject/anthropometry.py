"""Subject anthropometry: segment masses, lengths, centres of mass and inertias.

A :class:`Subject` describes the 7-segment sagittal walker of the dissertation (Sec. 2.1):
HAT (head-arms-trunk, including the pelvis), and per side a thigh, a shank and a foot.
Both sides share one set of segment parameters (a scaled OpenSim model is symmetric;
an amputee's prosthesis changes joint properties, not segments).

Frames (world x forward, y left, z up; every segment frame coincides with the world frame
in the standing pose, where all joint angles are zero):

* ``hat``: origin at the pelvis origin (OpenSim's ``pelvis`` body origin, so that
  ``pelvis_tx``/``pelvis_ty``/``pelvis_tilt`` map one to one); for a Winter subject the
  pelvis origin is placed at the hip joint centre.
* ``thigh``: origin at the hip joint centre; ``knee_offset`` locates the knee.
* ``shank``: origin at the knee; ``ankle_offset`` locates the ankle.
* ``foot``: origin at the ankle; ``heel`` and ``toe`` are the contact points of Eqs. 2.1-2.2.

Winter's values (Eqs. 2.3-2.5) are from D. A. Winter, *Biomechanics and Motor Control of
Human Movement*, 4th ed., Wiley 2009, Table 4.1 (segment mass fraction, COM location from
the proximal end, radius of gyration about the COM, all per segment length) and Fig. 4.1
(segment lengths as fractions of body height).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pygait.core.errors import SubjectError

__all__ = ["Segment", "Subject", "WINTER", "JOINT_NAMES", "SubjectError", "DEFAULT_ROM_DEG"]




#: Winter (2009) Table 4.1: mass fraction of body mass, COM from the proximal joint per
#: segment length, radius of gyration about the COM per segment length.
#: HAT: greater trochanter to glenohumeral joint; thigh: greater trochanter to femoral
#: condyles; leg (shank): femoral condyles to medial malleolus; foot: lateral malleolus to
#: head of the second metatarsal.
WINTER = {
    "hat": {"mass_fraction": 0.678, "com_proximal": 0.626, "gyration": 0.496},
    "thigh": {"mass_fraction": 0.100, "com_proximal": 0.433, "gyration": 0.323},
    "shank": {"mass_fraction": 0.0465, "com_proximal": 0.433, "gyration": 0.302},
    "foot": {"mass_fraction": 0.0145, "com_proximal": 0.50, "gyration": 0.475},
}

#: Winter (2009) Fig. 4.1: segment lengths as fractions of body height H.
WINTER_LENGTHS = {
    "hat": 0.818 - 0.530,  # shoulder (0.818 H) minus greater trochanter (0.530 H)
    "thigh": 0.530 - 0.285,  # greater trochanter to knee (0.285 H)
    "shank": 0.285 - 0.039,  # knee to ankle (0.039 H)
    "ankle_height": 0.039,
    "foot_length": 0.152,
    "foot_width": 0.055,
    "hip_width": 0.191,  # Fig. 4.1 hip width; lateral placement only, no sagittal effect
}

#: Fraction of the foot length between the heel and the ankle (lateral malleolus), a
#: common value for adult feet; the remainder lies in front of the ankle.
HEEL_TO_ANKLE_FRACTION = 0.19
#: Metatarsal head II position along the foot from the heel, per foot length.
METATARSAL_FRACTION = 0.80

JOINT_NAMES = ("hip", "knee", "ankle")

#: Ranges of motion (deg), clinical signs (flexion / dorsiflexion positive). The knee's lower
#: limit is 0 deg as in the dissertation (Sec. 2.3: "the knee can only flex in one
#: direction"); hip and ankle limits are typical passive ranges (Table 2.4 lists 160 and 65 deg).
DEFAULT_ROM_DEG = {"hip": (-30.0, 130.0), "knee": (0.0, 140.0), "ankle": (-40.0, 25.0)}


def _vec3(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,):
        raise SubjectError(f"{name} must have three components (x, y, z), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SubjectError(f"{name} contains NaN or infinity: {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class Segment:
    """One rigid segment.

    Parameters
    ----------
    name
        ``"hat"``, ``"thigh"``, ``"shank"`` or ``"foot"``.
    mass
        Mass in kg.
    com
        Centre of mass (x, y, z) in the segment frame, m.
    inertia
        3x3 inertia tensor about the COM in segment-frame axes, kg m^2. Only ``inertia[1, 1]``
        (about the sagittal y axis) enters the planar dynamics.
    length
        Proximal to distal joint distance (foot: heel to toe), m.
    """

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    length: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise SubjectError(f"segment {self.name}: mass must be positive, got {self.mass}")
        if not (math.isfinite(self.length) and self.length > 0):
            raise SubjectError(f"segment {self.name}: length must be positive, got {self.length}")
        object.__setattr__(self, "com", _vec3(self.com, f"segment {self.name} com"))
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise SubjectError(f"segment {self.name}: inertia must be a finite 3x3 matrix")
        if not np.allclose(inertia, inertia.T, atol=1e-12):
            raise SubjectError(f"segment {self.name}: inertia must be symmetric")
        if np.min(np.linalg.eigvalsh(inertia)) <= 0:
            raise SubjectError(f"segment {self.name}: inertia must be positive definite")
        object.__setattr__(self, "inertia", inertia)

    @property
    def sagittal_inertia(self) -> float:
        """Moment of inertia about the COM around the sagittal (y) axis, kg m^2."""
        return float(self.inertia[1, 1])


def _planar_inertia(mass: float, radius: float) -> np.ndarray:
    # Winter gives one radius of gyration; use it on all three axes (only Iyy matters).
    value = mass * radius**2
    return np.diag([value, value, value])


@dataclass(frozen=True)
class Subject:
    """A walker: total mass, height and the seven segments' parameters.

    Build one with :meth:`Subject.winter` (from mass and height) or
    :func:`~pygait.subject.osim_model.subject_from_osim` (from a scaled OpenSim model).
    All positions in metres, in the frames described in the module docstring.
    """

    mass: float
    height: float
    hat: Segment
    thigh: Segment
    shank: Segment
    foot: Segment
    hip_offset: np.ndarray  # hip joint centre (right side) in the HAT frame
    knee_offset: np.ndarray  # knee in the thigh frame
    ankle_offset: np.ndarray  # ankle in the shank frame
    heel: np.ndarray  # heel contact point in the foot frame
    toe: np.ndarray  # toe contact point in the foot frame
    rom_deg: dict = field(default_factory=lambda: dict(DEFAULT_ROM_DEG))
    name: str = "subject"

    def __post_init__(self) -> None:
        _check_mass_height(self.mass, self.height)
        for attr in ("hip_offset", "knee_offset", "ankle_offset", "heel", "toe"):
            object.__setattr__(self, attr, _vec3(getattr(self, attr), attr))
        total = self.hat.mass + 2 * (self.thigh.mass + self.shank.mass + self.foot.mass)
        if abs(total - self.mass) > 1e-9 * self.mass:
            raise SubjectError(
                f"segment masses sum to {total:.6g} kg, not the subject's {self.mass:.6g} kg"
            )
        for joint in JOINT_NAMES:
            if joint not in self.rom_deg:
                raise SubjectError(f"range of motion for the {joint} is missing")
            lo, hi = self.rom_deg[joint]
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise SubjectError(f"range of motion of the {joint} must have lower < upper")
        if self.toe[0] <= self.heel[0]:
            raise SubjectError("the toe contact point must lie in front of the heel")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def winter(cls, mass: float, height: float, name: str = "winter") -> Subject:
        """Subject from body mass (kg) and height (m) with Winter's tables (Eqs. 2.3-2.5)."""
        _check_mass_height(mass, height)
        fractions = sum(
            WINTER[s]["mass_fraction"] * (1 if s == "hat" else 2) for s in WINTER
        )
        if abs(fractions - 1.0) > 1e-12:  # guards edits to the table
            raise SubjectError(f"Winter mass fractions sum to {fractions}, not 1")
        H = height
        L = {k: v * H for k, v in WINTER_LENGTHS.items()}

        def seg(key: str, length: float, com: np.ndarray) -> Segment:
            m = WINTER[key]["mass_fraction"] * mass
            return Segment(key, m, com, _planar_inertia(m, WINTER[key]["gyration"] * length),
                           length)

        hat = seg("hat", L["hat"], [0.0, 0.0, WINTER["hat"]["com_proximal"] * L["hat"]])
        thigh = seg("thigh", L["thigh"], [0.0, 0.0, -WINTER["thigh"]["com_proximal"] * L["thigh"]])
        shank = seg("shank", L["shank"], [0.0, 0.0, -WINTER["shank"]["com_proximal"] * L["shank"]])
        heel = np.array([-HEEL_TO_ANKLE_FRACTION * L["foot_length"], 0.0, -L["ankle_height"]])
        toe = heel + np.array([L["foot_length"], 0.0, 0.0])
        metatarsal = heel + np.array([METATARSAL_FRACTION * L["foot_length"], 0.0, 0.0])
        # Winter's foot COM lies halfway between the malleolus (origin) and metatarsal head II.
        foot_com = 0.5 * metatarsal
        foot_axis = float(np.linalg.norm(metatarsal))
        m_foot = WINTER["foot"]["mass_fraction"] * mass
        foot = Segment("foot", m_foot, foot_com,
                       _planar_inertia(m_foot, WINTER["foot"]["gyration"] * foot_axis),
                       L["foot_length"])
        return cls(
            mass=float(mass),
            height=float(height),
            hat=hat,
            thigh=thigh,
            shank=shank,
            foot=foot,
            hip_offset=np.array([0.0, -0.5 * L["hip_width"], 0.0]),
            knee_offset=np.array([0.0, 0.0, -L["thigh"]]),
            ankle_offset=np.array([0.0, 0.0, -L["shank"]]),
            heel=heel,
            toe=toe,
            name=name,
        )

    @property
    def leg_length(self) -> float:
        """Hip to sole (vertical distance in the standing pose), m."""
        return float(-(self.knee_offset[2] + self.ankle_offset[2] + self.heel[2]))

    def segments(self) -> dict[str, Segment]:
        """The four distinct segments by name."""
        return {"hat": self.hat, "thigh": self.thigh, "shank": self.shank, "foot": self.foot}

    def summary(self) -> dict:
        """A JSON-ready description (the ``segments`` object of ``pygait model --json``)."""
        out = {}
        for key, seg in self.segments().items():
            out[key] = {
                "mass": seg.mass,
                "length": seg.length,
                "com": seg.com.tolist(),
                "inertia_sagittal": seg.sagittal_inertia,
                "count": 1 if key == "hat" else 2,
            }
        return out


def _check_mass_height(mass: float, height: float) -> None:
    try:
        mass = float(mass)
        height = float(height)
    except (TypeError, ValueError) as exc:
        raise SubjectError(f"mass and height must be numbers: {exc}") from None
    if not math.isfinite(mass) or mass <= 0:
        raise SubjectError(f"mass must be a positive number of kg, got {mass}")
    if not math.isfinite(height) or not 0.5 <= height <= 2.5:
        raise SubjectError(f"height must be between 0.5 and 2.5 m, got {height}")
