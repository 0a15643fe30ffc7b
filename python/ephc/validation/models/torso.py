"""Pelvis, lumped lumbar spine and thorax (arms lumped in) with the 210 MyoTorso muscles.

Frame: the ephc vehicle frame, x forward, y left, z up, SI units. Every body
frame is parallel to the model frame at q = 0 (ephc.multibody convention), so
all points below are the MyoTorso neutral-posture positions (MuJoCo world
frame = ephc frame, see ``scripts/extract_myotorso.py``) shifted to the body's
origin.

Bodies (docs/occupant_model.md gives every number with its source):

``pelvis``
    Christophy et al. (2012) sacrum/pelvis (7.486 kg) plus, for the seated
    occupant, both thighs lumped in as horizontal rigid segments (de Leva 1996,
    labelled assumption ``include_thighs``). Origin: the MyoTorso sacrum origin.
``lumbar``
    L1-L5 lumped (MyoTorso's 0.01 kg Abdomen frame, massless here, rides on it):
    total mass, combined COM, inertias combined about it (parallel axis); with
    ``vertebrae="nearest"`` only L5, L4, L3, and L2, L1 go to the thorax
    (``BODY_MAP_NEAREST``). Joint ``lumbar`` (3 DOF, x-y'-z'' = lateral bending, flexion,
    axial rotation) at the weighted centre of L5/S1 and L4/L5.
``thorax``
    Christophy torso (18.619 kg) (``vertebrae="nearest"``: and L2, L1) plus both
    arms (upper arm, forearm, hand; de
    Leva 1996) hanging at the sides with the forearms forward on the lap
    (labelled). Joint ``thorax`` (3 DOF) at the weighted centre of L3/L4 ... L1/L2. Markers ``T5``
    (vertebral body) and the point ``T1`` where the neck attaches.

Joint angles: q = (lateral bending about x, flexion about y (positive = forward
flexion), axial rotation about z) per joint. The total lumbar rotation of
Christophy's model is shared between the joints as its IVD shares
(``JOINT_SHARES``: L5/S1 + L4/L5 vs L3/L4 ... L1/L2); MyoTorso's virtual
coordinate (whose moment-arm table the tests compare with) turns L5/S1 by
ratio 1 instead, so the comparison maps it with ``JOINT_WEIGHTS``.
"""

import math
import os
from dataclasses import dataclass, field
from typing import Dict, List, Tuple

import numpy as np

from ...multibody import combine_mass_properties

__all__ = [
    "ANTHROPOMETRY",
    "COUPLING",
    "JOINT_WEIGHTS",
    "LUMBAR_JOINT",
    "TorsoModel",
    "add_torso",
    "load_myotorso",
    "muscle_groups",
    "myotorso_moment_arm_table",
    "myotorso_xml_moment_arms",
    "nearest_lumped_body",
    "torso_muscle_table",
    "virtual_moment_arms",
]

DATA_DIR = os.path.join(os.path.dirname(__file__), "..", "data", "occupant", "lumbar_myotorso")

PELVIS, LUMBAR, THORAX = "pelvis", "lumbar", "thorax"
#: MyoTorso body -> lumped ephc body, the default ``vertebrae="lumbar"``: all five vertebrae (and the
#: 0.01 kg Abdomen frame, a child of L5) on the lumbar body.
BODY_MAP = {
    "sacrum": PELVIS,
    "lumbar5": LUMBAR,
    "lumbar4": LUMBAR,
    "lumbar3": LUMBAR,
    "lumbar2": LUMBAR,
    "lumbar1": LUMBAR,
    "Abdomen": LUMBAR,
    "torso": THORAX,
}
#: The option ``vertebrae="nearest"`` (decision docs/decisions.md#vertebrae-nearest): each vertebra on the lumped body whose rotation
#: per unit virtual coordinate is nearest its own (``nearest_lumped_body``, the same on all three axes):
#: L5 (FE 1.0), L4 (1.185), L3 (1.389) -> lumbar (1.185); L2 (1.62), L1 (1.875) -> thorax (1.875). The
#: Abdomen (its frame turns by 1 + 0.6429 of FE but its origin follows L5) stays on the lumbar body: on the
#: thorax its origin would swing about the thorax joint (abdominal flexion sums off by up to 62 % against
#: the shipped XML). Moment arms closer to the XML (docs/occupant_model.md), but the occupant's manoeuvre
#: numbers change (head 89 -> 119 mm in braking), so it is not the default (not retuned).
BODY_MAP_NEAREST = dict(BODY_MAP, lumbar2=THORAX, lumbar1=THORAX)
VERTEBRAE_OPTIONS = {"lumbar": BODY_MAP, "nearest": BODY_MAP_NEAREST}


def _body_map(vertebrae, caller):
    if vertebrae not in VERTEBRAE_OPTIONS:
        raise ValueError(f"{caller}: vertebrae = {vertebrae!r} is unknown: must be one of {sorted(VERTEBRAE_OPTIONS)}")
    return VERTEBRAE_OPTIONS[vertebrae]


#: MyoTorso equality constraints (myotorso_assets.xml): IVD angle = ratio * virtual coordinate, from L5/S1
#: (the virtual joint itself, ratio 1) up to L1/L2. Axes: FE flexion-extension, LB lateral bending,
#: AR axial rotation. The shipped moment-arm table is about this virtual coordinate.
COUPLING = {
    "FE": (1.0, 0.185, 0.204, 0.231, 0.255),
    "LB": (1.0, 0.1811, 0.2453, 0.2501, 0.188),
    "AR": (1.0, 0.03778, 0.03778, 0.03111, 0.02889),
}
#: Christophy et al. (2012) distribution of the lumbar rotation over L5/S1 ... L1/L2 (the osim's L5_S1
#: TransformAxis slopes 0.125 / 0.1356 / 0.2078 and the constraint slopes; each row sums to 1, so the
#: virtual coordinate is the total lumbar rotation). MyoTorso turns L5/S1 by the whole virtual coordinate
#: (ratio 1) instead, a conversion difference; the model's kinematics, stiffness and ranges use
#: Christophy's shares, the moment-arm comparison MyoTorso's (like with like, decision docs/decisions.md#lumbar-joints).
CHRISTOPHY_SHARES = {
    "FE": (0.125, 0.185, 0.204, 0.231, 0.255),
    "LB": (0.1356, 0.181086173, 0.245331965, 0.250128491, 0.188),
    "AR": (0.207792207792208, 0.220779220779221, 0.220779220779221, 0.181818181818182, 0.168831168831169),
}
#: Distribution of the virtual coordinate over the two lumped joints (decision docs/decisions.md#lumbar-joints): the
#: pelvis-lumbar joint takes the IVD rotations L5/S1 and L4/L5, the lumbar-thorax joint L3/L4, L2/L3 and
#: L1/L2 (the split that brings the most muscle-group moment-arm sums within 25 %, docs/occupant_model.md);
#: each lumped joint sits at the ratio-weighted mean of its IVD centres (MyoTorso FE ratios: the kinematics
#: the muscle paths and the moment-arm table come from).
JOINT_SPLIT = 2
#: MyoTorso virtual coordinate -> lumped joint angles (for the moment-arm comparison with the table).
JOINT_WEIGHTS = {axis: (float(sum(c[:JOINT_SPLIT])), float(sum(c[JOINT_SPLIT:]))) for axis, c in COUPLING.items()}
#: Total lumbar rotation -> lumped joint angles (Christophy shares; sums to 1 per axis).
JOINT_SHARES = {
    axis: (float(sum(c[:JOINT_SPLIT])), float(sum(c[JOINT_SPLIT:]))) for axis, c in CHRISTOPHY_SHARES.items()
}


def nearest_lumped_body(vertebra, axis="FE"):
    """The lumped body ('lumbar' or 'thorax') whose rotation per unit MyoTorso virtual coordinate about
    ``axis`` ('FE', 'LB' or 'AR') is nearest that of ``vertebra`` ('lumbar5' ... 'lumbar1'); ties go to the
    lower body. The vertebra turns by the sum of the ratios of the IVDs below it (L5: L5/S1 only), the
    lumped lumbar body by ``JOINT_WEIGHTS[axis][0]`` and the thorax by the sum of both weights."""
    if axis not in COUPLING:
        raise ValueError(f"nearest_lumped_body: axis = {axis!r} is unknown: must be one of {sorted(COUPLING)}")
    levels = {f"lumbar{k}": 6 - k for k in range(1, 6)}  # lumbar5 -> 1 IVD below it, lumbar1 -> 5
    if vertebra not in levels:
        raise ValueError(f"nearest_lumped_body: vertebra = {vertebra!r} is unknown: must be lumbar1 ... lumbar5")
    own = float(sum(COUPLING[axis][: levels[vertebra]]))
    w1, w2 = JOINT_WEIGHTS[axis]
    return LUMBAR if abs(own - w1) <= abs(own - (w1 + w2)) else THORAX


#: ephc ball-joint axes order (x, y, z) = (LB, flexion = -FE, AR).
AXES = ("LB", "FE", "AR")
AXIS_SIGN = np.array([1.0, -1.0, 1.0])  # ephc q = sign * MyoTorso coordinate

#: IVD joint centres in the MyoTorso neutral posture (ephc frame): the lumbar5 ... lumbar1 body origins
#: (L5/S1 ... L1/L2; myotorso_bodies.csv, the joints' anchors in myotorso_joints.csv).
LUMBAR_JOINT = "lumbar"
THORAX_JOINT = "thorax"
#: T1 and T5 in the MyoTorso torso frame (the positions of its thoracic1/thoracic5 vertebra geoms) [m];
#: the torso frame is parallel to the world at the neutral posture to 5e-4 rad.
T1_IN_TORSO_FRAME = (-0.028, 0.375, 0.0)
T5_IN_TORSO_FRAME = (-0.041, 0.292, 0.0)

#: de Leva (1996) J. Biomech. 29:1223-1230, Table 4, males: segment mass fraction, COM from the proximal end
#: as a fraction of segment length, segment length [m], radii of gyration (sagittal, transverse,
#: longitudinal) as fractions of the length. The mass fractions, COM fractions and radii are checked
#: against a stored transcription of the table (docs/occupant_model.md [DL]); the segment lengths and the
#: 73.0 kg reference body mass are not in the stored copies: **unverified** (taken as cited).
ANTHROPOMETRY = {
    "body_mass": 73.0,
    "upper_arm": dict(mass=0.0271, com=0.5772, length=0.2817, gyration=(0.285, 0.269, 0.158)),
    "forearm": dict(mass=0.0162, com=0.4574, length=0.2689, gyration=(0.276, 0.265, 0.121)),
    "hand": dict(mass=0.0061, com=0.7900, length=0.0862, gyration=(0.628, 0.513, 0.401)),
    "thigh": dict(mass=0.1416, com=0.4095, length=0.4222, gyration=(0.329, 0.329, 0.149)),
}
#: Shoulder centres relative to T1 [m] (labelled): Arm26's shoulder offset from its thorax frame
#: (-0.0175 m posterior, 0.17 m lateral, 0.007 m below), Holzbaur et al. 2005.
SHOULDER_FROM_T1 = (-0.0175, 0.17, -0.007)
#: Hip centres relative to the MyoTorso sacrum origin [m] (labelled): gait2392's hip offset from its pelvis
#: frame (Delp 1990: -0.0707 m, 0.0835 m lateral, -0.0661 m) with Christophy's pelvis origin 0.049 m
#: above the sacrum origin (Christophy2012 ground offsets 0.979 and 0.930 m).
HIP_FROM_SACRUM = (-0.0707, 0.0835, -0.0661 + 0.049)

#: MyoTorso IVD joint damping (its default class: damping 0.5 N m s/rad per joint).
IVD_DAMPING = 0.5


def _read_table(name, columns, text_columns):
    """(values (n, len(columns)), text fields per row) of a shipped table (ephc.validation.signals.load_table)."""
    from ..signals import load_table

    values, _, _, text = load_table(os.path.join(DATA_DIR, name), columns, columns, text_columns=text_columns)
    return values, text


#: The moment-arm columns of the shipped tables: about flex_extension, lat_bending, axial_rotation [m].
_MOMENT_ARM_COLUMNS = ["r_flex_extension_m", "r_lat_bending_m", "r_axial_rotation_m"]


@dataclass(frozen=True)
class MyoTorsoMuscle:
    """One MyoTorso muscle: MuJoCo actuator data and its straight-line path points (MyoTorso body, (3,) m)."""

    name: str
    max_force: float
    normalized_range: Tuple[float, float]
    length_range: Tuple[float, float]
    mujoco_length: float
    points: Tuple[Tuple[str, Tuple[float, float, float]], ...]

    @property
    def neutral_normalized_length(self):
        """MuJoCo's normalised fibre length at the neutral posture (its muscle law's operating point)."""
        r0, r1 = self.normalized_range
        l0, l1 = self.length_range
        return r0 + (self.mujoco_length - l0) * (r1 - r0) / (l1 - l0)


def load_myotorso():
    """(muscles, bodies): the 210 ``MyoTorsoMuscle`` in MyoTorso order and a dict body -> row dict
    (origin, mass, com (3,) [m, kg], inertia (3, 3) [kg m^2] about the COM, world axes) at neutral."""
    columns = ["force_N", "range_lo", "range_hi", "lengthrange_lo_m", "lengthrange_hi_m", "MTU_length_mujoco_m"]
    values, text = _read_table("myotorso_muscles.csv", columns + ["x", "y", "z"], ("muscle", "body"))
    muscles, current = [], None
    for row, (name, body) in zip(values.tolist(), text):
        if current is None or current[0] != name:
            current = [name, row[0], (row[1], row[2]), (row[3], row[4]), row[5], []]
            muscles.append(current)
        current[5].append((body, tuple(row[6:9])))
    muscles = [MyoTorsoMuscle(m[0], m[1], m[2], m[3], m[4], tuple(m[5])) for m in muscles]
    columns = ["origin_x", "origin_y", "origin_z", "mass", "com_x", "com_y", "com_z"]
    columns += ["Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"]
    values, text = _read_table("myotorso_bodies.csv", columns, ("body", "parent"))
    bodies = {}
    for v, (name, parent) in zip(values.tolist(), text):
        I = np.array([[v[7], v[10], v[11]], [v[10], v[8], v[12]], [v[11], v[12], v[9]]])
        bodies[name] = dict(parent=parent, origin=np.array(v[0:3]), mass=v[3], com=np.array(v[4:7]), inertia=I)
    return muscles, bodies


def _cylinder_inertia(mass, length, gyration, axis):
    """Inertia (3, 3) about the COM of a segment along unit ``axis`` (world), radii of gyration (sag, trans,
    long) as fractions of length; the sagittal and transverse radii are applied to the two axes
    perpendicular to the segment (sagittal = about y for a segment in the x-z plane)."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k_sag, k_tr, k_long = (g * length for g in gyration)
    lateral = np.array([0.0, 1.0, 0.0])
    third = np.cross(lateral, axis)
    E = np.stack([axis, lateral, third], axis=1)
    return E @ np.diag([mass * k_long**2, mass * k_sag**2, mass * k_tr**2]) @ E.T


def _arm_parts(shoulder, body_mass):
    """Upper arm hanging down from the shoulder, forearm and hand forward (horizontal); (masses, coms, I)."""
    a = ANTHROPOMETRY
    down, forward = np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])
    ua, fa, ha = a["upper_arm"], a["forearm"], a["hand"]
    elbow = shoulder + down * ua["length"]
    wrist = elbow + forward * fa["length"]
    parts = [(ua, shoulder, down), (fa, elbow, forward), (ha, wrist, forward)]
    masses = [p["mass"] * body_mass for p, _, _ in parts]
    coms = [start + axis * p["com"] * p["length"] for p, start, axis in parts]
    inertias = [_cylinder_inertia(m, p["length"], p["gyration"], axis) for m, (p, _, axis) in zip(masses, parts)]
    return masses, coms, inertias


def _thigh_parts(hip, body_mass):
    t = ANTHROPOMETRY["thigh"]
    forward = np.array([1.0, 0.0, 0.0])
    m = t["mass"] * body_mass
    return [m], [hip + forward * t["com"] * t["length"]], [_cylinder_inertia(m, t["length"], t["gyration"], forward)]


def segment_properties(include_thighs=True, include_arms=True, body_mass=None, vertebrae="lumbar"):
    """Mass properties and key points of the three bodies in the MyoTorso neutral posture (ephc frame, m).

    Returns a dict with, per body name, mass [kg], com (3,) [m] and inertia (3, 3) [kg m^2] about the COM
    (world axes), the parts' lists (``parts``: name -> (masses, coms, inertias)), and the points
    ``pelvis_origin``, ``lumbar_joint`` and ``thorax_joint`` (the lumped joint centres), ``T1``, ``T5``, ``shoulders``,
    ``hips``. vertebrae : 'lumbar' (L1-L5 on the lumbar body) or 'nearest' (L2, L1 on the thorax), as in
    :func:`add_torso`.
    """
    body_map = _body_map(vertebrae, "segment_properties")
    _, b = load_myotorso()
    body_mass = ANTHROPOMETRY["body_mass"] if body_mass is None else float(body_mass)
    pelvis_origin = b["sacrum"]["origin"]
    centres = np.array([b[f"lumbar{k}"]["origin"] for k in (5, 4, 3, 2, 1)])
    ratios = np.asarray(COUPLING["FE"])
    l5s1 = np.average(centres[:JOINT_SPLIT], axis=0, weights=ratios[:JOINT_SPLIT])
    t12l1 = np.average(centres[JOINT_SPLIT:], axis=0, weights=ratios[JOINT_SPLIT:])
    torso = b["torso"]
    t1 = torso["origin"] + np.asarray(T1_IN_TORSO_FRAME)[[0, 2, 1]] * np.array([1.0, -1.0, 1.0])
    t5 = torso["origin"] + np.asarray(T5_IN_TORSO_FRAME)[[0, 2, 1]] * np.array([1.0, -1.0, 1.0])
    shoulders = [t1 + np.array(SHOULDER_FROM_T1) * np.array([1.0, s, 1.0]) for s in (1.0, -1.0)]
    hips = [pelvis_origin + np.array(HIP_FROM_SACRUM) * np.array([1.0, s, 1.0]) for s in (1.0, -1.0)]
    parts = {
        PELVIS: {"sacrum": ([b["sacrum"]["mass"]], [b["sacrum"]["com"]], [b["sacrum"]["inertia"]])},
        LUMBAR: {},
        THORAX: {"torso": ([torso["mass"]], [torso["com"]], [torso["inertia"]])},
    }
    for k in range(1, 6):
        v = b[f"lumbar{k}"]
        parts[body_map[f"lumbar{k}"]][f"lumbar{k}"] = ([v["mass"]], [v["com"]], [v["inertia"]])
    if include_thighs:
        for side, hip in zip(("l", "r"), hips):
            parts[PELVIS][f"thigh_{side}"] = _thigh_parts(hip, body_mass)
    if include_arms:
        for side, shoulder in zip(("l", "r"), shoulders):
            parts[THORAX][f"arm_{side}"] = _arm_parts(shoulder, body_mass)
    out = dict(
        parts=parts,
        pelvis_origin=pelvis_origin,
        lumbar_joint=l5s1,
        thorax_joint=t12l1,
        T1=t1,
        T5=t5,
        shoulders=shoulders,
        hips=hips,
        body_mass=body_mass,
    )
    for body, pieces in parts.items():
        masses = sum((list(p[0]) for p in pieces.values()), [])
        coms = sum((list(p[1]) for p in pieces.values()), [])
        inertias = sum((list(p[2]) for p in pieces.values()), [])
        out[body] = dict(zip(("mass", "com", "inertia"), combine_mass_properties(masses, coms, inertias)))
    return out


def muscle_groups(names):
    """Group label per muscle name: anatomical group and side, e.g. 'Ps_r', 'IL_l', 'RA_r', 'EO_l'."""
    out = []
    for name in names:
        side = name.rsplit("_", 1)[1] if name.endswith(("_r", "_l")) else "?"
        head = name.split("_")[0]
        head = "RA" if head == "rect" else head.rstrip("0123456789")
        out.append(f"{head}_{side}")
    return out


def myotorso_moment_arm_table():
    """The shipped MyoTorso neutral moment arms: (names, force_N (n,), r (n, 3) [m]) with columns
    (flex_extension, lat_bending, axial_rotation) about the virtual coordinates incl. the couplings."""
    values, text = _read_table(
        "myotorso_lumbar_moment_arms_neutral.csv", ["force_N"] + _MOMENT_ARM_COLUMNS, ("actuator",)
    )
    return [name for (name,) in text], values[:, 0].copy(), values[:, 1:].copy()


def myotorso_xml_moment_arms():
    """The shipped MyoTorso XML's own neutral moment arms (``scripts/extract_myotorso.py``, MuJoCo):
    (names, MTU lengths (n,) [m], r (n, 3) [m]) with columns (flex_extension, lat_bending, axial_rotation),
    r = -dL/dtheta about the virtual coordinates with every coupled joint turned by its polycoef ratio.
    The like-with-like reference for the lumped model (the shipped table is not reproducible from the XML,
    docs/occupant_model.md)."""
    columns = ["MTU_length_neutral_m"] + _MOMENT_ARM_COLUMNS
    values, text = _read_table("myotorso_xml_moment_arms_neutral.csv", columns, ("actuator",))
    return [name for (name,) in text], values[:, 0].copy(), values[:, 1:].copy()


@dataclass
class TorsoModel:
    """What :func:`add_torso` added to an ``ephc.multibody.Model``.

    body names (pelvis, lumbar, thorax as given by the prefix); dof indices (3,) of the two ball joints
    (``lumbar_dofs``, ``thorax_dofs``: lateral bending, flexion, axial rotation); muscle indices
    ``muscles`` (n,) into the model's muscle list; ``muscle_table`` (a ``MuscleTable``); marker
    indices ``t5_marker``; ``t1_point`` (3,) [m] in the thorax frame (where the neck attaches);
    ``properties`` from :func:`segment_properties`; ``joint_parameters`` per joint.
    """

    pelvis: str
    lumbar: str
    thorax: str
    lumbar_dofs: np.ndarray
    thorax_dofs: np.ndarray
    muscles: np.ndarray
    muscle_names: List[str]
    muscle_table: object
    t5_marker: int
    t1_point: np.ndarray
    properties: Dict[str, object]
    joint_parameters: Dict[str, Dict[str, np.ndarray]] = field(default_factory=dict)

    def __repr__(self):
        """Bodies, counts and dof indices (each field is one attribute away)."""
        mass = self.properties.get("body_mass")
        return (
            f"TorsoModel(bodies {self.pelvis!r}, {self.lumbar!r}, {self.thorax!r}, n_muscles={len(self.muscles)}, "
            f"lumbar_dofs {tuple(int(i) for i in self.lumbar_dofs)}, "
            f"thorax_dofs {tuple(int(i) for i in self.thorax_dofs)}"
            + (f", body_mass={float(mass):.4g} kg)" if mass is not None else ")")
        )


# ---------------------------------------------------------------- passive joints
#: Per intervertebral (IVD) segment rotational stiffness near neutral [N m/rad] (docs/occupant_model.md):
#: lateral bending 6 N m over 3.0-4.9 deg per lumbar segment (3.95 deg = the midpoint of that range, not a
#: reported mean); axial rotation 6 N m over 1.4 deg at L5/S1, from Biomed. Sci. Instrum. 2009;45:131-6
#: (ten T12-S1 specimens, pure moments) as cited by the torso branch: **unverified assumption** (no stored
#: copy of that paper was found; the numbers are kept, not checked); flexion-extension: labelled
#: assumption equal to lateral bending.
IVD_STIFFNESS = {"LB": 6.0 / math.radians(3.95), "FE": 6.0 / math.radians(3.95), "AR": 6.0 / math.radians(1.4)}
#: Beyond the range of motion: Miller, Schultz, Warwick, Spencer (1986) J Biomech 19(1):79-84 (fourteen
#: lumbar motion segments from males, mean age 29 yr, moments up to 95 N m): stiffness 6-11 N m/deg in
#: response to the moments (checked against the stored abstract); 8.5 N m/deg per segment is the midpoint
#: of that range (labelled: the abstract gives no mean), linear end stop.
IVD_STOP_STIFFNESS = 8.5 / math.radians(1.0)
#: Ranges of motion of the total lumbar rotation [rad], Christophy 2012 (Christophy2012_skeleton_parameters.txt):
#: flex_extension [-1.2217, 0.4538] (negative = flexion), lat_bending +-0.4363, axial_rotation +-0.7854.
CHRISTOPHY_RANGE = {"FE": (-1.2217, 0.4538), "LB": (-0.4363, 0.4363), "AR": (-0.7854, 0.7854)}


def lumped_joint_parameters():
    """Stiffness [N m/rad], damping [N m s/rad] and end-stop limits [rad] / stiffness [N m/rad] per lumped
    joint and ephc axis (x = LB, y = flexion, z = AR), from the IVD values and Christophy's shares.

    Energy equivalence (decision docs/decisions.md#lumbar-stiffness): with the total lumbar rotation theta, IVD angles c_j theta
    (Christophy shares) and q_J = w_J theta (w_J the sum of the shares the joint lumps),
    K_J w_J^2 = sum_{j in J} k c_j^2 (likewise the damping and the stop stiffness). Limits: w_J times the
    Christophy range of the total rotation, mapped to the ephc sign (flexion positive).
    Returns {"lumbar": {...}, "thorax": {...}}, each with (3,) arrays stiffness, damping, lower, upper,
    stop_stiffness.
    """
    out = {}
    for j, joint in enumerate((LUMBAR_JOINT, THORAX_JOINT)):
        d = {k: np.zeros(3) for k in ("stiffness", "damping", "lower", "upper", "stop_stiffness")}
        for a, axis in enumerate(AXES):
            c = np.asarray(CHRISTOPHY_SHARES[axis])
            members = c[:JOINT_SPLIT] if j == 0 else c[JOINT_SPLIT:]
            w = JOINT_SHARES[axis][j]
            factor = float(np.sum(members**2)) / w**2
            d["stiffness"][a] = IVD_STIFFNESS[axis] * factor
            d["damping"][a] = IVD_DAMPING * factor
            d["stop_stiffness"][a] = IVD_STOP_STIFFNESS * factor
            lo, hi = (w * x * AXIS_SIGN[a] for x in CHRISTOPHY_RANGE[axis])
            d["lower"][a], d["upper"][a] = min(lo, hi), max(lo, hi)
        out[joint] = d
    return out


# ---------------------------------------------------------------- muscles
#: Clip of MyoTorso's neutral normalised fibre length used to set l_opt (decision docs/decisions.md#torso-muscles).
NEUTRAL_STRETCH_CLIP = (0.8, 1.2)


def torso_muscle_table(path_lengths=None):
    """The torso ``MuscleTable`` (MyoTorso order): F_max from MyoTorso, tendon rigid with l_ts = 0
    (MyoTorso's MuJoCo L0/LT are fitted values with LT < 0 for 146 of 210 muscles, not physiological),
    l_opt = neutral straight-line path length / clip(MuJoCo normalised length at neutral, 0.8, 1.2), so
    the fibre works where MyoTorso's muscle works at neutral. Pennation 0 (MuJoCo has none).

    path_lengths : (210,) [m] neutral straight-line path lengths (default: computed from the data).
    """
    from .muscle_table import MuscleTable

    muscles, _ = load_myotorso()
    if path_lengths is None:
        path_lengths = np.array(
            [sum(np.linalg.norm(np.subtract(b[1], a[1])) for a, b in zip(m.points, m.points[1:])) for m in muscles]
        )
    stretch = np.clip([m.neutral_normalized_length for m in muscles], *NEUTRAL_STRETCH_CLIP)
    n = len(muscles)
    return MuscleTable(
        tuple(m.name for m in muscles),
        np.array([m.max_force for m in muscles]),
        np.asarray(path_lengths) / stretch,
        np.zeros(n),
        np.zeros(n),
    )


def add_torso(
    model,
    parent=None,
    origin=(0.0, 0.0, 0.0),
    prefix="",
    pelvis_joint="fixed",
    include_thighs=True,
    include_arms=True,
    body_mass=None,
    joint_scale=1.0,
    pelvis_body=None,
    vertebrae="lumbar",
):
    """Adds pelvis, lumbar and thorax with the 210 MyoTorso muscles to ``model`` (ephc.multibody.Model).

    parent : body the pelvis hangs on (None: the base); origin (3,) [m]: the pelvis frame origin (the
        MyoTorso sacrum origin) in the parent frame; pelvis_joint 'fixed' (welded) or 'ball' (3 DOF about
        the origin, no stiffness).
    pelvis_body : name of an existing body to use as the pelvis instead of creating one (e.g. the massive
        body of a free joint); its frame must be parallel to the model frame at q = 0 with its origin at
        the sacrum origin; the pelvis mass properties are then *added by the caller* (see
        ``properties['pelvis']`` relative to ``properties['pelvis_origin']``).
    include_thighs, include_arms : lump the thighs into the pelvis and the arms into the thorax.
    joint_scale : factor on the passive joint stiffness and damping (sensitivity studies; 1 = sourced).
    vertebrae : 'lumbar' (default: L1-L5 on the lumbar body) or 'nearest' (L2, L1 on the thorax,
        ``BODY_MAP_NEAREST``: moment arms closer to the shipped XML, docs/occupant_model.md).
    prefix : prepended to every body, muscle and marker name.
    Returns a :class:`TorsoModel`.
    """
    body_map = _body_map(vertebrae, "add_torso")
    props = segment_properties(include_thighs, include_arms, body_mass, vertebrae)
    o = props["pelvis_origin"]
    names = {k: prefix + k for k in (PELVIS, LUMBAR, THORAX)}
    rel = lambda body, p: (
        np.asarray(p) - {PELVIS: o, LUMBAR: props["lumbar_joint"], THORAX: props["thorax_joint"]}[body]
    )
    if pelvis_body is None:
        pel = props[PELVIS]
        if pelvis_joint == "fixed":
            model.add_body(
                names[PELVIS],
                parent,
                "fixed",
                origin=origin,
                mass=pel["mass"],
                com=rel(PELVIS, pel["com"]),
                inertia=pel["inertia"],
            )
        elif pelvis_joint == "ball":
            model.add_ball_joint(
                names[PELVIS],
                parent,
                origin=origin,
                mass=pel["mass"],
                com=rel(PELVIS, pel["com"]),
                inertia=pel["inertia"],
            )
        else:
            raise ValueError(f"add_torso: pelvis_joint = {pelvis_joint!r} is unknown: must be 'fixed' or 'ball'")
    else:
        names[PELVIS] = pelvis_body
    joints = lumped_joint_parameters()
    from ...multibody import EndStop

    def ball(name, parent_name, joint_origin, body, params):
        stops = [
            EndStop(params["lower"][a], params["upper"][a], params["stop_stiffness"][a] * joint_scale, 1.0, 0.0)
            for a in range(3)
        ]
        model.add_ball_joint(
            name,
            parent_name,
            origin=joint_origin,
            mass=props[body]["mass"],
            com=rel(body, props[body]["com"]),
            inertia=props[body]["inertia"],
            stiffness=list(params["stiffness"] * joint_scale),
            damping=list(params["damping"] * joint_scale),
            limits=stops,
        )

    ball(names[LUMBAR], names[PELVIS], props["lumbar_joint"] - o, LUMBAR, joints[LUMBAR_JOINT])
    ball(names[THORAX], names[LUMBAR], props["thorax_joint"] - props["lumbar_joint"], THORAX, joints[THORAX_JOINT])
    muscles, _ = load_myotorso()
    first = model.n_muscles
    for m in muscles:
        model.add_muscle_path(prefix + m.name, [(names[body_map[b]], tuple(rel(body_map[b], p))) for b, p in m.points])
    t5 = model.add_marker(prefix + "T5", names[THORAX], tuple(rel(THORAX, props["T5"])))
    lumbar_dofs = np.array([model.dof_index(names[LUMBAR] + s) for s in ("_r1", "_r2", "")])
    thorax_dofs = np.array([model.dof_index(names[THORAX] + s) for s in ("_r1", "_r2", "")])
    lengths = model.muscle_lengths(np.zeros(model.n_dof))[first : first + len(muscles)]
    table = torso_muscle_table(lengths)
    return TorsoModel(
        names[PELVIS],
        names[LUMBAR],
        names[THORAX],
        lumbar_dofs,
        thorax_dofs,
        np.arange(first, first + len(muscles)),
        [prefix + m.name for m in muscles],
        table,
        t5,
        rel(THORAX, props["T1"]),
        props,
        joints,
    )


def virtual_moment_arms(model, torso, q=None):
    """Moment arms (n, 3) [m] of the torso muscles about MyoTorso's virtual coordinates (flex_extension,
    lat_bending, axial_rotation) at q (default neutral): r_virtual = sign * (w1 r_lumbar + w2 r_thorax), the
    same coupling the shipped table includes."""
    q = np.zeros(model.n_dof) if q is None else np.asarray(q, dtype=float)
    r = model.moment_arms(q)[torso.muscles]
    out = np.zeros((len(torso.muscles), 3))
    for a, axis in enumerate(AXES):
        w1, w2 = JOINT_WEIGHTS[axis]
        out[:, a] = AXIS_SIGN[a] * (w1 * r[:, torso.lumbar_dofs[a]] + w2 * r[:, torso.thorax_dofs[a]])
    # columns in the table's order: FE, LB, AR
    return out[:, [1, 0, 2]]
