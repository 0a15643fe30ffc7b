"""One-DOF elbow arm models with straight-line *MAT_156 muscles ("Arm model").

Two presets, both with the humerus fixed and the forearm+hand turning about
the elbow (generalized coordinate: elbow flexion angle [rad], 0 = full
extension, positive = flexion):

``kistemaker_arm()``
    The paper's validation arm (Martynenko et al., Fig. 3): a Kistemaker-type
    forearm+hand (1.65 kg, I_COM 0.025 kg m^2, COM 0.179 m; Kistemaker et al.
    2006 via the Gribble & Kistemaker course code), an elbow spring of
    0.6 N m/rad, four flexors (biceps long and short, brachialis,
    brachioradialis) and three triceps heads on a 20 mm olecranon lever.
    Path points and muscle data from OpenSim Arm26 (Holzbaur, Murray, Delp
    2005; CC BY 3.0, attribution in ``ephc/validation/data/arm26/ATTRIBUTION.md``),
    brachioradialis data from the Kistemaker family (F_max 1422 N, l_opt
    0.092 m, tendon 0.172 m).

``ehtm_arm_v2()``
    The same research group's planar 5-muscle LS-DYNA arm (EHTM v2.0 example
    ``simplifiedArmModelEPcontrolv2.0``, BSD-3-Clause, ``ephc/validation/data/ehtm_arm_v2``)
    with its open-loop stimulations and target lengths switching at 1.5 s.

Every number is documented with its source in docs/arm_model.md.

The muscle element. MAT_156 has no tendon, while both data sets give a fibre
optimal length ``l_opt`` and a tendon (slack) length ``l_ts``. The model
treats the tendon as rigid: the fibre length is ``path_length - l_ts``. The
ephc controller and MAT_156 see the whole path, so each muscle's element gets
the reference length ``L = l_opt + l_ts`` (the controller's ``l_opt``) and its
force-length and passive curves and its maximum strain rate are re-expressed
in path stretch ``s = path_length / L`` so that the forces equal the
rigid-tendon fibre model's exactly (``rate_form="engineering"``; see
docs/decisions.md#rigid-tendon). Gains are given per fibre optimal length, as
in the paper's Eq. 2, and scaled by ``L / l_opt`` for the controller. The one
inexact part is Hatze's length dependence, which the core evaluates at the
path stretch ``s`` (request to the solver: a per-muscle tendon offset).
"""

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Tuple

import numpy as np

from ..._core import HatzeParams
from .muscle_table import MaterialLaw, MuscleTable

__all__ = [
    "ArmModel",
    "ArmMuscle",
    "MaterialLaw",
    "PRESETS",
    "arm_model",
    "ehtm_arm_v2",
    "fit_line_to_length_polynomial",
    "kistemaker_arm",
    "load_arm26_table",
    "load_ehtm_table",
]

HUMERUS = "humerus"
FOREARM = "forearm"
_BODIES = (HUMERUS, FOREARM)


def _unit(vector):
    vector = np.asarray(vector, dtype=float)
    return vector / np.linalg.norm(vector)


def _rotation(axis, angle):
    """Rotation matrices (..., 3, 3) about the unit ``axis`` by ``angle`` [rad] (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    angle = np.asarray(angle, dtype=float)[..., None, None]
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


@dataclass(frozen=True)
class ArmMuscle:
    """One straight-line muscle: its path and its rigid-tendon Hill data.

    points: ((body, (x, y, z)), ...) from origin over via points to insertion;
    body is "humerus" (fixed, the model frame) or "forearm" (forearm frame,
    which coincides with the humerus frame shifted to the elbow at 0 flexion)
    [m]. max_force [N], optimal_fiber_length [m], tendon_slack_length [m].
    role: "flexor" or "extensor" (used for reporting and by the feedforward
    co-contraction; the moment arm sign is what the physics uses).
    """

    name: str
    role: str
    points: Tuple[Tuple[str, Tuple[float, float, float]], ...]
    max_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    source: str = ""

    def __post_init__(self):
        if self.role not in ("flexor", "extensor"):
            raise ValueError(f"muscle {self.name!r}: role = {self.role!r} must be 'flexor' or 'extensor'")
        if len(self.points) < 2:
            raise ValueError(f"muscle {self.name!r}: needs >= 2 path points, got {len(self.points)}")
        for i, (body, _) in enumerate(self.points):
            if body not in _BODIES:
                raise ValueError(f"muscle {self.name!r}: points[{i}] body = {body!r} must be one of {_BODIES}")
        for name in ("max_force", "optimal_fiber_length"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"muscle {self.name!r}: {name} = {value!r} must be finite and > 0")
        if not (math.isfinite(self.tendon_slack_length) and self.tendon_slack_length >= 0):
            raise ValueError(
                f"muscle {self.name!r}: tendon_slack_length = {self.tendon_slack_length!r} must be finite and >= 0"
            )

    @property
    def reference_length(self):
        """L = l_opt + l_ts [m]: the path length at optimal fibre length (the element's l_opt)."""
        return self.optimal_fiber_length + self.tendon_slack_length


@dataclass(frozen=True)
class ArmModel:
    """A 1-DOF elbow: fixed humerus, forearm+hand on a revolute joint, straight-line muscles.

    Frame: the humerus frame (the model frame, base of the multibody tree).
    elbow_origin [m] and elbow_axis (unit) in that frame; the forearm frame
    coincides with it shifted to elbow_origin at 0 flexion and turns by the
    flexion angle q [rad] about elbow_axis. forearm_mass [kg], forearm_com [m]
    (forearm frame), forearm_inertia [kg m^2] about the COM (forearm axes).
    elbow_stiffness [N m/rad] about elbow_rest_angle [rad]; elbow_damping
    [N m s/rad]. gravity [m/s^2] in the humerus frame. Controller defaults:
    kp (dimensionless), kd [s] (both per fibre l_opt, paper Eq. 2), delay [s],
    mode ("paper" or "ehtm"). initial_angle [rad].
    """

    name: str
    muscles: Tuple[ArmMuscle, ...]
    elbow_origin: Tuple[float, float, float]
    elbow_axis: Tuple[float, float, float]
    forearm_mass: float
    forearm_com: Tuple[float, float, float]
    forearm_inertia: Tuple[Tuple[float, float, float], ...]
    elbow_stiffness: float
    elbow_rest_angle: float
    elbow_damping: float = 0.0
    gravity: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    material: MaterialLaw = field(default_factory=MaterialLaw)
    hatze: HatzeParams = field(default_factory=HatzeParams)
    kp: float = 3.0
    kd: float = 0.1
    delay: float = 0.025
    mode: str = "paper"
    initial_angle: float = math.radians(45.0)
    angle_range: Tuple[float, float] = (0.0, math.radians(155.0))
    humerus_mass: float = 2.1
    humerus_com: Tuple[float, float, float] = (0.0, -0.146, 0.0)
    humerus_inertia: Tuple[float, float, float] = (0.024, 0.002, 0.024)
    notes: str = ""

    def __repr__(self):
        """Name, muscle counts and the key dimensions (each field is one attribute away)."""
        n_flexors = int(np.count_nonzero(self.flexors))
        low, high = np.degrees(self.angle_range)
        return (
            f"ArmModel(name={self.name!r}, n_muscles={self.n_muscles} ({n_flexors} flexors, "
            f"{self.n_muscles - n_flexors} extensors), forearm_mass={self.forearm_mass:.4g} kg, "
            f"elbow range {low:.4g}-{high:.4g} deg, initial {math.degrees(self.initial_angle):.4g} deg, "
            f"kp={self.kp:.4g}, kd={self.kd:.4g} s, delay={self.delay:.4g} s, mode={self.mode!r})"
        )

    # ----- derived data -------------------------------------------------
    @property
    def n_muscles(self):
        return len(self.muscles)

    @property
    def muscle_names(self):
        """Muscle names, in model order."""
        return [m.name for m in self.muscles]

    @property
    def flexors(self):
        """Boolean mask (n_muscles,): True for flexors."""
        return np.array([m.role == "flexor" for m in self.muscles])

    @property
    def axis(self):
        return _unit(self.elbow_axis)

    @property
    def optimal_fiber_length(self):
        """Fibre optimal lengths l_opt [m] (n_muscles,)."""
        return np.array([m.optimal_fiber_length for m in self.muscles])

    @property
    def tendon_slack_length(self):
        """Rigid tendon lengths l_ts [m] (n_muscles,)."""
        return np.array([m.tendon_slack_length for m in self.muscles])

    @property
    def reference_length(self):
        """Element reference lengths L = l_opt + l_ts [m] (n_muscles,): the controller's ``l_opt``."""
        return self.optimal_fiber_length + self.tendon_slack_length

    @property
    def max_force(self):
        """F_max [N] (n_muscles,)."""
        return np.array([m.max_force for m in self.muscles])

    @property
    def area(self):
        """PCSA = F_max / PIS [m^2] (n_muscles,)."""
        return self.max_force / self.material.pis

    @property
    def gain_scale(self):
        """L / l_opt (n_muscles,): converts fibre-normalised gains (paper Eq. 2) to the element's."""
        return self.reference_length / self.optimal_fiber_length

    @property
    def elbow_inertia(self):
        """Moment of inertia of the forearm+hand about the elbow axis [kg m^2] (parallel axis)."""
        a = self.axis
        com = np.asarray(self.forearm_com)
        d = com - a * (com @ a)
        return float(a @ np.asarray(self.forearm_inertia) @ a + self.forearm_mass * (d @ d))

    # ----- geometry ---------------------------------------------------
    def point_positions(self, angle, muscle):
        """Path points of ``muscle`` (index) in the humerus frame [m], shape angle.shape + (n_points, 3)."""
        angle = np.asarray(angle, dtype=float)
        rot = _rotation(self.axis, angle)
        origin = np.asarray(self.elbow_origin)
        out = []
        for body, p in self.muscles[muscle].points:
            p = np.asarray(p, dtype=float)
            if body == HUMERUS:
                out.append(np.broadcast_to(p, angle.shape + (3,)))
            else:
                out.append(origin + rot @ p)
        return np.stack(out, axis=-2)

    @cached_property
    def _path_tables(self):
        """Concatenated path points (n_points, 3), forearm flags, segment ends and owning muscle."""
        points, on_forearm, first, second, owner = [], [], [], [], []
        for i, muscle in enumerate(self.muscles):
            start = len(points)
            for body, p in muscle.points:
                points.append(p)
                on_forearm.append(body == FOREARM)
            for k in range(start, len(points) - 1):
                first.append(k)
                second.append(k + 1)
                owner.append(i)
        return (
            np.asarray(points, dtype=float),
            np.asarray(on_forearm),
            np.asarray(first),
            np.asarray(second),
            np.asarray(owner),
        )

    def _length_and_derivative(self, angle):
        angle = np.asarray(angle, dtype=float)
        points, on_forearm, first, second, owner = self._path_tables
        a = self.axis
        cross = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])  # a x (.)
        rot = _rotation(a, angle)  # (..., 3, 3)
        turned = np.einsum("...ij,pj->...pi", rot, points)  # forearm points turned, (..., n_points, 3)
        pos = np.where(on_forearm[:, None], np.asarray(self.elbow_origin) + turned, points)
        vel = np.where(on_forearm[:, None], turned @ cross.T, 0.0)  # d position / d q
        seg = pos[..., second, :] - pos[..., first, :]
        seg_len = np.sqrt(np.sum(seg * seg, axis=-1))
        seg_rate = np.sum(seg * (vel[..., second, :] - vel[..., first, :]), axis=-1) / seg_len
        select = (owner[:, None] == np.arange(self.n_muscles)).astype(float)  # (n_segments, n_muscles)
        return seg_len @ select, seg_rate @ select

    def muscle_lengths(self, angle):
        """Path lengths [m], shape angle.shape + (n_muscles,); angle: elbow flexion [rad]."""
        return self._length_and_derivative(angle)[0]

    def moment_arms(self, angle):
        """Moment arms r = -dl/dq [m], shape angle.shape + (n_muscles,) (flexors > 0, docs/equations.md#feedforward)."""
        return -self._length_and_derivative(angle)[1]

    def fiber_stretch(self, angle):
        """Fibre stretch (l - l_ts) / l_opt, shape angle.shape + (n_muscles,)."""
        return (self.muscle_lengths(angle) - self.tendon_slack_length) / self.optimal_fiber_length

    def joint_torque(self, angle, velocity=0.0):
        """Elbow spring and damper torque [N m] (flexion positive) at angle [rad], velocity [rad/s]."""
        angle = np.asarray(angle, dtype=float)
        return -self.elbow_stiffness * (angle - self.elbow_rest_angle) - self.elbow_damping * np.asarray(velocity)

    def gravity_torque(self, angle):
        """Torque of gravity on the forearm about the elbow [N m] (flexion positive), angle [rad]."""
        angle = np.asarray(angle, dtype=float)
        rot = _rotation(self.axis, angle)
        com = rot @ np.asarray(self.forearm_com)
        torque = np.cross(com, self.forearm_mass * np.asarray(self.gravity, dtype=float))
        return torque @ self.axis

    # ----- materials and controller ------------------------------------
    @cached_property
    def muscle_table(self):
        """The muscles' Hill data as a ``MuscleTable`` (pennation 0: the arm data sets' lines carry none)."""
        return MuscleTable(
            tuple(self.muscle_names),
            self.max_force,
            self.optimal_fiber_length,
            self.tendon_slack_length,
            np.zeros(self.n_muscles),
        )

    def materials(self):
        """The MAT_156 materials (one per muscle), in path stretch (rigid tendon, module docstring)."""
        return self.muscle_table.materials(self.material)

    def hatze_params(self):
        """Hatze parameters, one per muscle."""
        return [self.hatze] * self.n_muscles

    def static_force_coefficients(self, angle):
        """(active, passive) [N] per muscle at angle [rad] with zero velocity:
        F = active * a + passive, from the MAT_156 law itself (docs/equations.md#feedforward)."""
        return self.muscle_table.static_force_coefficients(self.muscle_lengths(angle), self.material)

    def controller(
        self, kp=None, kd=None, delay=None, mode=None, calcium_init="steady", delay_slots=32, integrator="exact"
    ):
        """An ``ephc.Controller`` for this model's muscles.

        kp (dimensionless) and kd [s] are per fibre optimal length (paper Eq. 2;
        scalars or (n_muscles,)), defaults the model's; they are multiplied by
        ``gain_scale`` because the element's reference length is L. delay [s].
        """
        return self.muscle_table.controller(
            self.material,
            self.hatze_params(),
            kp=self.kp if kp is None else kp,
            kd=self.kd if kd is None else kd,
            delay=self.delay if delay is None else delay,
            mode=self.mode if mode is None else mode,
            calcium_init=calcium_init,
            delay_slots=delay_slots,
            integrator=integrator,
        )

    def to_multibody(self):
        """The model as an ``ephc.multibody.Model``: a fixed humerus (the base frame), the forearm on a
        revolute elbow (dof "forearm", q = flexion [rad]), the muscle paths in model order and a marker
        "hand" 0.263 m distal of the elbow on the forearm axis (forearm length, Kistemaker family)."""
        from ... import multibody

        mb = multibody.Model(gravity=self.gravity)
        mb.add_body(
            HUMERUS,
            parent=None,
            joint="fixed",
            origin=(0.0, 0.0, 0.0),
            mass=self.humerus_mass,
            com=self.humerus_com,
            inertia=self.humerus_inertia,
        )
        mb.add_body(
            FOREARM,
            parent=HUMERUS,
            joint="revolute",
            axis=self.axis,
            origin=self.elbow_origin,
            mass=self.forearm_mass,
            com=self.forearm_com,
            inertia=np.asarray(self.forearm_inertia),
            stiffness=self.elbow_stiffness,
            damping=self.elbow_damping,
            rest_angle=self.elbow_rest_angle,
        )
        for m in self.muscles:
            mb.add_muscle_path(m.name, [(body, p) for body, p in m.points])
        com = np.asarray(self.forearm_com)
        mb.add_marker("hand", FOREARM, tuple(0.263 * com / np.linalg.norm(com)))
        return mb

    def with_options(self, **changes):
        """A copy with fields replaced (e.g. ``gravity=(0, -9.81, 0)``)."""
        return replace(self, **changes)


# ---------------------------------------------------------------------------
# Kistemaker-type arm on Arm26 geometry
# ---------------------------------------------------------------------------

#: Arm26 (arm26.osim): shoulder joint location in the base (thorax/scapula) frame [m];
#: at r_shoulder_elev = 0 the humerus frame is the base frame shifted by it.
ARM26_SHOULDER_IN_BASE = (-0.017545, -0.007, 0.17)
#: Arm26 r_elbow joint location in the humerus frame [m] and its axis.
ARM26_ELBOW_ORIGIN = (0.0061, -0.2904, -0.0123)
ARM26_ELBOW_AXIS = (0.04940001, 0.03660001, 0.99810825)
#: Length of the paper's supplementary rigid beam on the ulna for the triceps [m] (paper, Fig. 3 text).
OLECRANON_LEVER = 0.020


def _base_to_humerus(p):
    return tuple(float(v - s) for v, s in zip(p, ARM26_SHOULDER_IN_BASE))


def _joint_plane_frame():
    """Unit vectors (anterior, proximal) perpendicular to the Arm26 elbow axis."""
    a = _unit(ARM26_ELBOW_AXIS)
    proximal = _unit(np.array([0.0, 1.0, 0.0]) - a[1] * a)
    anterior = np.cross(proximal, a)
    return anterior, proximal


def _planar_point(anterior_offset, proximal_offset):
    """A point in the plane through the elbow perpendicular to its axis, relative to the joint centre [m]."""
    anterior, proximal = _joint_plane_frame()
    return anterior * anterior_offset + proximal * proximal_offset


#: Brachioradialis straight line in the joint plane [m]: origin (anterior, proximal) relative to the
#: elbow centre on the humerus and insertion (anterior, proximal) in the forearm frame, fitted by
#: ``fit_line_to_length_polynomial`` to the Kistemaker MEF length polynomial (docs/arm_model.md).
BRACHIORADIALIS_ORIGIN_PLANAR = (0.0030, 0.0330)
BRACHIORADIALIS_INSERTION_PLANAR = (-0.0200, -0.2500)
#: Kistemaker et al. 2006 Table 4.3B (via MotorNet and Haeufle's macroscopic-muscle-model):
#: l_MTU(theta) = a0 + a1 theta + a2 theta^2 (theta elbow flexion [rad]); moment arm = -(a1 + 2 a2 theta).
KISTEMAKER_MEF_POLYNOMIAL = (0.2859, -0.014, -4.0e-3)
#: Fit bounds: origin anterior [3 mm, 50 mm] (a flexor over the whole range), proximal [30, 300] mm;
#: insertion anterior [-20, 40] mm (inside the forearm), distal [100, 263] mm (forearm length 0.263 m).
BRACHIORADIALIS_FIT_BOUNDS = ((0.003, 0.03, -0.02, -0.263), (0.05, 0.30, 0.04, -0.10))


def _planar_line(params, angle):
    """Length [m] and moment arm [m] of the planar line (origin on the humerus, insertion on the forearm)."""
    xo, yo, xi, yi = params
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    ix, iy = xi * c - yi * s, xi * s + yi * c
    dix, diy = -xi * s - yi * c, xi * c - yi * s
    dx, dy = ix - xo, iy - yo
    length = np.hypot(dx, dy)
    return length, -(dx * dix + dy * diy) / length


def fit_line_to_length_polynomial(
    polynomial=KISTEMAKER_MEF_POLYNOMIAL,
    angles_deg=None,
    length_scale=0.005,
    moment_arm_scale=0.002,
    bounds=BRACHIORADIALIS_FIT_BOUNDS,
):
    """Least-squares planar straight line through the elbow plane matching a length polynomial.

    Minimises sum(((l - l_poly)/length_scale)^2 + ((r - r_poly)/moment_arm_scale)^2)
    over ``angles_deg`` (elbow flexion [deg]; default 0 to 155 in steps of 5); returns the parameters
    (origin anterior, origin proximal, insertion anterior, insertion proximal) [m]
    and the maximum length and moment-arm errors [m]. This is how
    BRACHIORADIALIS_*_PLANAR were obtained (scipy.optimize.least_squares).
    """
    from scipy.optimize import least_squares

    theta = np.radians(np.arange(0.0, 156.0, 5.0) if angles_deg is None else angles_deg)
    a0, a1, a2 = polynomial
    target_length = a0 + a1 * theta + a2 * theta**2
    target_arm = -(a1 + 2.0 * a2 * theta)

    def residual(p):
        length, arm = _planar_line(p, theta)
        return np.concatenate([(length - target_length) / length_scale, (arm - target_arm) / moment_arm_scale])

    fit = least_squares(residual, x0=[0.01, 0.08, 0.01, -0.22], bounds=bounds, xtol=1e-12, ftol=1e-12)
    length, arm = _planar_line(fit.x, theta)
    return fit.x, float(np.max(np.abs(length - target_length))), float(np.max(np.abs(arm - target_arm)))


#: OpenSim 4.6 Arm26 musculotendon lengths at 45 deg elbow flexion (shoulder 0) [m], from
#: arm26_elbow_moment_arms_lengths.csv (with wrapping). The straight paths keep Arm26's fibre length at
#: the hold posture: l_ts = l_ts(Arm26) + L_straight(45 deg) - L_OpenSim(45 deg) (docs/decisions.md#arm-straight-paths).
ARM26_LENGTH_AT_45 = {
    "BIClong": 0.407164,
    "BICshort": 0.324276,
    "BRA": 0.136691,
    "TRIlong": 0.295978,
    "TRIlat": 0.184980,
    "TRImed": 0.172607,
}
#: Arm26 tendon slack lengths [m] (arm26.osim).
ARM26_TENDON_SLACK = {
    "BIClong": 0.2723,
    "BICshort": 0.1923,
    "BRA": 0.0535,
    "TRIlong": 0.143,
    "TRIlat": 0.098,
    "TRImed": 0.0908,
}
#: Reference posture of that calibration [rad].
ARM26_CALIBRATION_ANGLE = math.radians(45.0)


def _recalibrated(muscles):
    """Muscles with Arm26 tendon slack lengths shifted by the path-length change at 45 deg."""
    probe = ArmModel(
        name="probe",
        muscles=tuple(muscles),
        elbow_origin=ARM26_ELBOW_ORIGIN,
        elbow_axis=ARM26_ELBOW_AXIS,
        forearm_mass=1.0,
        forearm_com=(0.0, -0.1, 0.0),
        forearm_inertia=((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0)),
        elbow_stiffness=0.0,
        elbow_rest_angle=0.0,
    )
    lengths = probe.muscle_lengths(ARM26_CALIBRATION_ANGLE)
    out = []
    for m, length in zip(muscles, lengths):
        if m.name in ARM26_TENDON_SLACK:
            m = replace(m, tendon_slack_length=ARM26_TENDON_SLACK[m.name] + float(length) - ARM26_LENGTH_AT_45[m.name])
        out.append(m)
    return tuple(out)


def _forearm_inertia(i_axis, i_long, axis, long_axis):
    """Inertia about the COM with principal moment i_axis about the joint axis, i_long about the forearm's
    long axis and i_axis about the third axis [kg m^2]."""
    e = _unit(long_axis - (long_axis @ axis) * axis)
    return i_axis * (np.eye(3) - np.outer(e, e)) + i_long * np.outer(e, e)


#: Fibre-level MAT_156 law of the Kistemaker-type arm (docs/decisions.md#arm-force-law): PIS 1 MPa and
#: SRM 5 1/s (paper Table 2); force-length: the Haeufle et al. (2014) form (docs/equations.md#mat156) with the width Haeufle
#: adapted to the Kistemaker 2006 curves (dW_asc = dW_des = 0.45; macroscopic-muscle-model
#: Library_mtu_simulink_mtu_standard_parameters.m); force-velocity: the default's (A_rel0 0.25, S_ecc 2,
#: F_ecc 1.5); passive: the law the Arm26 tendon slack lengths were calibrated with, Thelen (2003) with
#: Arm26's FmaxMuscleStrain 0.6 and KshapePassive 4, which is MAT_156's built-in exponential law
#: (SSP = 0) with SSM = 0.6, CER = 4.
KISTEMAKER_MATERIAL = MaterialLaw(
    pis=1.0e6,
    srm=5.0,
    d_w_asc=0.45,
    d_w_des=0.45,
    nu_asc=3.0,
    nu_des=1.5,
    a_rel0=0.25,
    s_ecc=2.0,
    f_ecc=1.5,
    passive_ssm=0.6,
    passive_cer=4.0,
)


def kistemaker_arm():
    """The paper's multibody validation arm (Fig. 3) on Arm26 geometry (see the module docstring).

    Muscles (order): BIClong, BICshort, BRA, BRD (flexors), TRIlong, TRIlat,
    TRImed (extensors). Gravity off (the paper's arm had none; Kistemaker's
    volunteers moved in the horizontal plane). Spring rest angle 45 deg (LS-DYNA
    joint stiffness acts from the initial configuration). Initial angle 45 deg.
    """
    axis = _unit(ARM26_ELBOW_AXIS)
    _, proximal = _joint_plane_frame()
    b = _base_to_humerus
    # Arm26 path points (arm26.osim; Holzbaur et al. 2005), base points moved to the humerus frame.
    # Triceps: Arm26 origin and proximal via point; the distal via points and the TRI wrap
    # cylinder are replaced by the paper's 20 mm lever extending the ulna proximally.
    lever_tip = tuple(float(v) for v in OLECRANON_LEVER * proximal)
    arm26 = "OpenSim Arm26 (Holzbaur et al. 2005), CC BY 3.0"
    muscles = (
        ArmMuscle(
            "BIClong",
            "flexor",
            (
                (HUMERUS, b((-0.039235, 0.00347, 0.14795))),
                (HUMERUS, b((-0.028945, 0.01391, 0.15639))),
                (HUMERUS, (0.02131, 0.01793, 0.01028)),
                (HUMERUS, (0.02378, -0.00511, 0.01201)),
                (HUMERUS, (0.01345, -0.02827, 0.00136)),
                (HUMERUS, (0.01068, -0.07736, -0.00165)),
                (HUMERUS, (0.01703, -0.12125, 0.00024)),
                (HUMERUS, (0.0228, -0.1754, -0.0063)),
                (FOREARM, (0.00751, -0.04839, 0.02179)),
            ),
            624.3,
            0.1157,
            0.2723,
            arm26,
        ),
        ArmMuscle(
            "BICshort",
            "flexor",
            (
                (HUMERUS, b((0.004675, -0.01231, 0.13475))),
                (HUMERUS, b((-0.007075, -0.04004, 0.14507))),
                (HUMERUS, (0.01117, -0.07576, -0.01101)),
                (HUMERUS, (0.01703, -0.12125, -0.01079)),
                (HUMERUS, (0.0228, -0.1754, -0.0063)),
                (FOREARM, (0.00751, -0.04839, 0.02179)),
            ),
            435.56,
            0.1321,
            0.1923,
            arm26,
        ),
        ArmMuscle(
            "BRA",
            "flexor",
            ((HUMERUS, (0.0068, -0.1739, -0.0036)), (FOREARM, (-0.0032, -0.0239, 0.0009))),
            987.26,
            0.0858,
            0.0535,
            arm26,
        ),
        ArmMuscle(
            "BRD",
            "flexor",
            (
                (
                    HUMERUS,
                    tuple(
                        float(v) for v in np.asarray(ARM26_ELBOW_ORIGIN) + _planar_point(*BRACHIORADIALIS_ORIGIN_PLANAR)
                    ),
                ),
                (FOREARM, tuple(float(v) for v in _planar_point(*BRACHIORADIALIS_INSERTION_PLANAR))),
            ),
            1422.0,
            0.092,
            0.172,
            "Kistemaker et al. 2006 MEF via MotorNet/Haeufle (values); line fitted here",
        ),
        ArmMuscle(
            "TRIlong",
            "extensor",
            (
                (HUMERUS, b((-0.05365, -0.01373, 0.14723))),
                (HUMERUS, (-0.02714, -0.11441, -0.00664)),
                (FOREARM, lever_tip),
            ),
            798.52,
            0.134,
            0.143,
            arm26 + "; 20 mm lever (paper)",
        ),
        ArmMuscle(
            "TRIlat",
            "extensor",
            ((HUMERUS, (-0.00599, -0.12646, 0.00428)), (HUMERUS, (-0.02344, -0.14528, 0.00928)), (FOREARM, lever_tip)),
            624.3,
            0.1138,
            0.098,
            arm26 + "; 20 mm lever (paper)",
        ),
        ArmMuscle(
            "TRImed",
            "extensor",
            ((HUMERUS, (-0.00838, -0.13695, -0.00906)), (HUMERUS, (-0.02601, -0.15139, -0.0108)), (FOREARM, lever_tip)),
            624.3,
            0.1138,
            0.0908,
            arm26 + "; 20 mm lever (paper)",
        ),
    )
    muscles = _recalibrated(muscles)
    com = tuple(float(v) for v in -0.179 * proximal)  # 0.179 m distal of the elbow, on the forearm axis
    inertia = _forearm_inertia(0.025, 0.001571, axis, np.array([0.0, 1.0, 0.0]))
    return ArmModel(
        name="kistemaker_arm",
        muscles=muscles,
        elbow_origin=ARM26_ELBOW_ORIGIN,
        elbow_axis=tuple(axis),
        forearm_mass=1.65,
        forearm_com=com,
        forearm_inertia=tuple(map(tuple, inertia)),
        elbow_stiffness=0.6,
        elbow_rest_angle=math.radians(45.0),
        elbow_damping=0.0,
        gravity=(0.0, 0.0, 0.0),
        material=KISTEMAKER_MATERIAL,
        hatze=HatzeParams(),
        # kp 3 and delay 25 ms: docs/equations.md#hybrid-control defaults (the paper gives no values); kd 0.3 s instead of the placeholder
        # 0.1 s placeholder, which leaves the 45 -> 145 deg movement oscillating (docs/elbow_flexion.md).
        kp=3.0,
        kd=0.3,
        delay=0.025,
        mode="paper",
        initial_angle=math.radians(45.0),
        # straight lines: the triceps on the lever are extensors from 14 deg, BRA a flexor from 8 deg
        angle_range=(math.radians(15.0), math.radians(155.0)),
        humerus_mass=1.864572,
        humerus_com=(0.0, -0.180496, 0.0),
        humerus_inertia=(0.014810, 0.004551, 0.013193),
        notes="Kistemaker-type elbow (paper Fig. 3) on Arm26 geometry",
    )


# ---------------------------------------------------------------------------
# EHTM v2.0 planar arm (LS-DYNA example simplifiedArmModelEPcontrolv2.0)
# ---------------------------------------------------------------------------

#: Elbow centre in the deck's global frame [m] (mesh.k nodes 200335/300263).
EHTM_ELBOW = (0.2369, 0.2369)
#: Initial elbow flexion of the deck [rad]: the forearm points along +y, the humerus along (1, 1).
EHTM_INITIAL_FLEXION = math.radians(45.0)
#: Switch time of stimulations and target lengths [s] (curves.k).
EHTM_SWITCH_TIME = 1.5
#: Muscle data from mat.k (Fmax [N], lCEopt [m], lSEE0 [m]) and paths from muscle_elements.k / mesh.k
#: (deck coordinates [m]; "h" = upper arm or shoulder part (both fixed), "f" = lower arm).
EHTM_MUSCLES = (
    (
        "MEF",
        "flexor",
        420.0,
        0.102,
        0.1899,
        (
            ("f", (0.22889993, 0.4789001)),
            ("f", (0.21379, 0.37498)),
            ("f", (0.211473, 0.359231)),
            ("h", (0.18599, 0.18599)),
        ),
    ),
    (
        "MEE",
        "extensor",
        1550.0,
        0.102,
        0.2048,
        (
            ("h", (0.08, 0.05)),
            ("h", (0.18, 0.15)),
            ("h", (0.241, 0.211)),
            ("h", (0.26201, 0.23017)),
            ("f", (0.25942, 0.2499)),
        ),
    ),
    (
        "BEF",
        "flexor",
        420.0,
        0.051,
        0.0948,
        (("h", (0.11, 0.13)), ("h", (0.17, 0.19)), ("h", (0.20065, 0.22)), ("f", (0.2369, 0.2619))),
    ),
    (
        "BEE",
        "extensor",
        603.0,
        0.146,
        0.2493,
        (
            ("h", (0.03, 0.01)),
            ("h", (0.1355, 0.1135)),
            ("h", (0.241, 0.217)),
            ("h", (0.26201, 0.23017)),
            ("f", (0.25942, 0.2499)),
        ),
    ),
    (
        "BB",
        "flexor",
        414.0,
        0.168,
        0.2863,
        (("f", (0.2369, 0.2889)), ("h", (0.122213, 0.173933)), ("h", (0.06487, 0.11645)), ("h", (-0.025, 0.0))),
    ),
)
#: Open-loop stimulations before / from the switch (main.k mef1.. / mef2..), model order.
EHTM_STIMULATION = ((0.0010, 0.3220, 0.12, 0.1845, 0.1845), (0.3689, 0.30605, 0.4, 0.29658, 0.4))
#: Target CE lengths lambda [m] before / from the switch (main.k lb1.. / lb2..), model order.
EHTM_TARGET_CE_LENGTH = ((0.09012, 0.06000, 0.0677, 0.07067, 0.07608), (0.05012, 0.08654, 0.0577, 0.1067, 0.05608))


def ehtm_arm_v2():
    """The EHTM v2.0 planar arm (LS-DYNA, Martynenko, Kempter, Kleinbach, Schmitt, Fehr 2018) with MAT_156.

    Model frame = the deck's global frame (upper arm fixed). The forearm frame
    is the deck's lower-arm geometry turned back by the initial 45 deg about the
    elbow, so that the coordinate is the flexion angle. Muscle order: MEF, MEE,
    BEF, BEE, BB. Haeufle curve constants from mat.k (dW 0.39, A_rel0 0.5,
    v_max = B_rel0 / A_rel0 = 10 l_opt/s, PEE L0 0.95), Hatze set of Kistemaker
    2006 (m 11.3, nu 3, rho_c = c eta = 7.2199), controller mode "ehtm",
    kp 3, kd 1 s, no delay (mat.k). The target lengths and stimulations of the
    deck are in ``EHTM_TARGET_CE_LENGTH`` (CE lengths: add l_SEE0 for path
    targets) and ``EHTM_STIMULATION``, switching at ``EHTM_SWITCH_TIME``.
    """
    ex, ey = EHTM_ELBOW
    c, s = math.cos(-EHTM_INITIAL_FLEXION), math.sin(-EHTM_INITIAL_FLEXION)

    def to_forearm(p):  # deck position at 45 deg -> forearm frame at 0 flexion
        dx, dy = p[0] - ex, p[1] - ey
        return (c * dx - s * dy, s * dx + c * dy, 0.0)

    muscles = []
    for name, role, fmax, lce_opt, lsee0, path in EHTM_MUSCLES:
        points = tuple((HUMERUS, (p[0], p[1], 0.0)) if body == "h" else (FOREARM, to_forearm(p)) for body, p in path)
        muscles.append(ArmMuscle(name, role, points, fmax, lce_opt, lsee0, "EHTM v2.0 example (BSD-3-Clause)"))
    com = to_forearm((0.2368999, 0.41589996))  # node 300612
    # *PART_INERTIA: I_zz 0.025 (lower arm), 0.024 (upper arm). The deck's I_xx = I_yy = 1e-5 (irrelevant for the
    # planar motion) violate the triangle inequality of a rigid body; ephc uses I_zz / 2 for them (realizable,
    # accepted by MuJoCo) and drops the ~1e-8 off-diagonal terms.
    inertia = np.diag([0.0125, 0.0125, 0.025])
    return ArmModel(
        name="ehtm_arm_v2",
        muscles=tuple(muscles),
        elbow_origin=(ex, ey, 0.0),
        elbow_axis=(0.0, 0.0, 1.0),
        forearm_mass=1.65,
        forearm_com=com,
        forearm_inertia=tuple(map(tuple, inertia)),
        elbow_stiffness=0.0,
        elbow_rest_angle=EHTM_INITIAL_FLEXION,
        elbow_damping=0.0,
        gravity=(0.0, 0.0, 0.0),
        material=MaterialLaw(
            pis=1.0e6,
            srm=10.0,
            d_w_asc=0.39,
            d_w_des=0.39,
            nu_asc=3.0,
            nu_des=1.5,
            a_rel0=0.5,
            s_ecc=2.0,
            f_ecc=1.5,
            pee_l0=0.95,
            nu_pee=2.5,
            f_pee=2.0,
        ),
        hatze=HatzeParams.kistemaker2006(),
        kp=3.0,
        kd=1.0,
        delay=0.0,
        mode="ehtm",
        initial_angle=EHTM_INITIAL_FLEXION,
        angle_range=(math.radians(30.0), math.radians(160.0)),
        humerus_mass=2.0999999,
        humerus_com=(0.10325, 0.10325, 0.0),
        humerus_inertia=(0.012, 0.012, 0.024),
        notes="EHTM v2.0 simplified arm with EP control, MAT_156 instead of the EHTM user material",
    )


#: Preset name -> factory.
PRESETS = {"kistemaker_arm": kistemaker_arm, "ehtm_arm_v2": ehtm_arm_v2}


def arm_model(name="kistemaker_arm"):
    """The preset ``name`` (one of PRESETS)."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(f"arm model {name!r} is unknown: must be one of {sorted(PRESETS)}") from None


# ---------------------------------------------------------------------------
# Packaged reference tables (ephc/validation/data; licences beside them)
# ---------------------------------------------------------------------------


def _data_file(*parts):
    import os

    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", *parts)


def _read_columns(path, columns):
    """The named columns of a packaged table: a dict name -> (n,) array (ephc.validation.signals.load_table)."""
    from ..signals import load_table

    values, _, _ = load_table(path, columns, columns)
    return {name: values[:, i] for i, name in enumerate(columns)}


def load_arm26_table():
    """OpenSim 4.6 Arm26 elbow table (CC BY 3.0, ephc/validation/data/arm26/ATTRIBUTION.md): a dict with
    "angle_deg" (n,) and, per Arm26 muscle name, "<name>_length" and "<name>_moment_arm" (n,) [m]
    (moment arm positive = flexor)."""
    columns = ["elbow_flex_deg"]
    columns += [name + suffix for name in ARM26_TENDON_SLACK for suffix in ("_MTU_length_m", "_elbow_moment_arm_m")]
    raw = _read_columns(_data_file("arm26", "arm26_elbow_moment_arms_lengths.csv"), columns)
    out = {"angle_deg": raw["elbow_flex_deg"]}
    for name in ARM26_TENDON_SLACK:
        out[name + "_length"] = raw[name + "_MTU_length_m"]
        out[name + "_moment_arm"] = raw[name + "_elbow_moment_arm_m"]
    return out


def load_ehtm_table():
    """Straight-line lengths and moment arms of the EHTM v2.0 arm (BSD-3-Clause,
    ephc/validation/data/ehtm_arm_v2): "angle_deg" (n,) and per muscle (MEF, MEE, BEF, BEE, BB)
    "<name>_length", "<name>_moment_arm" (n,) [m] (positive = flexor)."""
    muscles = (("MEF", "MEF"), ("MEE", "MEE"), ("BEF", "BEF_BRAC"), ("BEE", "BEE"), ("BB", "BB"))
    columns = ["elbow_flexion_deg"] + [f"{kind}_{column}_m" for _, column in muscles for kind in ("L", "r")]
    raw = _read_columns(_data_file("ehtm_arm_v2", "ehtm_arm_muscle_lengths_moment_arms.csv"), columns)
    out = {"angle_deg": raw["elbow_flexion_deg"]}
    for name, column in muscles:
        out[name + "_length"] = raw[f"L_{column}_m"]
        out[name + "_moment_arm"] = raw[f"r_{column}_m"]
    return out
