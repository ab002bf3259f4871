"""Marker names of Plug-in Gait and of OpenSim's gait models, and the landmarks they share.

A motion-capture trial labelled with Vicon's Plug-in Gait names (``LASI``, ``RKNE``, ...) and
an OpenSim gait model with its own marker set (``L.ASIS``, ``R.Knee.Lat``, ...) name the same
anatomical landmarks differently. :data:`SAME_LANDMARK` pairs the names that mark the *same*
landmark (the anterior superior iliac spines, the lateral femoral epicondyles, the lateral
malleoli, the heels, ...); wand and cluster markers (``LTHI``, ``R.Thigh.Front``) differ in
place between the two sets and are not paired. :func:`match_markers` finds, for each marker
of a trial, the model marker it stands for: the same name, or the same landmark's other name.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["SAME_LANDMARK", "match_markers", "landmark", "HEEL", "TOE", "ASIS", "SACRUM"]

#: Plug-in Gait name -> OpenSim gait-model name of the same landmark (gait2354, gait2392,
#: gait10dof18musc marker sets).
SAME_LANDMARK: dict[str, str] = {}
for _l, _side in (("L", "L"), ("R", "R")):
    SAME_LANDMARK.update({
        f"{_l}ASI": f"{_side}.ASIS",      # anterior superior iliac spine
        f"{_l}KNE": f"{_side}.Knee.Lat",  # lateral femoral epicondyle
        f"{_l}KNM": f"{_side}.Knee.Med",  # medial femoral epicondyle
        f"{_l}MKNE": f"{_side}.Knee.Med",
        f"{_l}ANK": f"{_side}.Ankle.Lat",  # lateral malleolus
        f"{_l}MED": f"{_side}.Ankle.Med",  # medial malleolus
        f"{_l}MMA": f"{_side}.Ankle.Med",
        f"{_l}HEE": f"{_side}.Heel",      # calcaneus
        f"{_l}SHO": f"{_side}.Acromium",  # acromion
    })
SAME_LANDMARK["SACR"] = "V.Sacral"
SAME_LANDMARK["STRN"] = "Sternum"

#: A landmark's names in both sets, per side letter: the heel, the toe, the ASIS.
HEEL = {"R": ("RHEE", "R.Heel"), "L": ("LHEE", "L.Heel")}
TOE = {"R": ("RTOE", "R.Toe.Tip", "R.Toe.Med", "R.Toe.Lat"),
       "L": ("LTOE", "L.Toe.Tip", "L.Toe.Med", "L.Toe.Lat")}
ASIS = {"R": ("RASI", "R.ASIS"), "L": ("LASI", "L.ASIS")}
#: The back of the pelvis: sacrum, or the posterior superior iliac spines.
SACRUM = ("SACR", "V.Sacral", "RPSI", "LPSI", "R.PSIS", "L.PSIS")

_OTHER_NAME = {**SAME_LANDMARK, **{v: k for k, v in SAME_LANDMARK.items()}}


def match_markers(trial: Iterable[str], model: Iterable[str]) -> dict[str, str]:
    """Trial marker -> the model marker it stands for.

    A trial marker matches the model marker of the same name, else (case-insensitively) the
    other set's name of the same landmark (:data:`SAME_LANDMARK`); markers that match
    nothing are left out, and a model marker is matched at most once (the same name first).
    """
    model = list(model)
    lower = {m.lower(): m for m in model}
    other = {k.lower(): v for k, v in _OTHER_NAME.items()}
    out: dict[str, str] = {}
    taken: set[str] = set()
    trial = list(trial)
    for name in trial:  # the same name first
        if name in model:
            out[name] = name
            taken.add(name)
    for name in trial:
        if name in out:
            continue
        target = lower.get(name.lower())
        if target is None:
            alias = other.get(name.lower())
            target = lower.get(alias.lower()) if alias else None
        if target is not None and target not in taken:
            out[name] = target
            taken.add(target)
    return out


def landmark(names: Iterable[str], candidates: Iterable[str]) -> str | None:
    """The first of ``candidates`` (one landmark's names) that ``names`` has, case-insensitively."""
    lower = {n.lower(): n for n in names}
    return next((lower[c.lower()] for c in candidates if c.lower() in lower), None)
