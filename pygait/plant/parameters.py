"""Passive parameters of the plant: joint springs/dampers and ground-contact springs/dampers.

One typed structure, :class:`PlantParameters`, in SI units (N m/rad, N m s/rad, N/m, N s/m).
The dissertation's Table 2.3 gives the joint values in N m/deg and N m/(deg/s); the
conversions live here (:func:`table_2_3`), nowhere else.

Joint law (Fig. 2.2), per joint with angle q, rate dq and range of motion [lo, hi]::

    tau_passive = -K (q - q_eq) - B dq - tau_limit
    tau_limit   = K_rom (exp(d / w) - 1) + B_rom (exp(d / w) - 1) dq     (d > 0)

where ``d = q - hi`` above the range (and mirrored, ``d = lo - q`` with opposite sign, below
it). Inside the range the spring and damper are linear; beyond it both stiffen
exponentially and smoothly (value and slope continuous at the limit). ``q_eq = 0`` is the
upright standing pose (Sec. 2.1). The defaults ``K_rom = 2 N m``, ``w = 5 deg`` follow the
common passive-moment fits of the literature (exponential coefficient of about 0.2/deg,
e.g. Riener & Edrich 1999); ``B_rom = 0.5 N m s/rad`` damps limit impacts.

Contact law (Eqs. 2.1-2.2) at each heel/toe point with depth ``z < 0``::

    Fz = max(0, -Kz z - Bz dz)                       (no adhesion: the ground only pushes)
    Fx = Kx (x0 - x) - Bx dx, clipped to |Fx| <= mu Fz  (the anchor x0 slides when clipped)

``x0`` is where the point touched down (the anchor); it is released at lift-off. The
dissertation leaves open adhesion and friction; we forbid the first (a pulling ground is not
physical) and add Coulomb friction with ``mu = 0.8`` (shoe on floor) so that a foot that is
pulled too hard slides instead of anchoring with unbounded force.

Load-dependent joint impedance (optional, ``unloaded``)::

    K_leg = K_unloaded + s (K - K_unloaded),   B_leg likewise,
    s = min(1, Fz_foot / (full_load m g))

Every joint of a leg takes ``K``/``B`` (:attr:`PlantParameters.joints`) when its foot carries
``full_load`` of the body weight or more, ``unloaded`` when the foot is off the ground, and a
blend in between, following the foot's vertical ground force continuously. This is how one
parameter set serves the whole gait cycle: Table 2.3 needed a stance and a swing value per
joint (and one set per phase) because a swing leg driven by its few N m of measured moment
cannot carry the springs and dampers that keep a loaded leg and the trunk upright open loop.
Physiologically, joint impedance rises with load and muscle activation (e.g. Rouse et al.
2014, ankle impedance in stance). Without ``unloaded`` the joints are load-independent.
A side override (a prosthesis) is a device: it applies at any load.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from pygait.core.errors import ParameterError

__all__ = ["JointParameters", "ContactParameters", "PlantParameters", "table_2_3",
           "table_2_3_roles", "table_2_3_load_dependent", "table_2_3_ankle11",
           "CLOSED_LOOP_ANKLE_DAMPING", "ParameterError",
           "walking_default", "WALKING_DEFAULT", "load_parameter_sets", "ParameterSets",
           "parameter_reference", "DISSERTATION_SUBJECT", "SUBJECT01"]

DEG = math.pi / 180.0
JOINTS = ("hip", "knee", "ankle")
SIDES = ("r", "l")




def _check(name: str, value: float, allow_zero: bool = True) -> float:
    value = float(value)
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise ParameterError(f"{name} must be a finite non-negative number, got {value}")
    return value


@dataclass(frozen=True)
class JointParameters:
    """Spring-damper of one joint (SI units)."""

    stiffness: float  # N m / rad
    damping: float  # N m s / rad
    equilibrium: float = 0.0  # rad

    def __post_init__(self) -> None:
        _check("joint stiffness", self.stiffness)
        _check("joint damping", self.damping)
        if not math.isfinite(self.equilibrium):
            raise ParameterError("joint equilibrium must be finite")


@dataclass(frozen=True)
class ContactParameters:
    """Penalty ground contact of one point (SI units), Eqs. 2.1-2.2."""

    vertical_stiffness: float  # N/m
    vertical_damping: float  # N s/m
    horizontal_stiffness: float  # N/m
    horizontal_damping: float  # N s/m
    friction: float = 0.8

    def __post_init__(self) -> None:
        _check("vertical contact stiffness", self.vertical_stiffness, allow_zero=False)
        _check("vertical contact damping", self.vertical_damping)
        _check("horizontal contact stiffness", self.horizontal_stiffness, allow_zero=False)
        _check("horizontal contact damping", self.horizontal_damping)
        _check("friction coefficient", self.friction, allow_zero=False)


@dataclass(frozen=True)
class PlantParameters:
    """All passive parameters of the plant.

    ``joints`` maps ``"hip"|"knee"|"ankle"`` to the parameters used on both sides;
    ``side_overrides`` maps e.g. ``"ankle_l"`` to parameters for that side only (a prosthesis).
    ``heel`` and ``toe`` are the contact parameters of the two points of each foot.
    """

    joints: dict = field(default_factory=dict)
    heel: ContactParameters | None = None
    toe: ContactParameters | None = None
    side_overrides: dict = field(default_factory=dict)
    limit_stiffness: float = 2.0  # N m, K_rom
    limit_damping: float = 0.5  # N m s / rad, B_rom
    limit_width: float = 5.0 * DEG  # rad, w
    unloaded: dict = field(default_factory=dict)  # joint -> JointParameters of an unloaded leg
    full_load: float = 0.5  # foot load (fraction of body weight) with the loaded values
    joint_springs: bool = True  # False: no joint springs/dampers (energy checks)
    joint_limits: bool = True  # False: no range-of-motion stiffening
    contact: bool = True  # False: no ground
    #: the joints' active moments fall with shortening velocity (:mod:`pygait.plant.actuators`)
    torque_velocity: bool = True

    def __post_init__(self) -> None:
        for joint in JOINTS:
            if joint not in self.joints:
                raise ParameterError(f"parameters for the {joint} are missing")
        for key in self.side_overrides:
            joint, _, side = key.partition("_")
            if joint not in JOINTS or side not in SIDES:
                raise ParameterError(f"side override {key!r} must be like 'ankle_l'")
        if self.heel is None or self.toe is None:
            raise ParameterError("heel and toe contact parameters are required")
        if self.unloaded and set(self.unloaded) != set(JOINTS):
            raise ParameterError("unloaded joint parameters need exactly hip, knee and ankle, "
                                 f"got {sorted(self.unloaded)}")
        _check("full load", self.full_load, allow_zero=False)
        _check("limit stiffness", self.limit_stiffness)
        _check("limit damping", self.limit_damping)
        _check("limit width", self.limit_width, allow_zero=False)

    # ------------------------------------------------------------------ derived arrays
    def joint(self, joint: str, side: str) -> JointParameters:
        """Parameters of ``joint`` (hip/knee/ankle) on ``side`` (r/l)."""
        return self.side_overrides.get(f"{joint}_{side}", self.joints[joint])

    def joint_arrays(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(stiffness, damping, equilibrium) arrays for joints named like ``hip_flexion_r``."""
        K, B, Q = [], [], []
        for name in names:
            joint = name.split("_")[0]
            side = name[-1]
            p = self.joint(joint, side)
            K.append(p.stiffness)
            B.append(p.damping)
            Q.append(p.equilibrium)
        scale = 1.0 if self.joint_springs else 0.0
        return np.array(K) * scale, np.array(B) * scale, np.array(Q)

    @property
    def load_dependent(self) -> bool:
        """Whether the joint impedance follows the foot load (``unloaded`` is given)."""
        return bool(self.unloaded)

    def unloaded_joint(self, joint: str, side: str) -> JointParameters:
        """Parameters of ``joint`` on ``side`` when that leg carries no load."""
        override = self.side_overrides.get(f"{joint}_{side}")
        if override is not None or not self.unloaded:
            return override or self.joints[joint]
        return self.unloaded[joint]

    def unloaded_joint_arrays(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(stiffness, damping) of an unloaded leg for joints named like ``hip_flexion_r``."""
        scale = 1.0 if self.joint_springs else 0.0
        joints = [self.unloaded_joint(n.split("_")[0], n[-1]) for n in names]
        return (np.array([p.stiffness for p in joints]) * scale,
                np.array([p.damping for p in joints]) * scale)

    def with_loads(self, loaded_sides: tuple[str, ...]) -> PlantParameters:
        """Load-independent copy: the legs in ``loaded_sides`` (``"right"``/``"left"``) fully
        loaded, the others unloaded. The internal models use this (they hold the load
        pattern of their phase fixed); a load-independent set is returned unchanged."""
        if not self.unloaded:
            return self
        overrides = dict(self.side_overrides)
        for side in SIDES:
            if {"r": "right", "l": "left"}[side] in loaded_sides:
                continue
            for joint in JOINTS:
                overrides[f"{joint}_{side}"] = self.unloaded_joint(joint, side)
        return replace(self, side_overrides=overrides, unloaded={})

    def contact_arrays(self) -> dict[str, np.ndarray]:
        """Contact parameters per point in CONTACT_POINTS order (heel_r, toe_r, heel_l, toe_l)."""
        points = (self.heel, self.toe, self.heel, self.toe)
        return {
            "kz": np.array([p.vertical_stiffness for p in points]),
            "bz": np.array([p.vertical_damping for p in points]),
            "kx": np.array([p.horizontal_stiffness for p in points]),
            "bx": np.array([p.horizontal_damping for p in points]),
            "mu": np.array([p.friction for p in points]),
        }

    # ------------------------------------------------------------------ variants
    def with_joint(self, joint: str, side: str | None = None, **changes) -> PlantParameters:
        """A copy with one joint's parameters changed (on one side when ``side`` is given)."""
        if side is None:
            joints = dict(self.joints)
            joints[joint] = replace(self.joints[joint], **changes)
            return replace(self, joints=joints)
        overrides = dict(self.side_overrides)
        overrides[f"{joint}_{side}"] = replace(self.joint(joint, side), **changes)
        return replace(self, side_overrides=overrides)

    def scaled(self, mass_ratio: float, length_ratio: float) -> PlantParameters:
        """The set carried over to a subject ``mass_ratio`` times as heavy and
        ``length_ratio`` times as long-legged (dynamic similarity, gravity unchanged).

        A joint moment scales with ``m g L`` and a time with ``sqrt(L / g)``, so joint and
        range-of-motion stiffness scale with ``m L``, damping with ``m L^1.5``; a ground
        force scales with ``m g`` over a penetration that scales with ``L``, so contact
        stiffness scales with ``m / L`` and damping with ``m / sqrt(L)``. Angles, friction,
        the limit width and the full load are unchanged.
        """
        if not (math.isfinite(mass_ratio) and mass_ratio > 0 and math.isfinite(length_ratio)
                and length_ratio > 0):
            raise ParameterError(f"scale ratios must be finite and > 0, got {mass_ratio}, "
                                 f"{length_ratio}")
        k_joint, b_joint = mass_ratio * length_ratio, mass_ratio * length_ratio ** 1.5
        k_contact, b_contact = mass_ratio / length_ratio, mass_ratio / math.sqrt(length_ratio)

        def joint(p: JointParameters) -> JointParameters:
            return replace(p, stiffness=p.stiffness * k_joint, damping=p.damping * b_joint)

        def contact(p: ContactParameters) -> ContactParameters:
            return replace(p, vertical_stiffness=p.vertical_stiffness * k_contact,
                           vertical_damping=p.vertical_damping * b_contact,
                           horizontal_stiffness=p.horizontal_stiffness * k_contact,
                           horizontal_damping=p.horizontal_damping * b_contact)

        return replace(self, joints={k: joint(v) for k, v in self.joints.items()},
                       side_overrides={k: joint(v) for k, v in self.side_overrides.items()},
                       unloaded={k: joint(v) for k, v in self.unloaded.items()},
                       heel=contact(self.heel), toe=contact(self.toe),
                       limit_stiffness=self.limit_stiffness * k_joint,
                       limit_damping=self.limit_damping * b_joint)

    def passive_off(self) -> PlantParameters:
        """No joint springs/dampers, no joint limits, no contact, ideal moment generators
        (energy-conservation checks)."""
        return replace(self, joint_springs=False, joint_limits=False, contact=False,
                       torque_velocity=False)

    # ------------------------------------------------------------------ I/O
    def to_dict(self) -> dict:
        """JSON-ready dict (SI units); :meth:`from_dict` reads it back exactly."""
        out = asdict(self)
        out["units"] = {"stiffness": "N m/rad", "damping": "N m s/rad", "contact_stiffness":
                        "N/m", "contact_damping": "N s/m", "limit_width": "rad"}
        return out

    @classmethod
    def from_dict(cls, data: dict) -> PlantParameters:
        """Inverse of :meth:`to_dict`; also accepts ``{"params": {...}}`` wrappers."""
        if "params" in data and "joints" not in data:
            data = data["params"]
        try:
            joints = {k: JointParameters(**v) for k, v in data["joints"].items()}
            overrides = {k: JointParameters(**v)
                         for k, v in data.get("side_overrides", {}).items()}
            unloaded = {k: JointParameters(**v) for k, v in data.get("unloaded", {}).items()}
            heel = ContactParameters(**data["heel"])
            toe = ContactParameters(**data["toe"])
        except (KeyError, TypeError) as exc:
            raise ParameterError(f"malformed plant parameters: {exc}") from None
        scalars = {k: data[k] for k in ("full_load", "limit_stiffness", "limit_damping",
                                        "limit_width", "joint_springs", "joint_limits",
                                        "contact", "torque_velocity") if k in data}
        return cls(joints=joints, heel=heel, toe=toe, side_overrides=overrides,
                   unloaded=unloaded, **scalars)

    def save(self, path: str | Path) -> None:
        """Write as JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> PlantParameters:
        """Read a JSON file written by :meth:`save` or by ``pygait identify``."""
        return cls.from_dict(read_parameter_file(path))


def read_parameter_file(path: str | Path) -> dict:
    """The JSON object of a parameter file (raises :class:`ParameterError` with one line)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError(f"parameter file not found: {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"parameter file {path} is not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ParameterError(f"parameter file {path} must hold a JSON object")
    return data


def table_2_3(phase: str = "ssp") -> PlantParameters:
    """The dissertation's Table 2.3 as plant parameters (SI units).

    Table 2.3 has stance and swing values per joint and one set per phase; pygait uses one set
    per joint for both legs and both phases, so the stance and swing values of the chosen
    ``phase`` column (``"ssp"`` or ``"dsp"``) are averaged. The GRF values apply to heel and
    toe alike, as in the dissertation. This is a *starting point* for identification
    (``pygait identify``), not an identified set for our subject.
    """
    return _table_2_3(phase, None)


#: Table 2.3: (stance K, swing K) N m/deg, (stance B, swing B) N m/(deg/s), and the GRF
#: (horizontal K, B, vertical K, B) per phase column.
_TABLE_2_3 = {
    "ssp": {"ankle": ((0.3903, 0.7055), (2.205, 0.0643)),
            "knee": ((0.1669, 0.3002), (0.8772, 0.0832)),
            "hip": ((2.0244, 0.741), (0.0242, 0.0012)),
            "grf": (117650.0, 197.8251, 129480.0, 16587.0)},
    "dsp": {"ankle": ((0.1054, 0.136), (0.0988, 0.1403)),
            "knee": ((0.0278, 0.0549), (0.0595, 0.052)),
            "hip": ((0.0607, 0.0502), (0.0439, 0.0000049)),
            "grf": (10182.0, 1720.1, 31795.0, 7619.4)},
}


#: Ankle damping of ``--params table2.3-ankle11`` (N m s/rad): the closed-loop scan's
#: (docs/mpc.md, "Lighter damping in closed loop").
CLOSED_LOOP_ANKLE_DAMPING = 11.0


def table_2_3_ankle11() -> PlantParameters:
    """Table 2.3's SSP column (stance/swing averaged) with the ankle's damping 11 instead of
    65.0 N m s/rad (stiffness, knee, hip and contact unchanged).

    Chosen in closed loop, not fitted: a scan of ankle and knee damping walking both
    walkers found the default walker "ok" with step lengths
    within 0.55 % for ankle damping 7-13 N m s/rad at the knee's 27.5, and subject01's
    kinematics closest to the data there. Table 2.3's other entries for the ankle (swing
    3.7, double support 5.7 and 8.0 N m s/rad) are all lighter than its averaged 65; the
    stance value 126 sets that average. With the double support's leading knee bounded
    (``WalkSettings.dsp.lead_knee_max_deg``, 35) it is the walking default
    (:func:`walking_default`, docs/mpc.md "Where the heel lands").
    """
    return table_2_3("ssp").with_joint("ankle", damping=CLOSED_LOOP_ANKLE_DAMPING)


#: ``--params`` of ``pygait walk``, ``study`` and ``sweep`` when none is given.
WALKING_DEFAULT = "table2.3-ankle11"


def walking_default() -> PlantParameters:
    """The passive parameters a walk uses unless told otherwise: :func:`table_2_3_ankle11`.

    Table 2.3's averaged ankle damping (65 N m s/rad) takes about 130 N m of the push-off
    in closed loop; with the closed-loop scan's 11 N m s/rad and the default controller
    settings both walkers walk four steps more reliably and closer to subject01's
    kinematics (docs/mpc.md, "Where the heel lands"). ``--params table2.3`` is the
    dissertation's set.
    """
    return table_2_3_ankle11()


def table_2_3_load_dependent(phase: str = "ssp") -> PlantParameters:
    """Table 2.3's ``phase`` column as one load-dependent set: the stance values are the
    loaded ones, the swing values the unloaded ones (the roles Table 2.3 separates are the
    loads of the two legs). The starting point of ``pygait identify``."""
    col = _TABLE_2_3[phase] if phase in _TABLE_2_3 else None
    if col is None:
        raise ParameterError(f"Table 2.3 phase must be 'ssp' or 'dsp', got {phase!r}")
    loaded = {j: JointParameters(stiffness=col[j][0][0] / DEG, damping=col[j][1][0] / DEG)
              for j in JOINTS}
    unloaded = {j: JointParameters(stiffness=col[j][0][1] / DEG, damping=col[j][1][1] / DEG)
                for j in JOINTS}
    return replace(_table_2_3(phase, None), joints=loaded, unloaded=unloaded)


def table_2_3_roles(phase: str, stance_side: str, contact_phase: str | None = "ssp"
                    ) -> PlantParameters:
    """Table 2.3 as the dissertation used it: one column per phase, stance and swing values
    per leg (no averaging). ``stance_side`` (``"right"``/``"left"``) gets the stance values
    (in double support: the trailing leg, the stance leg of the single support before it);
    the other leg the swing values. A walk with these switches parameters at every phase
    change (``pygait walk --params table2.3-phases``).

    ``contact_phase`` (default ``"ssp"``) takes the ground-contact values from that column
    for every phase: the dissertation simulated each phase on its own, but one continuous
    walk cannot switch the vertical contact stiffness at heel strike (129 480 -> 31 795 N/m
    would let the loaded feet sink 4x deeper at once). ``None`` uses each phase's own.
    """
    if stance_side not in ("right", "left"):
        raise ParameterError(f"stance side must be 'right' or 'left', got {stance_side!r}")
    params = _table_2_3(phase, stance_side[0])
    if contact_phase is not None:
        contact = _table_2_3(contact_phase, None)
        params = replace(params, heel=contact.heel, toe=contact.toe)
    return params


def _table_2_3(phase: str, stance: str | None) -> PlantParameters:
    table = _TABLE_2_3
    if phase not in table:
        raise ParameterError(f"Table 2.3 phase must be 'ssp' or 'dsp', got {phase!r}")
    col = table[phase]
    joints = {}
    overrides = {}
    for joint in JOINTS:
        (k_st, k_sw), (b_st, b_sw) = col[joint]
        if stance is None:
            joints[joint] = JointParameters(stiffness=0.5 * (k_st + k_sw) / DEG,
                                            damping=0.5 * (b_st + b_sw) / DEG)
        else:
            joints[joint] = JointParameters(stiffness=k_sw / DEG, damping=b_sw / DEG)
            overrides[f"{joint}_{stance}"] = JointParameters(stiffness=k_st / DEG,
                                                             damping=b_st / DEG)
    kx, bx, kz, bz = col["grf"]
    contact = ContactParameters(vertical_stiffness=kz, vertical_damping=bz,
                                horizontal_stiffness=kx, horizontal_damping=bx)
    return PlantParameters(joints=joints, heel=contact, toe=contact, side_overrides=overrides)


#: Packaged parameters identified for subject01 (``pygait identify``, one continuous run: a
#: load-dependent joint impedance, joints first with Table 2.3's contact, then everything).
SUBJECT01_PARAMS = "subject01_params.json"
#: The set identified with load-independent joints and free contact
#: (``pygait identify --impedance fixed``); kept for comparison and the plant benchmarks.
SUBJECT01_FIXED_PARAMS = "subject01_fixed_params.json"
#: The per-phase fallback identified for subject01 (``pygait identify --per-phase``).
SUBJECT01_PER_PHASE_PARAMS = "subject01_per_phase_params.json"
#: One set identified for subject01 with each phase from its own measured start
#: (``pygait identify --phase each``, the protocol of the dissertation's Table 2.4).
SUBJECT01_EACH_PARAMS = "subject01_each_params.json"

ParameterSets = PlantParameters | dict[str, PlantParameters]

#: The subject Table 2.3 was identified on (Sec. 2.2: 86.2 kg, 1.90 m; its leg length by
#: Winter's 0.530 of the height): body mass (kg) and leg length (m).
DISSERTATION_SUBJECT = (86.2, 0.530 * 1.90)
#: The subject of the packaged ``subject01`` sets (gait10dof18musc subject01: 72.6 kg, its
#: scaled model's leg length).
SUBJECT01 = (72.6, 0.9259)


def parameter_reference(spec: str | None) -> tuple[float, float] | None:
    """The subject a named parameter set was identified on, ``(mass kg, leg length m)``
    (:meth:`PlantParameters.scaled` carries it over to another subject); ``None`` for a
    file (taken as identified on the walker itself)."""
    if spec is None or str(spec).startswith("subject01"):
        return SUBJECT01
    if str(spec).startswith(("table2.3", "table-2.3")):
        return DISSERTATION_SUBJECT
    return None


def load_parameter_sets(spec: str | None = None) -> tuple[ParameterSets, str]:
    """Parameters named by ``spec``: a JSON file, ``"subject01"`` (packaged, the default),
    ``"subject01-fixed"`` (packaged, load-independent joints),
    ``"subject01-per-phase"`` (packaged, one set per phase), ``"subject01-each"``
    (packaged, one set identified with each phase from its own start),
    ``"table2.3"`` (Table 2.3 SSP column, stance and swing values averaged) or
    ``"table2.3-load"`` (the same column as a load-dependent set: stance values loaded, swing
    values unloaded; the identification's start values) or ``"table2.3-ankle11"`` (the
    SSP column with the closed-loop scan's ankle damping of 11 N m s/rad,
    :func:`~pygait.plant.parameters.table_2_3_ankle11`).

    A file holding ``{"per_phase": {"ssp": {...}, "dsp": {...}}}`` gives one set per phase
    (the fallback of ``pygait identify --per-phase``); any other file one set.

    Returns
    -------
    sets, source
        The set (or ``{"ssp": set, "dsp": set}``) and a description of where it came from.
    """
    import json
    from importlib import resources

    from pygait.core.errors import ParameterError
    from pygait.plant.parameters import (
        read_parameter_file,
        table_2_3,
        table_2_3_ankle11,
        table_2_3_load_dependent,
    )

    packaged = {None: SUBJECT01_PARAMS, "subject01": SUBJECT01_PARAMS,
                "subject01-fixed": SUBJECT01_FIXED_PARAMS,
                "subject01-per-phase": SUBJECT01_PER_PHASE_PARAMS,
                "subject01-each": SUBJECT01_EACH_PARAMS}
    if spec in packaged:
        name = packaged[spec]
        text = resources.files("pygait").joinpath("resources", name).read_text()
        data, source = json.loads(text), f"packaged {name}"
    elif spec in ("table2.3", "table-2.3"):
        return table_2_3("ssp"), "Table 2.3 SSP column (stance/swing averaged)"
    elif spec == "table2.3-ankle11":
        return (table_2_3_ankle11(),
                "Table 2.3 SSP column (stance/swing averaged), ankle damping 11 N m s/rad "
                "(closed-loop scan)")
    elif spec == "table2.3-load":
        return (table_2_3_load_dependent("ssp"),
                "Table 2.3 SSP column, load-dependent (stance values loaded, swing unloaded)")
    else:
        data, source = read_parameter_file(spec), str(spec)
    if not isinstance(data, dict):
        raise ParameterError(f"parameters from {source} must be a JSON object")
    if "per_phase" in data:
        sets = data["per_phase"]
        if not isinstance(sets, dict) or set(sets) != {"ssp", "dsp"}:
            raise ParameterError(f"{source}: per_phase must hold exactly 'ssp' and 'dsp'")
        return {k: PlantParameters.from_dict(v) for k, v in sets.items()}, source
    return PlantParameters.from_dict(data), source
