#!/usr/bin/python3
"""tools/convert_hold.py on a synthetic HOLD build/ folder made to HOLD's conventions here: the camera
frame X_cam = diag(1,-1,-1)(X_w - normalize_shift) inside world_mat_i = K [R | t], MANO parameters in
that world, an object point cloud. Checks intrinsics (half-pixel shift), that converted hand and object
parameters move points exactly as the originals followed by the camera transform, the label-map frame
list, and the error messages."""

import json
import os
import struct
import subprocess
import sys
import tempfile
import zlib

import numpy as np

ROOT = os.environ.get("HANDSPLAT_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
TOOL = os.path.join(ROOT, "tools", "convert_hold.py")
sys.path.insert(0, os.path.join(ROOT, "tools"))
import convert_hold  # noqa: E402

failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def png(path, img):
    """Minimal 8-bit greyscale or RGB PNG writer."""
    img = np.asarray(img, dtype=np.uint8)
    h, w = img.shape[:2]
    colour = 2 if img.ndim == 3 else 0
    raw = b"".join(b"\x00" + img[y].tobytes() for y in range(h))
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, colour, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


rng = np.random.default_rng(3)
tmp = tempfile.mkdtemp(prefix="handsplat_test_convert_hold_")
build = os.path.join(tmp, "build")
os.makedirs(os.path.join(build, "image"))
os.makedirs(os.path.join(build, "mask"))
T, W, H, V = 3, 64, 48, 20

# A tiny hand model folder in handsplat's format (only what J_0 needs).
model = os.path.join(tmp, "mano_right")
os.makedirs(model)
v_template = rng.normal(0, 0.05, (V, 3))
shapedirs = rng.normal(0, 0.01, (V, 3, 10))
jreg = rng.random((16, V))
jreg /= jreg.sum(axis=1, keepdims=True)
np.save(os.path.join(model, "v_template.npy"), v_template.astype(np.float32))
np.save(os.path.join(model, "shapedirs.npy"), shapedirs.astype(np.float32))
np.save(os.path.join(model, "j_regressor.npy"), jreg.astype(np.float32))

K = np.array([[500.0, 0, 31.5], [0, 510.0, 23.5], [0, 0, 1]])
D = np.diag([1.0, -1.0, -1.0])
shift = np.array([0.02, -0.1, -0.45])
cameras = {}
for i in range(T):
    Rt = np.eye(4)
    Rt[:3, :3] = D
    Rt[:3, 3] = -D @ shift
    K4 = np.eye(4)
    K4[:3, :3] = K
    cameras[f"world_mat_{i}"] = 3.0 * (K4 @ Rt)  # projection matrices are defined up to scale
    cameras[f"scale_mat_{i}"] = np.diag([0.3, 0.3, 0.3, 1.0])
hand = {"hand_poses": rng.normal(0, 0.4, (T, 48)), "hand_trans": rng.normal(0, 0.1, (T, 3)),
        "mean_shape": rng.normal(0, 1, 10)}
pts = rng.normal(0, 1, (200, 3))
pts = 0.05 * pts / np.linalg.norm(pts, axis=1, keepdims=True)
obj = {"object_poses": rng.normal(0, 0.5, (T, 6)), "obj_scale": 0.9, "pts.cano": pts, "norm_mat": np.eye(4)}
np.save(os.path.join(build, "data.npy"),
        {"seq_name": "unit", "cameras": cameras, "entities": {"right": hand, "object": obj}}, allow_pickle=True)
for i in range(T):
    png(os.path.join(build, "image", f"{i:04d}.png"), rng.integers(0, 255, (H, W, 3)))
    lab = np.zeros((H, W), np.uint8)
    lab[5:10, 5:10] = 150
    lab[20:30, 20:30] = 50
    png(os.path.join(build, "mask", f"{i:04d}.png"), lab)

out = os.path.join(tmp, "seq")
r = subprocess.run([sys.executable, TOOL, build, "--out", out, "--right-model", model], capture_output=True, text=True)
check(r.returncode == 0, f"convert failed: {r.stderr}")
seq = json.load(open(os.path.join(out, "sequence.json")))
ini = json.load(open(os.path.join(out, "initial.json")))
k = seq["intrinsics"]
check(abs(k["fx"] - 500) < 1e-6 and abs(k["fy"] - 510) < 1e-6, f"focal {k}")
check(abs(k["cx"] - 32.0) < 1e-6 and abs(k["cy"] - 24.0) < 1e-6, f"principal point not shifted by +0.5: {k}")
check(k["width"] == W and k["height"] == H, f"size {k}")
check(seq["agents"] == ["right", "object"], f"agents {seq['agents']}")
check(seq["masks"] == "label_map" and seq["frames"][2] == {"image": "image/0002.png", "label": "mask/0002.png"},
      f"frames {seq['frames'][2]}")
check(all(os.path.exists(os.path.join(out, f["image"])) for f in seq["frames"]), "frames not copied")

R_cam, t_cam = D, -D @ shift
beta = hand["mean_shape"]
J0 = jreg[0] @ (v_template + shapedirs @ beta)
h = ini["right"]
check(h["flat_hand_mean"] is False and np.allclose(h["betas"], beta), "betas / flat_hand_mean")
x = rng.normal(0, 0.05, (50, 3))  # points in the posed-but-unplaced hand space
for i in range(T):
    Rw = convert_hold.rodrigues(hand["hand_poses"][i, :3])
    vw = (x - J0) @ Rw.T + J0 + hand["hand_trans"][i]
    want = vw @ R_cam.T + t_cam
    Rc = convert_hold.rodrigues(h["global_orient"][i])
    got = (x - J0) @ Rc.T + J0 + np.array(h["transl"][i])
    check(np.abs(got - want).max() < 1e-9, f"hand frame {i}: max error {np.abs(got - want).max()}")
    check(np.allclose(h["hand_pose"][i], hand["hand_poses"][i, 3:]), f"theta frame {i}")
    o = ini["object"]
    X = pts[:10]
    xw = 0.9 * X @ convert_hold.rodrigues(obj["object_poses"][i, :3]).T + obj["object_poses"][i, 3:]
    want = xw @ R_cam.T + t_cam
    got = o["scale"] * X @ convert_hold.rodrigues(o["rotation"][i]).T + np.array(o["translation"][i])
    check(np.abs(got - want).max() < 1e-9, f"object frame {i}: max error {np.abs(got - want).max()}")
mesh = open(os.path.join(out, ini["object"]["mesh"]), "rb").read()
check(mesh.startswith(b"ply\nformat binary_little_endian 1.0"), "object mesh is not a binary PLY")
check(b"element face" in mesh, "object mesh has no faces")

# Errors: the hand model is required; a missing camera is named.
r = subprocess.run([sys.executable, TOOL, build, "--out", os.path.join(tmp, "o2")], capture_output=True, text=True)
check(r.returncode == 1 and "--right-model" in r.stderr, f"missing model message: {r.stderr}")
del cameras["world_mat_2"]
np.save(os.path.join(build, "data.npy"), {"cameras": cameras, "entities": {"right": hand}}, allow_pickle=True)
r = subprocess.run([sys.executable, TOOL, build, "--out", os.path.join(tmp, "o3"), "--right-model", model],
                   capture_output=True, text=True)
check(r.returncode == 1 and "missing 'world_mat_2'" in r.stderr, f"missing camera message: {r.stderr}")

print("convert_hold:", "FAILED" if failures else "ok", f"({len(failures)} failures)")
if not failures:
    import shutil
    shutil.rmtree(tmp, ignore_errors=True)
sys.exit(1 if failures else 0)
