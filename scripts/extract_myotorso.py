"""Extract the MyoTorso muscle paths at the neutral posture into ephc package data.

Reads a copy of MyoHub/myo_sim's torso/ folder (Apache-2.0; not shipped: SRC_DIR, default
$EPHC_SHARED_DATA/occupant/lumbar_myotorso/torso),
strips meshes and the missing head/scene includes, loads it with MuJoCo, and writes
python/ephc/validation/data/occupant/lumbar_myotorso/myotorso_muscles.csv: per muscle its
MuJoCo actuator parameters and per path point the MyoTorso body and the point's
position in the MuJoCo world frame at qpos = 0 (x anterior, y left, z up: the
ephc vehicle frame, because the sacrum carries a 90 deg turn about x from the
OpenSim y-up frame). Where a path wraps, MuJoCo's tangent points on the wrapping
geometry at neutral become via points fixed on that geometry's body (ephc paths
are straight lines through points), so the neutral length is MuJoCo's. Also writes the neutral body frames (origin and COM of
each MyoTorso body, mass, inertia about the COM in world axes) and the joint
centres into myotorso_bodies.csv, and the moment arms of the shipped XML about its
three virtual coordinates at neutral (myotorso_xml_moment_arms_neutral.csv, see
``coupled_moment_arms``): the like-with-like reference for the lumped model,
because the shipped table myotorso_lumbar_moment_arms_neutral.csv cannot be
reproduced from the shipped XML (docs/occupant_model.md, "Moment-arm check").

Run (needs the test-only dependency mujoco):
    python scripts/extract_myotorso.py [SRC_DIR] [OUT_DIR]
"""

import os
import re
import sys
import tempfile

import numpy as np

SRC = (
    sys.argv[1]
    if len(sys.argv) > 1 and __name__ == "__main__"
    else os.path.join(os.environ.get("EPHC_SHARED_DATA", "/work/shared/data"), "occupant", "lumbar_myotorso", "torso")
)
OUT = (
    sys.argv[2]
    if len(sys.argv) > 2 and __name__ == "__main__"
    else os.path.join(
        os.path.dirname(__file__), "..", "python", "ephc", "validation", "data", "occupant", "lumbar_myotorso"
    )
)


def stripped(text):
    text = re.sub(r"<mesh [^>]*/>", "", text)
    text = re.sub(r"<geom [^>]*type=\"mesh\"[^>]*/>", "", text)
    text = re.sub(r"<include file=\"[^\"]*myohead[^\"]*\"/>", "", text)
    text = re.sub(r"<material [^>]*/>", "", text)
    text = re.sub(r"<texture [^>]*/>", "", text)
    text = text.replace('material="mat_myotorso"', "").replace('material="MatSkin_myotorso"', "")
    return text


def load():
    import mujoco

    tmp = tempfile.mkdtemp()
    for name in ("myotorso_assets.xml", "myotorso_chain.xml"):
        with open(os.path.join(SRC, "assets", name)) as f:
            text = stripped(f.read())
        with open(os.path.join(tmp, name), "w") as f:
            f.write(text)
    main = (
        '<mujoco model="myotorso_stripped"><include file="myotorso_assets.xml"/><worldbody>'
        '<body name="Torso" pos="-.025 0.1 0.9"><include file="myotorso_chain.xml"/></body>'
        "</worldbody></mujoco>"
    )
    path = os.path.join(tmp, "main.xml")
    with open(path, "w") as f:
        f.write(main)
    model = mujoco.MjModel.from_xml_path(path)
    return mujoco, model


VIRTUAL = ("flex_extension", "lat_bending", "axial_rotation")


def coupling_matrix(mujoco, model):
    """(3, nv): d qvel / d theta for the three virtual coordinates, from the model's own joint equality
    constraints (joint1 = polycoef[1] * joint2, the linear term; polycoef[0], [2:] are 0 in MyoTorso, checked)."""
    C = np.zeros((3, model.nv))
    for k, name in enumerate(VIRTUAL):
        C[k, model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = 1.0
    for e in range(model.neq):
        if model.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT or model.eq_obj2id[e] < 0:
            continue  # Abs_t1/Abs_t2 locked at 0: no virtual coordinate
        coef = model.eq_data[e, :5]
        if coef[0] != 0.0 or np.any(coef[2:] != 0.0):
            raise ValueError(f"equality {e}: polycoef {coef} is not linear through 0")
        j2 = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.eq_obj2id[e])
        C[VIRTUAL.index(j2), model.jnt_dofadr[model.eq_obj1id[e]]] = coef[1]
    return C


def coupled_moment_arms(mujoco, model):
    """(actuator lengths (nu,) [m], r (nu, 3) [m]) at qpos = 0: r = -dL/dtheta about the three virtual
    coordinates with every coupled joint turned by its polycoef ratio, i.e. -actuator_moment @ C^T
    (MuJoCo's actuator_moment = dL/dqvel from mj_fwdPosition; the definition of the shipped table's header)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    moment = np.zeros((model.nu, model.nv))
    mujoco.mju_sparse2dense(moment, data.actuator_moment, data.moment_rownnz, data.moment_rowadr, data.moment_colind)
    return data.actuator_length.copy(), -moment @ coupling_matrix(mujoco, model).T


def write_xml_moment_arms(mujoco, model, out):
    lengths, r = coupled_moment_arms(mujoco, model)
    with open(os.path.join(out, "myotorso_xml_moment_arms_neutral.csv"), "w") as f:
        f.write(
            "# MyoTorso (MyoHub/myo_sim torso, Apache-2.0) shipped XML, meshes stripped, loaded with MuJoCo %s "
            "by scripts/extract_myotorso.py; qpos = 0; r = -actuator_moment @ C^T about the virtual coordinates "
            "flex_extension, lat_bending, axial_rotation incl. the joint equality couplings (polycoef) "
            "[m]\n" % mujoco.__version__
        )
        f.write("actuator,MTU_length_neutral_m,r_flex_extension_m,r_lat_bending_m,r_axial_rotation_m\n")
        for a in range(model.nu):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
            f.write(f"{name},{lengths[a]:.7g},{r[a, 0]:.7g},{r[a, 1]:.7g},{r[a, 2]:.7g}\n")


def main():
    mujoco, model = load()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    os.makedirs(OUT, exist_ok=True)
    rows = []
    for a in range(model.nu):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        tendon = model.actuator_trnid[a, 0]
        adr, num = model.tendon_adr[tendon], model.tendon_num[tendon]
        points = []
        # the tendon's path at neutral as MuJoCo computed it: sites and, where it wraps, the tangent points
        # on the wrapping geometry (attached to that geometry's body); wrap_obj -1 = site, >= 0 = geom
        wadr, wnum = data.ten_wrapadr[tendon], data.ten_wrapnum[tendon]
        site_ids = [
            model.wrap_objid[w] for w in range(adr, adr + num) if model.wrap_type[w] == mujoco.mjtWrap.mjWRAP_SITE
        ]
        site_k = 0
        for k in range(wadr, wadr + wnum):
            obj = data.wrap_obj.reshape(-1)[k]
            p = data.wrap_xpos.reshape(-1, 3)[k].copy()
            if obj == -1:
                site = site_ids[site_k]
                site_k += 1
                body, kind = model.site_bodyid[site], "site"
            elif obj >= 0:
                body, kind = model.geom_bodyid[obj], "wrap"
            else:
                continue
            points.append((mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body), p, kind))
        gain = model.actuator_gainprm[a]
        lr = model.actuator_lengthrange[a]
        rows.append((name, gain[2], gain[0], gain[1], lr[0], lr[1], data.actuator_length[a], points))
    with open(os.path.join(OUT, "myotorso_muscles.csv"), "w") as f:
        f.write(
            "# MyoTorso (MyoHub/myo_sim torso, Apache-2.0) muscles extracted by scripts/extract_myotorso.py "
            "with MuJoCo %s; neutral posture (qpos = 0); points in the ephc frame (x anterior, y left, z up) [m], "
            "sites and the wrapping tangent points of MuJoCo's neutral path (kind wrap, fixed on the wrapping geometry's body); MTU_length_mujoco_m = that path's length\n"
            % mujoco.__version__
        )
        f.write(
            "muscle,force_N,range_lo,range_hi,lengthrange_lo_m,lengthrange_hi_m,MTU_length_mujoco_m,point,body,x,y,z,kind\n"
        )
        for name, force, r0, r1, l0, l1, length, points in rows:
            for k, (body, p, kind) in enumerate(points):
                f.write(
                    f"{name},{force:.6g},{r0:.6g},{r1:.6g},{l0:.6g},{l1:.6g},{length:.6g},{k},{body},"
                    f"{p[0]:.7f},{p[1]:.7f},{p[2]:.7f},{kind}\n"
                )
    with open(os.path.join(OUT, "myotorso_bodies.csv"), "w") as f:
        f.write("# MyoTorso bodies at the neutral posture (ephc frame, m, kg, kg m^2 about the COM in world axes)\n")
        f.write("body,parent,origin_x,origin_y,origin_z,mass,com_x,com_y,com_z,Ixx,Iyy,Izz,Ixy,Ixz,Iyz\n")
        for b in range(1, model.nbody):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
            parent = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.body_parentid[b])
            # inertia about the COM in world axes: R_i diag R_i^T with the inertial frame's orientation
            Rin = data.ximat[b].reshape(3, 3)
            I = Rin @ np.diag(model.body_inertia[b]) @ Rin.T
            o, c = data.xpos[b], data.xipos[b]
            f.write(
                f"{name},{parent},{o[0]:.7f},{o[1]:.7f},{o[2]:.7f},{model.body_mass[b]:.6g},{c[0]:.7f},"
                f"{c[1]:.7f},{c[2]:.7f},{I[0, 0]:.7g},{I[1, 1]:.7g},{I[2, 2]:.7g},{I[0, 1]:.7g},{I[0, 2]:.7g},"
                f"{I[1, 2]:.7g}\n"
            )
    with open(os.path.join(OUT, "myotorso_joints.csv"), "w") as f:
        f.write("# MyoTorso hinge joints at the neutral posture: world anchor [m] and unit axis (ephc frame)\n")
        f.write("joint,body,anchor_x,anchor_y,anchor_z,axis_x,axis_y,axis_z\n")
        for j in range(model.njnt):
            if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                continue
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.jnt_bodyid[j])
            a, x = data.xanchor[j], data.xaxis[j]
            f.write(f"{name},{body},{a[0]:.7f},{a[1]:.7f},{a[2]:.7f},{x[0]:.7f},{x[1]:.7f},{x[2]:.7f}\n")
    write_xml_moment_arms(mujoco, model, OUT)
    print(f"{len(rows)} muscles, {model.nbody - 1} bodies and the XML's moment arms written to {OUT}")


if __name__ == "__main__":
    main()
