"""Rigid-tendon Hill muscle data as the ephc controller sees them (shared by the arm, neck and torso models).

A ``MuscleTable`` holds, per muscle, the Hill data of an OpenSim-style
musculotendon unit: maximum isometric force F_max [N], fibre optimal length
l_opt [m], tendon slack length l_ts [m] and pennation at l_opt [rad]. The
tendon is treated as rigid (docs/decisions.md#rigid-tendon): the fibre length is
``path_length - l_ts``. The ephc controller and MAT_156 see the whole path,
so every element gets the reference length ``L = l_opt + l_ts`` (the
controller's ``l_opt``) and its force-length and passive curves and its
maximum strain rate are re-expressed in path stretch ``s = path_length / L``
so that the element's force equals the rigid-tendon fibre model's exactly
(``rate_form="engineering"``). Gains are given per fibre optimal length (paper
Eq. 2) and scaled by ``L / l_opt`` for the controller.

Pennation is carried as data (for documentation and later use); the force
law, like the arm model's, acts along the path without a cos(pennation)
factor (decision docs/decisions.md#muscle-table in docs/decisions.md).
"""

import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from ... import curves
from ..._core import Curve, HatzeParams, Mat156, mat156_stress

__all__ = ["MaterialLaw", "MuscleTable"]


@dataclass(frozen=True)
class MaterialLaw:
    """Fibre-level MAT_156 constants shared by a model's muscles (docs/equations.md#mat156).

    pis [Pa]; srm: maximum fibre strain rate [1/s]; the curve parameters are
    those of ``ephc.curves.force_length``, ``force_velocity``, ``passive``.
    passive_ssm > 0 selects MAT_156's built-in exponential passive law instead
    (SSP = 0: (exp(CER e/SSM) - 1)/(exp(CER) - 1), e = fibre strain), which is
    Thelen's (2003) passive curve with SSM = strain at F_max, CER = shape.
    """

    pis: float = 1.0e6
    srm: float = 5.0
    d_w_asc: float = 0.35
    d_w_des: float = 0.35
    nu_asc: float = 3.0
    nu_des: float = 1.5
    a_rel0: float = 0.25
    s_ecc: float = 2.0
    f_ecc: float = 1.5
    pee_l0: float = 0.9
    nu_pee: float = 2.5
    f_pee: float = 2.0
    passive_ssm: float = 0.0
    passive_cer: float = 0.0
    step: float = 0.001

    @property
    def exponential_passive(self):
        """True: MAT_156's built-in exponential passive law (SSP = 0) with SSM, CER; False: Haeufle's PEE."""
        return self.passive_ssm > 0.0


def _as_vector(name, value, n=None):
    array = np.array(value, dtype=float, copy=True).reshape(-1) if np.ndim(value) <= 1 else None
    if array is None:
        raise ValueError(f"MuscleTable: {name} must be one-dimensional, got shape {np.shape(value)}")
    if n is not None and array.shape != (n,):
        raise ValueError(f"MuscleTable: {name} must have shape ({n},) like names, got {array.shape}")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class MuscleTable:
    """Per-muscle Hill data, all arrays of shape (n,), read-only.

    names: muscle names (unique); max_force F_max [N] (> 0);
    optimal_fiber_length l_opt [m] (> 0); tendon_slack_length l_ts [m] (>= 0);
    pennation at l_opt [rad] (in [0, pi/2)).
    """

    names: Tuple[str, ...]
    max_force: np.ndarray
    optimal_fiber_length: np.ndarray
    tendon_slack_length: np.ndarray
    pennation: np.ndarray

    def __repr__(self):
        """The count, the first and last names and the ranges of forces and fibre lengths."""
        n = self.n_muscles
        if n == 0:
            return "MuscleTable(n_muscles=0)"
        names = ", ".join(map(repr, self.names)) if n <= 3 else f"{self.names[0]!r}, ..., {self.names[-1]!r}"
        return (
            f"MuscleTable(n_muscles={n}, names=[{names}], "
            f"max_force {self.max_force.min():.4g}-{self.max_force.max():.4g} N "
            f"(total {self.max_force.sum():.4g} N), "
            f"l_opt {self.optimal_fiber_length.min():.4g}-{self.optimal_fiber_length.max():.4g} m)"
        )

    def __post_init__(self):
        names = tuple(str(n) for n in self.names)
        n = len(names)
        if len(set(names)) != n:
            seen = set()
            duplicate = next(x for x in names if x in seen or seen.add(x))
            raise ValueError(f"MuscleTable: names must be unique, {duplicate!r} appears twice")
        object.__setattr__(self, "names", names)
        for field_name in ("max_force", "optimal_fiber_length", "tendon_slack_length", "pennation"):
            object.__setattr__(self, field_name, _as_vector(field_name, getattr(self, field_name), n))
        checks = (
            ("max_force", lambda v: v > 0.0, "finite and > 0 [N]"),
            ("optimal_fiber_length", lambda v: v > 0.0, "finite and > 0 [m]"),
            ("tendon_slack_length", lambda v: v >= 0.0, "finite and >= 0 [m]"),
            ("pennation", lambda v: (v >= 0.0) & (v < 0.5 * math.pi), "finite and in [0, pi/2) [rad]"),
        )
        for field_name, ok, allowed in checks:
            values = getattr(self, field_name)
            bad = ~(np.isfinite(values) & ok(values))
            if np.any(bad):
                i = int(np.argmax(bad))
                raise ValueError(
                    f"MuscleTable: {field_name}[{i}] (muscle {names[i]!r}) = {float(values[i])!r} must be {allowed}"
                )

    # ----- derived data -------------------------------------------------
    @property
    def n_muscles(self):
        """Number of muscles n."""
        return len(self.names)

    def __len__(self):
        return self.n_muscles

    @property
    def reference_length(self):
        """Element reference lengths L = l_opt + l_ts [m] (n,): the controller's ``l_opt``."""
        return self.optimal_fiber_length + self.tendon_slack_length

    @property
    def gain_scale(self):
        """L / l_opt (n,): converts fibre-normalised gains (paper Eq. 2) to the element's."""
        return self.reference_length / self.optimal_fiber_length

    def area(self, pis):
        """PCSA = F_max / PIS [m^2] (n,); pis: maximum isometric stress [Pa] (> 0)."""
        pis = float(pis)
        if not (math.isfinite(pis) and pis > 0.0):
            raise ValueError(f"MuscleTable.area: pis = {pis!r} must be finite and > 0 [Pa]")
        return self.max_force / pis

    def index(self, name):
        """Index of the muscle ``name``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"MuscleTable: no muscle named {name!r}") from None

    def select(self, indices):
        """The sub-table of the muscles ``indices`` (sequence of int or a boolean mask (n,))."""
        indices = np.arange(self.n_muscles)[np.asarray(indices)]
        return MuscleTable(
            tuple(self.names[i] for i in indices),
            self.max_force[indices],
            self.optimal_fiber_length[indices],
            self.tendon_slack_length[indices],
            self.pennation[indices],
        )

    @staticmethod
    def concatenate(*tables):
        """One table with the muscles of ``tables`` in order (names must stay unique)."""
        if not tables:
            raise ValueError("MuscleTable.concatenate: needs at least one table")
        for i, t in enumerate(tables):
            if not isinstance(t, MuscleTable):
                raise TypeError(f"MuscleTable.concatenate: tables[{i}] is {type(t).__name__}, not MuscleTable")
        return MuscleTable(
            sum((t.names for t in tables), ()),
            *(
                np.concatenate([getattr(t, f) for t in tables])
                for f in ("max_force", "optimal_fiber_length", "tendon_slack_length", "pennation")
            ),
        )

    # ----- materials and controller ------------------------------------
    def materials(self, law):
        """The MAT_156 materials (list of n ``Mat156``), in path stretch (rigid tendon, module docstring).

        law: ``MaterialLaw`` (fibre-level constants shared by all muscles).
        """
        if not isinstance(law, MaterialLaw):
            raise TypeError(f"MuscleTable.materials: law must be a MaterialLaw, got {type(law).__name__}")
        fl = curves.force_length(law.d_w_asc, law.d_w_des, law.nu_asc, law.nu_des, law.step)
        fv = curves.force_velocity(law.a_rel0, law.s_ecc, law.f_ecc, law.step)
        pe = (
            None
            if law.exponential_passive
            else curves.passive(law.pee_l0, law.nu_pee, law.f_pee, law.d_w_des, law.step)
        )
        fl_x, fl_y = np.asarray(fl.x), np.asarray(fl.y)
        pe_x, pe_y = (None, None) if pe is None else (np.asarray(pe.x), np.asarray(pe.y))
        out = []
        for l_opt, reference in zip(self.optimal_fiber_length, self.reference_length):
            ratio = float(l_opt / reference)  # d path stretch / d fibre stretch
            if law.exponential_passive:  # strain in path terms = fibre strain * ratio
                passive = dict(ssm=law.passive_ssm * ratio, cer=law.passive_cer)
            else:
                passive = dict(ssp=Curve(1.0 + (pe_x - 1.0) * ratio, pe_y))
            out.append(
                Mat156(
                    pis=law.pis,
                    srm=law.srm * ratio,
                    svs=Curve(1.0 + (fl_x - 1.0) * ratio, fl_y),
                    svr=fv,
                    rate_form="engineering",
                    **passive,
                )
            )
        return out

    def static_force_coefficients(self, path_lengths, law, materials=None):
        """(active, passive) [N], each (n,): F = active * a + passive at zero velocity, from MAT_156 itself.

        path_lengths: (n,) [m]; law: ``MaterialLaw``; materials: optional list
        from ``materials(law)`` (reused when given, to save rebuilding curves).
        """
        path_lengths = np.asarray(path_lengths, dtype=float)
        if path_lengths.shape != (self.n_muscles,):
            raise ValueError(
                f"MuscleTable.static_force_coefficients: path_lengths must have shape "
                f"({self.n_muscles},), got {path_lengths.shape}"
            )
        bad = ~(np.isfinite(path_lengths) & (path_lengths > 0.0))
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ValueError(
                f"MuscleTable.static_force_coefficients: path_lengths[{i}] (muscle "
                f"{self.names[i]!r}) = {float(path_lengths[i])!r} must be finite and > 0 [m]"
            )
        mats = self.materials(law) if materials is None else materials
        stretch = path_lengths / self.reference_length
        area = self.area(law.pis)
        active = np.empty(self.n_muscles)
        passive = np.empty(self.n_muscles)
        for i, mat in enumerate(mats):
            passive[i] = area[i] * float(mat156_stress(0.0, stretch[i], 0.0, mat))
            active[i] = area[i] * float(mat156_stress(1.0, stretch[i], 0.0, mat)) - passive[i]
        return active, passive

    def controller(
        self,
        law,
        hatze,
        kp,
        kd,
        delay,
        mode="paper",
        calcium_init="steady",
        delay_slots=32,
        integrator="exact",
        materials=None,
    ):
        """An ``ephc.Controller`` for these muscles.

        law: ``MaterialLaw``; hatze: one ``HatzeParams`` or a sequence of n;
        kp (dimensionless) and kd [s] per fibre optimal length (paper Eq. 2;
        scalars or (n,)), multiplied by ``gain_scale`` because the element's
        reference length is L; delay [s] (scalar or (n,)); mode, calcium_init,
        delay_slots, integrator as in ``ephc.Controller``.
        """
        from ...controller import Controller

        n = self.n_muscles
        hatze_list = [hatze] * n if isinstance(hatze, HatzeParams) else list(hatze)
        if len(hatze_list) != n:
            raise ValueError(f"MuscleTable.controller: hatze must be one HatzeParams or {n}, got {len(hatze_list)}")
        gains = []
        for name, value in (("kp", kp), ("kd", kd)):
            value = np.asarray(value, dtype=float)
            if value.ndim > 1 or (value.ndim == 1 and value.shape != (n,)):
                raise ValueError(f"MuscleTable.controller: {name} must be a scalar or shape ({n},), got {value.shape}")
            gains.append(np.broadcast_to(value, (n,)) * self.gain_scale)
        return Controller(
            self.reference_length,
            self.area(law.pis),
            self.materials(law) if materials is None else materials,
            hatze_list,
            kp=gains[0],
            kd=gains[1],
            delay=delay,
            delay_slots=delay_slots,
            mode=mode,
            integrator=integrator,
            calcium_init=calcium_init,
        )
