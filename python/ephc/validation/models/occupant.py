"""The seated occupant: torso (pelvis, lumbar, thorax) + head-neck + seat and belt.

:func:`seated_occupant` builds an ``ephc.multibody.Model`` with gravity, one
muscle table over all muscles (MyoTorso's 210, then the neck's), the settled
seated posture ``q0`` and the open-loop stimulations that hold it
(:func:`ephc.validation.design.feedforward`, docs/equations.md#feedforward). docs/occupant_model.md documents
every body, joint, contact and belt value with its source or as a labelled
assumption.
"""

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Dict, Optional, Tuple, Union

import numpy as np

from ..._core import HatzeParams, Mat156
from .. import design
from . import torso as torso_module
from .head_neck import HeadNeck
from .muscle_table import MaterialLaw, MuscleTable
from .torso import TorsoModel

if TYPE_CHECKING:  # annotations only: the multibody layer is imported where it is used
    from ... import multibody

__all__ = ["Occupant", "OCCUPANT_DEFAULTS", "seated_occupant", "rigid_head_neck"]

#: Controller and material defaults of the occupant (docs/occupant_model.md "Controller").
#: PIS 1 MPa and SRM 2.2 1/s for torso and neck muscles (paper Table 2: 0.001 GPa, 0.0022 1/ms);
#: passive: Thelen (2003) exponential law (MAT_156 built-in, SSM 0.6, CER 4) as the arm (docs/decisions.md#arm-force-law);
#: kp 3, kd 0.1 s, delay 25 ms (docs/equations.md#hybrid-control defaults, as the arm); co-contraction floor 0.02.
OCCUPANT_DEFAULTS = dict(
    pis=1.0e6,
    srm=2.2,
    passive_ssm=0.6,
    passive_cer=4.0,
    kp=3.0,
    kd=0.1,
    delay=0.025,
    co_contraction=0.02,
    max_activation=0.95,
)

#: de Leva (1996) head+neck (males): 6.94 % of the body mass, vertex-C7 length 0.2429 m, COM 50.02 % from
#: the vertex, radii of gyration 30.3 / 31.5 / 26.1 % (sagittal, transverse, longitudinal). Only for the
#: rigid stand-in (``head_neck="rigid"``).
HEAD_NECK_DE_LEVA = dict(mass=0.0694, length=0.2429, com_from_vertex=0.5002, gyration=(0.303, 0.315, 0.261))


@dataclass(frozen=True)
class Occupant:
    """A seated occupant ready for the scenarios: built once, never changed (frozen; the arrays are
    read-only), so one occupant serves any number of runs. Per-run state (targets, open loop, feedback
    times, controller state, the vehicle pulse) lives in the run: :meth:`controller` makes a fresh
    controller, and the scenarios apply a pulse to ``model`` only for the run's duration.

    model : ephc.multibody.Model (gravity on, no base acceleration);
    muscle_table : MuscleTable over all muscles in model order; law : MaterialLaw of the torso muscles;
    hatze : HatzeParams; kp, kd [s], delay [s] : controller gains (per fibre l_opt) and neural delay;
    q0 (n_dof,) [rad or m] : the settled seated posture; lengths0 (n_muscles,) [m] : path lengths there;
    feedforward : ephc.validation.design.Feedforward holding q0 (stimulation = the open-loop u_alpha);
    markers : name -> marker index ("head", "T5", "head_cg" with the Mortensen neck); torso : TorsoModel;
    head_neck : the HeadNeck (Mortensen) or the rigid stand-in's dict; seat : dict describing the support
    (kind, geometry); internal_dofs : indices of the joint DOFs the muscles act on (the feedforward
    balances them); materials : one Mat156 per muscle; parameters : the build options;
    settling : the settling run (ephc.multibody.Result) or None.
    """

    model: "multibody.Model"
    muscle_table: MuscleTable
    law: MaterialLaw
    hatze: HatzeParams
    kp: float
    kd: float
    delay: float
    q0: np.ndarray
    lengths0: np.ndarray
    feedforward: design.Feedforward
    markers: Dict[str, int]
    torso: TorsoModel
    head_neck: Union[HeadNeck, Dict[str, object]]
    seat: Dict[str, object]
    internal_dofs: np.ndarray
    materials: Tuple[Mat156, ...] = ()
    parameters: Dict[str, object] = field(default_factory=dict)
    settling: Optional["multibody.Result"] = None

    def __post_init__(self):
        for name in ("q0", "lengths0", "internal_dofs"):
            array = np.array(getattr(self, name))  # a copy, read-only: the posture cannot drift between runs
            array.flags.writeable = False
            object.__setattr__(self, name, array)
        object.__setattr__(self, "materials", tuple(self.materials))

    def __repr__(self):
        """Counts, the build choices and the gains (each field is one attribute away)."""
        n_torso = len(self.torso.muscles)
        p = self.parameters
        return (
            f"Occupant(n_muscles={self.n_muscles} (torso {n_torso}, neck {self.n_muscles - n_torso}), "
            f"head_neck={p.get('head_neck', '?')!r}, seat={p.get('seat', '?')!r}, belt={p.get('belt', '?')!r}, "
            f"model={self.model!r}, kp={self.kp:.4g}, kd={self.kd:.4g} s, delay={self.delay:.4g} s, "
            f"settled={self.settling is not None})"
        )

    @property
    def n_muscles(self):
        return self.muscle_table.n_muscles

    @property
    def muscle_names(self):
        return list(self.muscle_table.names)

    def controller(self, kp=None, kd=None, delay=None):
        """A fresh ``ephc.Controller`` for all muscles (targets and open loop not set yet); kp, kd [s],
        delay [s] default to the occupant's."""
        return self.muscle_table.controller(
            self.law,
            self.hatze,
            kp=self.kp if kp is None else kp,
            kd=self.kd if kd is None else kd,
            delay=self.delay if delay is None else delay,
            materials=list(self.materials) or None,
        )

    def at_rest(self):
        """The occupant as a ``design.MultibodyAtRest`` (all muscles, the muscle-actuated dofs): what
        ``design.hold_feedforward`` and ``design.static_load`` take."""
        return _at_rest(self.model, self.muscle_table, self.law, self.materials, self.internal_dofs, self.hatze)

    def hold_feedforward(self, q):
        """The open-loop design that holds posture q (``design.hold_feedforward``, the dual solver) with the
        occupant's co-contraction floor and maximum activation."""
        return _hold(self.at_rest(), q, self.parameters)


def _at_rest(model, table, law, materials, dofs, hatze):
    return design.MultibodyAtRest(model, table, law, dofs=dofs, materials=list(materials) or None, hatze=hatze)


def _hold(system, q, options):
    """The occupant's hold-posture feedforward at q: minimum-effort activations above the co-contraction
    floor whose static MAT_156 forces balance the static load on the muscle-actuated dofs."""
    return design.hold_feedforward(
        system,
        q,
        co_contraction=options["co_contraction"],
        max_activation=options["max_activation"],
        method="dual",
    )


def rigid_head_neck(model, parent, origin, prefix="", body_mass=73.0):
    """A rigid head+neck welded at T1 (stand-in without neck muscles; de Leva 1996 head+neck).

    origin (3,) [m]: T1 in the parent (thorax) frame. The segment points up from T1 (vertex 0.2429 m
    above C7, labelled); the head marker ("head") sits 0.02 m forward of the segment's COM (labelled).
    A stand-in for tests and for runs without neck muscles. Returns dict(body=..., marker=index,
    muscle_table=None, dofs=()).
    """
    p = HEAD_NECK_DE_LEVA
    mass = p["mass"] * body_mass
    length = p["length"]
    com = np.array([0.0, 0.0, length * (1.0 - p["com_from_vertex"])])
    k = np.array(p["gyration"]) * length
    inertia = mass * np.array([k[0] ** 2, k[1] ** 2, k[2] ** 2])
    body = model.add_body(
        prefix + "head_neck",
        parent,
        "fixed",
        origin=origin,
        mass=mass,
        com=com,
        inertia=(inertia[1], inertia[0], inertia[2]),
    )
    marker = model.add_marker(prefix + "head", body, tuple(com + np.array([0.02, 0.0, 0.0])))
    return dict(body=prefix + "head_neck", marker=marker, muscle_table=None, dofs=np.array([], int))


def _material_law(options):
    """The torso muscles' MaterialLaw from the occupant options."""
    return MaterialLaw(
        pis=options["pis"], srm=options["srm"], passive_ssm=options["passive_ssm"], passive_cer=options["passive_cer"]
    )


def posture_load(model, q, dofs):
    """Deprecated (works until ephc 0.3): ``design.static_load`` (every non-muscle generalized force at
    rest) on ``dofs``."""
    _deprecated("posture_load(model, q, dofs)", "design.static_load(design.MultibodyAtRest(model, ...), q)")
    return design.static_load(design.MultibodyAtRest(model, None, None, dofs=dofs), q)


def occupant_feedforward(occupant, q):
    """Deprecated (works until ephc 0.3): ``occupant.hold_feedforward(q)``."""
    _deprecated("occupant_feedforward(occupant, q)", "occupant.hold_feedforward(q)")
    return occupant.hold_feedforward(q)


def _deprecated(old, new):
    import warnings

    from ..._deprecated import REMOVAL

    warnings.warn(
        f"ephc.validation.models.occupant.{old} is deprecated: use {new}; the old name works until ephc {REMOVAL}",
        DeprecationWarning,
        stacklevel=3,
    )


# ---------------------------------------------------------------- seat and belt (labelled assumptions)
#: Recline of the whole seated chain [deg]: the pelvis (with the thighs lumped in, horizontal at neutral)
#: and the spine pitched backwards, so the seat pan rises 15 deg to the front and the back reclines
#: 15 deg (passenger seats: cushion 12-15 deg, back 20-25 deg; labelled, docs/occupant_model.md).
RECLINE_DEG = 15.0
#: Contact spheres (body, centre in the body frame at neutral [m], radius [m], surface) -- labelled, placed
#: from the skeleton: ischial tuberosities 0.07 m below and 0.02 m behind the hips, the buttocks' soft tissue
#: lateral of them (0.12 m from the midline), thighs under the thigh
#: COMs, the back 0.09 m behind the vertebral bodies (soft tissue and spinous processes), the chest sides at
#: +-0.15 m (half chest breadth of a 50th-percentile male ~0.16 m), the hips' outer surface at +-0.18 m (half
#: the bitrochanteric breadth ~0.36 m) against the cushion's side bolsters.
SEAT_SPHERES = (
    ("ischium_l", "pelvis", (-0.09, 0.06, -0.09), 0.04, "pan"),
    ("ischium_r", "pelvis", (-0.09, -0.06, -0.09), 0.04, "pan"),
    ("buttock_l", "pelvis", (-0.06, 0.12, -0.07), 0.05, "pan"),
    ("buttock_r", "pelvis", (-0.06, -0.12, -0.07), 0.05, "pan"),
    ("thigh_l", "pelvis", (0.10, 0.0835, -0.02), 0.07, "pan"),
    ("thigh_r", "pelvis", (0.10, -0.0835, -0.02), 0.07, "pan"),
    ("sacrum_back", "pelvis", (-0.16, 0.0, 0.02), 0.05, "back"),
    ("lumbar_back", "lumbar", (-0.09, 0.0, 0.04), 0.05, "back"),
    ("thorax_back_low", "thorax", (-0.10, 0.0, 0.10), 0.06, "back"),
    ("thorax_back_high", "thorax", (-0.13, 0.0, 0.25), 0.06, "back"),
    ("chest_side_l", "thorax", (-0.02, 0.15, 0.15), 0.05, "side_l"),
    ("chest_side_r", "thorax", (-0.02, -0.15, 0.15), 0.05, "side_r"),
    ("hip_side_l", "pelvis", (-0.05, 0.13, -0.03), 0.05, "side_l"),
    ("hip_side_r", "pelvis", (-0.05, -0.13, -0.03), 0.05, "side_r"),
)
#: Seat surfaces: normal force k d^1.5 (Hertz exponent), k per sphere [N/m^1.5] such that ~100 N compresses a
#: pan sphere by ~2 cm (foam; labelled), Hunt-Crossley damping [s/m], Coulomb friction (fabric, labelled),
#: regularisation slip speed [m/s]. Lateral supports: 0.02 m gap at the chest sides (OM4IS-style seat),
#: rectangles 0.25 m tall and 0.2 m deep.
SEAT_CONTACT = dict(stiffness=3.5e4, exponent=1.5, damping=5.0, friction=0.5, slip_velocity=0.005)
SIDE_GAP = 0.02
SIDE_HALF_HEIGHT = 0.125
SIDE_HALF_DEPTH = 0.10
#: Belt (labelled): webbing k = 50 kN/m for each part (about 100 kN per unit strain over a 2 m belt), damping
#: 500 N s/m; 3-point geometry for the right-front passenger (outboard = right, -y): D-ring behind and
#: above the right shoulder, buckle inboard-left of the hip, outboard lap anchor behind the right hip.
BELT = dict(stiffness=5.0e4, damping=500.0)
#: Belt points on the body [m]: (body, point relative to T5 or to the pelvis origin, in the body frame).
SHOULDER_BELT_BODY_POINTS = (
    ("thorax", "T1", (0.06, -0.12, -0.01)),  # right clavicle
    ("thorax", "T5", (0.20, 0.0, -0.03)),  # sternum
    ("thorax", "T5", (0.17, 0.12, -0.16)),
)  # left lower ribs
LAP_BELT_BODY_POINTS = (
    ("pelvis", "origin", (0.08, 0.13, 0.02)),  # left ASIS
    ("pelvis", "origin", (0.08, -0.13, 0.02)),
)  # right ASIS
D_RING_FROM_SHOULDER = (-0.15, -0.05, 0.12)
BUCKLE_FROM_LEFT_ASIS = (-0.10, 0.06, -0.10)
LAP_ANCHOR_FROM_RIGHT_ASIS = (-0.15, -0.06, -0.10)


#: The shanks and feet are not modelled; with the feet on the floor they keep the thighs (lumped in the pelvis)
#: from swinging sideways. Represented by a spring-damper on the pelvis yaw (the free joint's third angle):
#: 200 N m/rad (35 N m for 10 deg, a knee moved 7.6 cm sideways against the feet), 20 N m s/rad (labelled).
LEG_YAW = dict(stiffness=200.0, damping=20.0)


def _rot_y(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _add_seat_and_belt(
    model, torso, q_ref, belt="slack", belt_slack=0.0, belt_pretension=0.0, contact=None, belt_reference=None
):
    """Seat pan, back, lateral supports (planes on the base touching the spheres at q_ref) and the
    3-point belt (two tension-only belts through body points placed at q_ref, free length from
    belt_reference, default q_ref). Returns a description dict."""
    contact = dict(SEAT_CONTACT, **(contact or {}))
    positions, rotations = model.body_poses(q_ref)
    names = model.body_names

    def world(body, p):
        k = names.index(body)
        return np.asarray(positions[k]) + np.asarray(rotations[k]) @ np.asarray(p, float)

    pitch = _rot_y(math.radians(-RECLINE_DEG))
    normals = {
        "pan": pitch @ np.array([0.0, 0.0, 1.0]),
        "back": pitch @ np.array([1.0, 0.0, 0.0]),
        "side_l": np.array([0.0, -1.0, 0.0]),
        "side_r": np.array([0.0, 1.0, 0.0]),
    }
    spheres = []
    body_of = {"pelvis": torso.pelvis, "lumbar": torso.lumbar, "thorax": torso.thorax}
    for name, body, centre, radius, surface in SEAT_SPHERES:
        b = body_of[body]
        c_world = world(b, centre)
        n = normals[surface]
        gap = SIDE_GAP if surface.startswith("side") else 0.0
        plane_point = c_world - n * (radius + gap)
        half = None
        if surface.startswith("side"):
            half = (pitch @ np.array([0.0, 0.0, SIDE_HALF_HEIGHT]), pitch @ np.array([SIDE_HALF_DEPTH, 0.0, 0.0]))
        model.add_contact(
            name,
            b,
            centre,
            radius,
            plane_point,
            n,
            contact["stiffness"],
            contact["exponent"],
            contact["damping"],
            contact["friction"],
            contact["slip_velocity"],
            half_axes=half,
        )
        spheres.append(
            dict(name=name, body=b, centre=centre, radius=radius, surface=surface, plane_point=plane_point, normal=n)
        )
    props = torso.properties
    ref = {"T1": props["T1"] - props["thorax_joint"], "T5": props["T5"] - props["thorax_joint"], "origin": np.zeros(3)}
    shoulder_pts = [(body_of[b], ref[r] + np.asarray(d)) for b, r, d in SHOULDER_BELT_BODY_POINTS]
    lap_pts = [(body_of[b], ref[r] + np.asarray(d)) for b, r, d in LAP_BELT_BODY_POINTS]
    d_ring = world(*shoulder_pts[0]) + np.asarray(D_RING_FROM_SHOULDER)
    buckle = world(*lap_pts[0]) + np.asarray(BUCKLE_FROM_LEFT_ASIS)
    lap_anchor = world(*lap_pts[1]) + np.asarray(LAP_ANCHOR_FROM_RIGHT_ASIS)
    options = {"slack": dict(slack=belt_slack), "pretension": dict(pretension=belt_pretension)}
    if belt not in options:
        raise ValueError(f"seated_occupant: belt = {belt!r} is unknown: must be 'slack' or 'pretension'")
    belt_q = np.asarray(q_ref if belt_reference is None else belt_reference, float)
    model.add_belt(
        "shoulder_belt",
        [("base", d_ring)] + [(b, tuple(p)) for b, p in shoulder_pts] + [("base", buckle)],
        BELT["stiffness"],
        BELT["damping"],
        q_ref=belt_q,
        **options[belt],
    )
    model.add_belt(
        "lap_belt",
        [("base", buckle)] + [(b, tuple(p)) for b, p in lap_pts] + [("base", lap_anchor)],
        BELT["stiffness"],
        BELT["damping"],
        q_ref=belt_q,
        **options[belt],
    )
    return dict(
        kind="contact",
        recline_deg=RECLINE_DEG,
        spheres=spheres,
        contact=contact,
        belt=dict(
            kind=belt,
            slack=belt_slack,
            pretension=belt_pretension,
            d_ring=d_ring,
            buckle=buckle,
            lap_anchor=lap_anchor,
            **BELT,
        ),
    )


def settle(occupant, duration=1.0, dt=5.0e-4):
    """Lets the occupant settle into the seat with its muscles holding the posture by feedback on the
    current lengths (plus the current open loop); returns the multibody Result (record every 50 steps).
    No base acceleration acts (the occupant's model carries none)."""
    from ... import multibody as mb

    model = occupant.model
    ctrl = occupant.controller()
    ctrl.set_target_length(occupant.lengths0)
    ctrl.set_open_loop(occupant.feedforward.stimulation)
    return mb.simulate(model, ctrl, occupant.q0, dt=dt, n_steps=int(round(duration / dt)), record_every=50)


def seated_occupant(
    head_neck="mortensen",
    seat="contact",
    belt="slack",
    belt_slack=0.0,
    belt_pretension=0.0,
    co_contraction=None,
    body_mass=None,
    settle_time=1.0,
    dt=5.0e-4,
    contact=None,
    belt_reference=None,
    **options,
):
    """Builds the seated occupant (module docstring; docs/occupant_model.md).

    head_neck : "mortensen" (``ephc.validation.models.head_neck``: lumped C1-C7 and head, 84 neck muscles appended after
        the torso's 210) or "rigid" (a welded de Leva head+neck, no neck muscles).
    seat : "contact" (the pelvis on a free joint in the seat: pan, back and lateral supports as penalty
        contacts, a 3-point belt) or "rigid" (the pelvis welded to the base, upright).
    belt : "slack" (free length = length in the initial posture + belt_slack [m]) or "pretension"
        (belt_pretension [N] in the settled posture: the occupant is settled with a slack belt first, then
        rebuilt with the belt pretensioned there and settled again, as a retractor takes up the slack).
    belt_reference : (n_dof,) posture at which the belt's slack or pretension is defined (default: the
        initial posture; for "pretension" the settled one).
    co_contraction : activation floor of the feedforward (default 0.02).
    settle_time [s], dt [s] : the settling run in the seat (contact seat only) and its step.
    contact : overrides of SEAT_CONTACT (stiffness, exponent, damping, friction, slip_velocity).
    options : overrides of OCCUPANT_DEFAULTS (pis, srm, passive_ssm, passive_cer, kp, kd, delay,
        max_activation).

    The posture q0 is the settled one (contact seat: after ``settle_time`` with the muscles holding the initial
    posture by feedback) and the feedforward balances every non-muscle load there (gravity, joint springs,
    contacts, belts: M(q0) qddot(q0, 0) on the muscle-actuated dofs). Returns an :class:`Occupant`.
    """
    from ... import multibody as mb

    opts = dict(OCCUPANT_DEFAULTS)
    unknown = set(options) - set(opts)
    if unknown:
        raise ValueError(f"seated_occupant: unknown option(s) {sorted(unknown)}: allowed {sorted(opts)}")
    opts.update(options)
    if co_contraction is not None:
        opts["co_contraction"] = float(co_contraction)
    if seat not in ("rigid", "contact"):
        raise ValueError(f"seated_occupant: seat = {seat!r} is unknown: must be 'rigid' or 'contact'")
    if head_neck not in ("rigid", "mortensen"):
        raise ValueError(f"seated_occupant: head_neck = {head_neck!r} is unknown: must be 'rigid' or 'mortensen'")
    if belt not in ("slack", "pretension"):
        raise ValueError(f"seated_occupant: belt = {belt!r} is unknown: must be 'slack' or 'pretension'")
    if seat == "contact" and belt == "pretension" and belt_reference is None and settle_time > 0:
        first = seated_occupant(
            head_neck, seat, "slack", 0.0, 0.0, co_contraction, body_mass, settle_time, dt, contact, None, **options
        )
        return seated_occupant(
            head_neck,
            seat,
            belt,
            belt_slack,
            belt_pretension,
            co_contraction,
            body_mass,
            settle_time,
            dt,
            contact,
            first.q0,
            **options,
        )
    law = _material_law(opts)
    model = mb.Model(gravity=(0.0, 0.0, -9.81))
    props = torso_module.segment_properties(body_mass=body_mass)
    recline = math.radians(RECLINE_DEG) if seat == "contact" else 0.0
    if seat == "contact":
        pel = props["pelvis"]
        model.add_free_joint(
            "pelvis",
            None,
            origin=(0.0, 0.0, 0.0),
            mass=pel["mass"],
            com=pel["com"] - props["pelvis_origin"],
            inertia=pel["inertia"],
            stiffness=(0.0, 0.0, 0.0, 0.0, 0.0, LEG_YAW["stiffness"]),
            damping=(0.0, 0.0, 0.0, 0.0, 0.0, LEG_YAW["damping"]),
        )
        torso = torso_module.add_torso(model, pelvis_body="pelvis", body_mass=body_mass)
        free_dofs = np.array(
            [model.dof_index(n) for n in ("pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_r1", "pelvis_r2", "pelvis")]
        )
    else:
        torso = torso_module.add_torso(model, None, (0.0, 0.0, 0.0), body_mass=body_mass)
        free_dofs = np.array([], int)
    markers = {"T5": torso.t5_marker}
    parts = [(torso.muscle_table, law)]
    if head_neck == "rigid":
        hn = rigid_head_neck(model, torso.thorax, torso.t1_point, body_mass=torso.properties["body_mass"])
        markers["head"] = hn["marker"]
    else:
        from .head_neck import add_head_neck

        # the neutral head-neck upright in the vehicle although the thorax reclines (labelled)
        hn = add_head_neck(model, torso.thorax, tuple(torso.t1_point), prefix="", rotation=_rot_y(recline))
        parts.append((hn.table, hn.material))
        markers["head"] = hn.markers["head_ear"]
        markers["head_cg"] = hn.markers["head_cg"]
    table = MuscleTable.concatenate(*[t for t, _ in parts])
    materials = sum((t.materials(l) for t, l in parts), [])
    q0 = np.zeros(model.n_dof)
    if seat == "contact":
        q0[free_dofs[4]] = -recline
        seat_info = _add_seat_and_belt(model, torso, q0, belt, belt_slack, belt_pretension, contact, belt_reference)
    else:
        seat_info = dict(kind="rigid")
    internal = np.setdiff1d(np.arange(model.n_dof), free_dofs)
    if belt_reference is not None:  # start where the belt is defined (the seat planes stay where they are)
        q0 = np.asarray(belt_reference, dtype=float).copy()
    hatze = HatzeParams()
    parameters = dict(
        opts,
        head_neck=head_neck,
        seat=seat,
        belt=belt,
        belt_slack=belt_slack,
        belt_pretension=belt_pretension,
        settle_time=settle_time,
        dt=dt,
    )
    statics = _at_rest(model, table, law, materials, internal, hatze)
    occupant = Occupant(
        model=model,
        muscle_table=table,
        law=law,
        hatze=hatze,
        kp=opts["kp"],
        kd=opts["kd"],
        delay=opts["delay"],
        q0=q0,
        lengths0=model.muscle_lengths(q0),
        feedforward=_hold(statics, q0, parameters),
        markers=markers,
        torso=torso,
        head_neck=hn,
        seat=seat_info,
        internal_dofs=internal,
        materials=tuple(materials),
        parameters=parameters,
    )
    if seat == "contact" and settle_time > 0:
        run = settle(occupant, settle_time, dt)
        settled = np.asarray(run.q[-1]).copy()
        occupant = replace(
            occupant,
            q0=settled,
            lengths0=model.muscle_lengths(settled),
            feedforward=_hold(statics, settled, parameters),
            settling=run,
        )
    return occupant
