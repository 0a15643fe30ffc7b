"""Prints the torso moment-arm check (docs/occupant_model.md, "Moment-arm check"): per muscle group and side
the sums of F_max r [N m/rad] about MyoTorso's virtual coordinates (flex_extension, lat_bending,
axial_rotation, couplings included) at neutral: the shipped table, the shipped XML's own moment arms
(package data written by scripts/extract_myotorso.py) and the ephc model.

Usage:
    python scripts/torso_moment_arms.py [--nearest]   table / XML / model (--nearest: vertebrae='nearest')
    python scripts/torso_moment_arms.py --reproduce   (needs mujoco and MyoHub/myo_sim's torso/, see extract_myotorso.py) the attempts to
                                                      reproduce the shipped table from the shipped XML
"""

import os
import sys

import ephc.multibody as mb
import numpy as np
from ephc.validation.models import torso as T
from ephc.validation.signals import load_table

AXES = ("FE", "LB", "AR")


def group_sums(vertebrae="lumbar"):
    """[(group, n, table (3,), xml (3,), model (3,))] of F_max r sums [N m/rad]."""
    model = mb.Model()
    torso = T.add_torso(model, vertebrae=vertebrae)
    names, force, r_table = T.myotorso_moment_arm_table()
    xml_names, _, r_xml = T.myotorso_xml_moment_arms()
    assert xml_names == names == torso.muscle_names
    r_model = T.virtual_moment_arms(model, torso)
    groups = T.muscle_groups(names)
    out = []
    for g in sorted(set(groups)):
        idx = [i for i, x in enumerate(groups) if x == g]
        s = lambda r: (force[idx, None] * r[idx]).sum(axis=0)
        out.append((g, len(idx), s(r_table), s(r_xml), s(r_model)))
    return out


def main(vertebrae="lumbar"):
    rows = group_sums(vertebrae)
    for a, axis in enumerate(AXES):
        print(f"\n{axis} (vertebrae={vertebrae!r})\n")
        print("| group | n | table | XML | model | XML/table | model/table | model/XML |")
        print("|---|---|---|---|---|---|---|---|")
        for g, n, t, x, m in rows:
            print(
                f"| {g} | {n} | {t[a]:.1f} | {x[a]:.1f} | {m[a]:.1f} | {x[a] / t[a]:.2f} | {m[a] / t[a]:.2f} | "
                f"{m[a] / x[a]:.2f} |"
            )
    print("\ngroups within 25 % (of 18) | FE | LB | AR |\n|---|---|---|---|")
    for label, k, ref in (("model vs table", 4, 2), ("model vs XML", 4, 3), ("XML vs table", 3, 2)):
        e = np.array([np.abs(r[k] / r[ref] - 1) for r in rows])
        print(
            f"| {label} | "
            + " | ".join(f"{int((e[:, a] <= 0.25).sum())} (max {e[:, a].max():.2f})" for a in range(3))
            + " |"
        )


def reproduce():
    """The definitions tried to reproduce the shipped table from the shipped XML (MuJoCo)."""
    import mujoco

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import extract_myotorso as e

    _, m = e.load()
    d = mujoco.MjData(m)
    names, force, r_table = T.myotorso_moment_arm_table()
    table = os.path.join(T.DATA_DIR, "myotorso_lumbar_moment_arms_neutral.csv")
    l_table = load_table(table, ["MTU_length_neutral_m"], ["MTU_length_neutral_m"])[0][:, 0]
    aid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names]
    lengths, r_xml = e.coupled_moment_arms(mujoco, m)
    lengths, r_xml = lengths[aid], r_xml[aid]
    wraps = np.array(
        [
            any(
                m.wrap_type[w] != mujoco.mjtWrap.mjWRAP_SITE
                for w in range(
                    m.tendon_adr[m.actuator_trnid[a, 0]],
                    m.tendon_adr[m.actuator_trnid[a, 0]] + m.tendon_num[m.actuator_trnid[a, 0]],
                )
            )
            for a in aid
        ]
    )
    rel = lengths / l_table - 1
    print(
        f"1. neutral lengths (qpos = 0) vs MTU_length_neutral_m: |rel| median {np.median(np.abs(rel)):.3f}, "
        f"max {np.abs(rel).max():.3f}; muscles without wrapping objects ({(~wraps).sum()}, straight lines "
        f"through sites): median {np.median(np.abs(rel[~wraps])):.3f}, max {np.abs(rel[~wraps]).max():.3f}"
    )

    def all_lengths(q):
        d.qpos[:] = q
        mujoco.mj_fwdPosition(m, d)
        return d.actuator_length[aid].copy()

    def jacobian(q, h=1e-6):
        J = np.zeros((len(aid), m.nv))
        for k in range(m.nv):
            dq = np.zeros(m.nq)
            dq[k] = h
            J[:, k] = (all_lengths(q + dq) - all_lengths(q - dq)) / (2 * h)
        return J

    q = np.zeros(m.nq)
    for _ in range(12):  # damped Gauss-Newton over all 18 joints: is there any posture with these lengths?
        res = all_lengths(q) / l_table - 1
        q += 0.7 * np.linalg.lstsq(jacobian(q) / l_table[:, None], -res, rcond=None)[0]
    res = all_lengths(q) / l_table - 1
    print(
        f"2. best posture over all {m.nq} joints (Gauss-Newton, lengths relative): |rel| median "
        f"{np.median(np.abs(res)):.3f}, max {np.abs(res).max():.3f} (flex_extension {q[0]:.2f} rad): no posture"
    )
    J = jacobian(np.zeros(m.nq))
    C = e.coupling_matrix(mujoco, m)
    for a, axis in enumerate(AXES):
        cols = np.flatnonzero(C[a])
        y = r_table[:, a]
        coef = np.linalg.lstsq(-J[:, cols], y, rcond=None)[0]
        fit = np.sqrt(np.mean((y + J[:, cols] @ coef) ** 2)) / np.sqrt(np.mean(y**2))
        hand = np.sqrt(np.mean((y - r_xml[:, a]) ** 2)) / np.sqrt(np.mean(y**2))
        print(
            f"3. {axis}: polycoef coupling (= actuator_moment @ C^T, = central differences with the joints set by "
            f"hand): rms(table - XML) / rms(table) = {hand:.2f}; best free ratios {np.round(coef, 3)} on "
            f"{[mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, m.dof_jntid[c]) for c in cols]}: {fit:.2f}"
        )

    # 4. the couplings solved by the simulator instead of set by hand: the virtual joint held at +-h, the
    # equality constraints (soft, solimp 0.9999) pull the coupled joints along in mj_step (no gravity)
    def solved(k, h, steps=400):
        mujoco.mj_resetData(m, d)
        m.opt.gravity[:] = 0.0
        d.qpos[k] = h
        for _ in range(steps):
            mujoco.mj_step(m, d)
            d.qpos[k], d.qvel[k] = h, 0.0
        mujoco.mj_fwdPosition(m, d)
        return d.actuator_length[aid].copy(), d.qpos.copy()

    h = 1e-3
    for a, axis in enumerate(AXES):
        (lp, qp), (lm, qm) = solved(a, h), solved(a, -h)
        r = -(lp - lm) / (2 * h)
        ratio = (qp - qm) / (2 * h)
        cols = np.flatnonzero(C[a])[1:]
        err = np.sqrt(np.mean((r_table[:, a] - r) ** 2)) / np.sqrt(np.mean(r_table[:, a] ** 2))
        print(
            f"4. {axis}: simulator-solved couplings after 0.8 s: ratios {np.round(ratio[cols], 3)} (polycoef "
            f"{np.round(C[a, cols], 3)}), rms(table - solved) / rms(table) = {err:.2f}"
        )


if __name__ == "__main__":
    if "--reproduce" in sys.argv:
        reproduce()
    else:
        main("nearest" if "--nearest" in sys.argv else "lumbar")
