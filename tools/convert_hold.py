#!/usr/bin/python3
"""Convert HOLD's preprocessed `build/` folder into a handsplat sequence (docs/sequence_format.md).

Reads build/data.npy (a pickled dict), build/image/*.png|jpg and build/mask/*.png (HOLD's label maps:
0 background, 50 object, 150 right, 250 left) and writes sequence.json, initial.json, the object mesh
and copies of the frames and label maps, everything in the camera frame (OpenCV axes, metres).
Uses only numpy and scipy. Tested by tests/tools/test_convert_hold.py on a synthetic data.npy.

Conventions applied (each is also written to sequence.json under "converted_from"):
 1. Cameras. data["cameras"] holds per frame `world_mat_i` (4x4, P = K [R | t] of HOLD's world) and
    `scale_mat_i` (the normalisation of HOLD's neural fields). scale_mat is not needed: parameters live
    in the un-normalised world. P[:3, :4] is RQ-decomposed into K (positive diagonal) and [R | t], so
    X_cam = R X_w + t. For HOLD R = diag(1, -1, -1) and t = -R normalize_shift, i.e.
    X_cam = diag(1, -1, -1) (X_w - normalize_shift); the decomposition recovers any such frame.
 2. Intrinsics. HOLD's K follows OpenCV, where pixel (i, j) has its centre at (i, j); handsplat puts
    it at (i + 0.5, j + 0.5), so cx = K[0, 2] + 0.5 and cy = K[1, 2] + 0.5. K must be the same for all
    frames and have no skew.
 3. Hands. entities[side]["hand_poses"] [T, 48] = [Φ_w (3), θ (45)] MANO axis-angle with
    flat_hand_mean = False; "hand_trans" [T, 3] = Γ_w; "mean_shape" [10] = β (one for the clip).
    MANO's global rotation turns about the rest wrist J_0(β), so moving to the camera frame gives
    Φ_c = log(R R(Φ_w)) and Γ_c = R (J_0 + Γ_w) + t - J_0. J_0(β) = J_regressor[0] (T + S β) needs
    the hand model: --right-model / --left-model name folders in handsplat's hand-model format
    (tools/convert_mano.py writes them from the official MANO files).
 4. Object. entities["object"]["object_poses"] [T, 6] = [axis-angle (3), translation (3)] and
    "obj_scale" s map canonical points as X_w = R(r) (s X) + t; "pts.cano" [N, 3] is the canonical
    point cloud. In the camera frame the rotation is R R(r) and the translation R t + t_cam; the scale
    is unchanged. With --apply-norm-mat the canonical points are first mapped by "norm_mat"
    (homogeneous 4x4); by default it is only recorded. HOLD has no object mesh: the convex hull of
    pts.cano (scipy) is written as meshes/object_initial.ply unless --object-mesh gives one.
"""

import argparse
import json
import os
import shutil
import struct
import sys
import tempfile

import numpy as np

LABELS = {"object": 50, "right": 150, "left": 250}


class ConvertError(RuntimeError):
    pass


def rodrigues(r):
    r = np.asarray(r, dtype=np.float64)
    theta = np.linalg.norm(r)
    if theta < 1e-12:
        return np.eye(3)
    k = r / theta
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


def axis_angle(R):
    """Inverse of rodrigues, angle in [0, pi] (robust near pi through the symmetric part)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_rotvec()


def decompose_projection(P, name):
    """P (3x4) = K [R | t] with K upper triangular, positive diagonal, R a rotation."""
    import scipy.linalg

    M = P[:, :3]
    K, R = scipy.linalg.rq(M)
    signs = np.sign(np.diag(K))
    signs[signs == 0] = 1
    S = np.diag(signs)
    K = K @ S
    R = S @ R
    t = np.linalg.solve(K, P[:, 3])
    if np.linalg.det(R) < 0:  # P is defined up to sign
        R, t = -R, -t
    scale = K[2, 2]
    if abs(scale) < 1e-12:
        raise ConvertError(f"{name}: degenerate projection matrix")
    K = K / scale
    return K, R, t


def image_size(path):
    """(width, height) of a PNG or JPEG, read from its header."""
    with open(path, "rb") as f:
        head = f.read(26)
        if head[:8] == b"\x89PNG\r\n\x1a\n":
            w, h = struct.unpack(">II", head[16:24])
            return int(w), int(h)
        if head[:2] == b"\xff\xd8":
            f.seek(2)
            while True:
                marker = f.read(2)
                if len(marker) < 2 or marker[0] != 0xFF:
                    break
                length = struct.unpack(">H", f.read(2))[0]
                if marker[1] in (0xC0, 0xC1, 0xC2):
                    f.read(1)
                    h, w = struct.unpack(">HH", f.read(4))
                    return int(w), int(h)
                f.seek(length - 2, 1)
    raise ConvertError(f"{path}: not a PNG or JPEG image")


def load_hand_model_j0(folder, beta):
    """J_0(β) from a handsplat hand-model folder (v_template, shapedirs, j_regressor .npy)."""
    try:
        v = np.load(os.path.join(folder, "v_template.npy")).astype(np.float64)
        s = np.load(os.path.join(folder, "shapedirs.npy")).astype(np.float64)
        j = np.load(os.path.join(folder, "j_regressor.npy")).astype(np.float64)
    except OSError as e:
        raise ConvertError(f"{folder}: cannot read the hand model ({e})")
    if v.ndim != 2 or v.shape[1] != 3 or s.shape[:2] != v.shape or j.shape[1] != v.shape[0]:
        raise ConvertError(f"{folder}: hand model arrays have inconsistent shapes {v.shape} {s.shape} {j.shape}")
    shaped = v + s[:, :, : len(beta)] @ beta
    return j[0] @ shaped


def write_json_atomic(path, obj):
    d = os.path.dirname(path) or "."
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp_", suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(obj, f, indent=1, allow_nan=False)
        f.write("\n")
    os.replace(tmp, path)


def write_ply_atomic(path, vertices, faces):
    d = os.path.dirname(path) or "."
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp_", suffix=".ply")
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment converted from HOLD by tools/convert_hold.py\n"
        f"element vertex {len(vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    with os.fdopen(fd, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(np.asarray(vertices, dtype="<f4").tobytes())
        rows = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
        rows["n"] = 3
        rows["i"] = faces
        f.write(rows.tobytes())
    os.replace(tmp, path)


def convex_hull_mesh(points):
    from scipy.spatial import ConvexHull

    hull = ConvexHull(points)
    used = np.unique(hull.simplices)
    remap = -np.ones(len(points), dtype=np.int64)
    remap[used] = np.arange(len(used))
    faces = remap[hull.simplices]
    verts = points[used]
    centre = verts.mean(axis=0)
    # Orient every face outward (scipy's simplices have arbitrary winding).
    for k, f in enumerate(faces):
        a, b, c = verts[f]
        if np.dot(np.cross(b - a, c - a), a - centre) < 0:
            faces[k] = [f[0], f[2], f[1]]
    return verts, faces


def array(d, key, where, shape=None):
    if key not in d:
        raise ConvertError(f"data.npy: {where}: missing key '{key}'")
    a = np.asarray(d[key], dtype=np.float64)
    if shape is not None:
        if a.ndim != len(shape) or any(s != -1 and s != n for s, n in zip(shape, a.shape)):
            raise ConvertError(f"data.npy: {where}.{key}: shape {a.shape}, expected {tuple(shape)} (-1 = any)")
    if not np.all(np.isfinite(a)):
        raise ConvertError(f"data.npy: {where}.{key}: holds NaN or Inf")
    return a


def list_frames(folder):
    if not os.path.isdir(folder):
        raise ConvertError(f"{folder}: missing folder")
    names = sorted(n for n in os.listdir(folder) if n.lower().endswith((".png", ".jpg", ".jpeg")))
    if not names:
        raise ConvertError(f"{folder}: no PNG/JPG files")
    return names


def convert(build, out, right_model=None, left_model=None, object_mesh=None, apply_norm_mat=False, copy=True):
    data_path = os.path.join(build, "data.npy")
    try:
        data = np.load(data_path, allow_pickle=True).item()
    except (OSError, ValueError) as e:
        raise ConvertError(f"{data_path}: cannot read ({e})")
    if not isinstance(data, dict) or "cameras" not in data or "entities" not in data:
        raise ConvertError(f"{data_path}: expected a dict with 'cameras' and 'entities'")
    cams, ents = data["cameras"], data["entities"]
    images = list_frames(os.path.join(build, "image"))
    masks = list_frames(os.path.join(build, "mask"))
    T = len(images)
    if len(masks) != T:
        raise ConvertError(f"{build}/mask: {len(masks)} masks for {T} images in {build}/image")

    Ks, Rs, ts = [], [], []
    for i in range(T):
        key = f"world_mat_{i}"
        if key not in cams:
            raise ConvertError(f"data.npy: cameras: missing '{key}' ({T} frames in image/)")
        P = np.asarray(cams[key], dtype=np.float64)[:3, :4]
        K, R, t = decompose_projection(P, f"data.npy: cameras.{key}")
        Ks.append(K)
        Rs.append(R)
        ts.append(t)
    K0 = Ks[0]
    for i, K in enumerate(Ks):
        if np.abs(K - K0).max() > 1e-6 * max(1.0, np.abs(K0).max()):
            raise ConvertError(f"data.npy: cameras.world_mat_{i}: intrinsics differ from frame 0")
    if abs(K0[0, 1]) > 1e-6 * K0[0, 0]:
        raise ConvertError(f"data.npy: cameras.world_mat_0: skew {K0[0, 1]}, expected 0")
    width, height = image_size(os.path.join(build, "image", images[0]))

    agents = [a for a in ("right", "left", "object") if a in ents]
    if not agents:
        raise ConvertError("data.npy: entities: none of right, left, object")
    initial = {}
    notes = {}
    for side, model in (("right", right_model), ("left", left_model)):
        if side not in ents:
            continue
        e = ents[side]
        poses = array(e, "hand_poses", f"entities.{side}", (T, 48))
        trans = array(e, "hand_trans", f"entities.{side}", (T, 3))
        beta = array(e, "mean_shape", f"entities.{side}", (10,))
        if model is None:
            raise ConvertError(f"entities.{side}: --{side}-model is needed (J_0 of the hand model, convention 3)")
        j0 = load_hand_model_j0(model, beta)
        go, tr = [], []
        for i in range(T):
            Rw = rodrigues(poses[i, :3])
            go.append(axis_angle(Rs[i] @ Rw).tolist())
            tr.append((Rs[i] @ (j0 + trans[i]) + ts[i] - j0).tolist())
        initial[side] = {
            "flat_hand_mean": False,
            "global_orient": go,
            "transl": tr,
            "hand_pose": poses[:, 3:].tolist(),
            "betas": beta.tolist(),
        }
        notes[f"{side}_model"] = os.path.abspath(model)
    os.makedirs(os.path.join(out, "meshes"), exist_ok=True)
    if "object" in ents:
        e = ents["object"]
        op = array(e, "object_poses", "entities.object", (T, 6))
        scale = float(np.asarray(e.get("obj_scale", 1.0), dtype=np.float64).reshape(-1)[0])
        if not np.isfinite(scale) or scale <= 0:
            raise ConvertError(f"data.npy: entities.object.obj_scale: {scale}, expected a positive number")
        if object_mesh:
            ext = os.path.splitext(object_mesh)[1].lower()
            mesh_rel = "meshes/object_initial" + ext
            shutil.copyfile(object_mesh, os.path.join(out, mesh_rel))
        else:
            pts = array(e, "pts.cano", "entities.object", (-1, 3))
            if apply_norm_mat:
                N = array(e, "norm_mat", "entities.object", (4, 4))
                h = np.c_[pts, np.ones(len(pts))] @ N.T
                pts = h[:, :3] / h[:, 3:4]
            if len(pts) < 4:
                raise ConvertError("data.npy: entities.object.pts.cano: fewer than 4 points")
            verts, faces = convex_hull_mesh(pts)
            mesh_rel = "meshes/object_initial.ply"
            write_ply_atomic(os.path.join(out, mesh_rel), verts, faces)
        rot, tra = [], []
        for i in range(T):
            rot.append(axis_angle(Rs[i] @ rodrigues(op[i, :3])).tolist())
            tra.append((Rs[i] @ op[i, 3:] + ts[i]).tolist())
        initial["object"] = {"mesh": mesh_rel, "scale": scale, "rotation": rot, "translation": tra}
        if "norm_mat" in e:
            notes["object_norm_mat"] = np.asarray(e["norm_mat"], dtype=np.float64).tolist()
            notes["object_norm_mat_applied"] = bool(apply_norm_mat)

    frames = []
    for sub, names in (("image", images), ("mask", masks)):
        os.makedirs(os.path.join(out, sub), exist_ok=True)
        for n in names:
            src = os.path.join(build, sub, n)
            dst = os.path.join(out, sub, n)
            if copy:
                shutil.copyfile(src, dst)
            elif not os.path.exists(dst):
                os.symlink(os.path.abspath(src), dst)
    for i in range(T):
        frames.append({"image": f"image/{images[i]}", "label": f"mask/{masks[i]}"})

    write_json_atomic(os.path.join(out, "initial.json"), initial)
    seq = {
        "format": "handsplat-sequence",
        "version": 1,
        "name": str(data.get("seq_name", os.path.basename(os.path.abspath(os.path.join(build, ".."))))),
        "hand_model": "mano",
        "intrinsics": {
            "fx": float(K0[0, 0]),
            "fy": float(K0[1, 1]),
            "cx": float(K0[0, 2]) + 0.5,
            "cy": float(K0[1, 2]) + 0.5,
            "width": width,
            "height": height,
        },
        "agents": agents,
        "masks": "label_map",
        "initial": "initial.json",
        "frames": frames,
        "converted_from": {
            "tool": "tools/convert_hold.py",
            "source": os.path.abspath(build),
            "camera_rotation_frame0": Rs[0].tolist(),
            "camera_translation_frame0": ts[0].tolist(),
            "conventions": [
                "X_cam = R X_hold + t from RQ of world_mat_i (HOLD: R = diag(1,-1,-1), t = -R normalize_shift)",
                "cx, cy = K[0,2] + 0.5, K[1,2] + 0.5 (OpenCV integer pixel centres -> handsplat half-integer)",
                "hand: Phi_c = log(R R(Phi_w)), Gamma_c = R (J0 + Gamma_w) + t - J0, flat_hand_mean false",
                "object: rotation R R(r), translation R t_obj + t, scale obj_scale; mesh = convex hull of pts.cano",
            ],
            **notes,
        },
    }
    write_json_atomic(os.path.join(out, "sequence.json"), seq)
    return seq


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("build", help="HOLD's build/ folder (data.npy, image/, mask/)")
    ap.add_argument("--out", required=True, help="output sequence folder")
    ap.add_argument("--right-model", help="handsplat hand-model folder of the right MANO hand")
    ap.add_argument("--left-model", help="handsplat hand-model folder of the left MANO hand")
    ap.add_argument("--object-mesh", help="canonical object mesh (OBJ/PLY) instead of the hull of pts.cano")
    ap.add_argument("--apply-norm-mat", action="store_true", help="map pts.cano by entities.object.norm_mat")
    ap.add_argument("--symlink", action="store_true", help="link the frames instead of copying them")
    args = ap.parse_args(argv)
    try:
        os.makedirs(args.out, exist_ok=True)
        seq = convert(args.build, args.out, args.right_model, args.left_model, args.object_mesh,
                      args.apply_norm_mat, copy=not args.symlink)
    except ConvertError as e:
        print(f"convert_hold: error: {e}", file=sys.stderr)
        return 1
    print(f"wrote {args.out}: {len(seq['frames'])} frames, agents {', '.join(seq['agents'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
