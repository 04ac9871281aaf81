#!/usr/bin/python3
"""tools/convert_hold.py on HOLD-style folders built from synthetic sequences with ground truth.

Two `handsplat synth` sequences share a seed (so frames, motion and ground truth) and differ in the noise of
their initial estimate: S_data plays HOLD's pre-training estimate (build/data.npy), S_ckpt HOLD's trained
result (a Lightning-style checkpoint and a misc file). Both are written the way HOLD's code writes them
(generator/scripts/build_dataset.py, code/src/hold/hold.py): the GL world X_w = D X_cam + normalize_shift
with a non-zero shift from the object's median, hands through cv2gl_mano about J_0(β), the object in a COLMAP
frame whose normalisation N has ρ != 1 and c != 0 (norm_mat a torch.FloatTensor, float32 rotations as HOLD's
matrix_to_axis_angle gives them), checkpoint and misc tensors tagged cuda:0 as HOLD's GPU training saves them,
trimesh meshes in misc/STEP.npy (a stand-in trimesh package with trimesh's module paths and pickled layout: the
converter must not need trimesh). Each conversion must pose every hand
vertex (LBS here, from docs/hand_model_format.md) and every object point where its source sequence had them,
to 1e-6 m, and `handsplat evaluate --initial` must score converted and source alike. Then the error messages.
Needs PyTorch (Debian python3-torch, installed by tools/setup.sh): skipped without it, failed under CI=true.
"""

import contextlib
import io
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import traceback
import types
import zlib
from collections import OrderedDict

import numpy as np

ROOT = os.path.abspath(os.environ.get("HANDSPLAT_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", "..")))
TOOL = os.path.join(ROOT, "tools", "convert_hold.py")
BINARY = os.environ.get("HANDSPLAT_BINARY", os.path.join(ROOT, "build", "handsplat"))
MODELS = os.path.join(ROOT, "data", "models")
SKIP = 77  # CTest SKIP_RETURN_CODE

try:
    import torch
except ImportError:
    torch = None
if torch is None:
    msg = "PyTorch is missing (Debian python3-torch; tools/setup.sh installs it): HOLD's fixtures need torch"
    if os.environ.get("CI") == "true":
        print("convert_hold: FAILED:", msg, "(CI=true: a skipped test fails)")
        sys.exit(1)
    print("convert_hold: SKIPPED:", msg)
    sys.exit(SKIP)
from scipy.spatial.transform import Rotation  # noqa: E402

TOL = 1e-6  # metres: float32 parameters (HOLD's checkpoint, norm_mat, PLY vertices) stay far below it
D = np.diag([1.0, -1.0, -1.0])
failures = []


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def rot(r):
    return Rotation.from_rotvec(np.asarray(r, dtype=np.float64)).as_matrix()


def log(R):
    return Rotation.from_matrix(R).as_rotvec()


def run(args, **kw):
    return subprocess.run(args, capture_output=True, text=True, **kw)


# ---------------------------------------------------------------------------------------------------------
# Readers.


def png_grey(path):
    """8-bit greyscale, non-interlaced PNG (what handsplat synth writes for masks)."""
    data = open(path, "rb").read()
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and colour == 0, f"{path}: not 8-bit grey"
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, w + 1)
    out = np.zeros((h, w), np.int32)
    for y in range(h):
        f, line = raw[y, 0], raw[y, 1:].astype(np.int32)
        prev = out[y - 1] if y else np.zeros(w, np.int32)
        cur = np.zeros(w, np.int32)
        for x in range(w):
            a = cur[x - 1] if x else 0
            b, c = prev[x], (prev[x - 1] if x else 0)
            if f == 0:
                p = 0
            elif f == 1:
                p = a
            elif f == 2:
                p = b
            elif f == 3:
                p = (a + b) // 2
            else:
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            cur[x] = (line[x] + p) & 255
        out[y] = cur
    return out.astype(np.uint8)


def png_write(path, img):
    img = np.asarray(img, dtype=np.uint8)
    h, w = img.shape[:2]
    raw = b"".join(b"\x00" + img[y].tobytes() for y in range(h))

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def ply(path):
    """Vertices and triangles of a binary little-endian PLY with scalar vertex properties."""
    with open(path, "rb") as f:
        props, count, faces_n = [], 0, 0
        element = None
        while True:
            tok = f.readline().decode().split()
            if tok[0] == "element":
                element = tok[1]
                if element == "vertex":
                    count = int(tok[2])
                else:
                    faces_n = int(tok[2])
            elif tok[0] == "property" and element == "vertex":
                props.append((tok[2], {"float": "<f4", "double": "<f8", "uchar": "u1"}[tok[1]]))
            elif tok[0] == "end_header":
                break
        v = np.frombuffer(f.read(count * np.dtype(props).itemsize), dtype=props)
        fc = np.frombuffer(f.read(faces_n * 13), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    return np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64), fc["i"].astype(np.int64)


class Hand:
    """MANO forward pass of a handsplat hand-model folder, numpy, as docs/hand_model_format.md states it."""

    def __init__(self, folder):
        self.meta = json.load(open(os.path.join(folder, "model.json")))
        a = {k: np.load(os.path.join(folder, f)).astype(np.float64) for k, f in self.meta["files"].items()}
        self.T, self.S, self.P = a["v_template"], a["shapedirs"], a["posedirs"]
        self.J, self.W, self.mean = a["j_regressor"], a["weights"], a["hands_mean"]
        self.parents = self.meta["parents"]

    def j0(self, beta):
        return self.J[0] @ (self.T + self.S @ beta)

    def vertices(self, phi, theta, beta, gamma, flat=False):
        pose = np.concatenate([phi, np.asarray(theta) + (0 if flat else self.mean)]).reshape(16, 3)
        R = rot(pose)
        shaped = self.T + self.S @ np.asarray(beta)
        J = self.J @ shaped
        feat = (R[1:] - np.eye(3)).reshape(-1)
        posed = shaped + self.P @ feat
        G = np.zeros((16, 4, 4))
        for k in range(16):
            L = np.eye(4)
            L[:3, :3] = R[k]
            L[:3, 3] = J[k] - (J[self.parents[k]] if k else 0)
            G[k] = G[self.parents[k]] @ L if k else L
        A = G.copy()
        A[:, :3, 3] -= np.einsum("kij,kj->ki", G[:, :3, :3], J)
        X = np.einsum("vk,kij->vij", self.W, A)
        return np.einsum("vij,vj->vi", X[:, :3, :3], posed) + X[:, :3, 3] + gamma


tmp = tempfile.mkdtemp(prefix="handsplat_test_convert_hold_")
# The procedural hands have their rest wrist J_0 at the origin, where turning about J_0 or about the origin
# are the same; MANO's is ~9 cm off it. Shifted copies (named as the originals, in a models folder of
# their own) make every formula that moves Φ's pivot visible.
MODELS_SRC, MODELS = MODELS, os.path.join(tmp, "models")
for s, offset in (("right", [0.095, 0.006, 0.006]), ("left", [-0.095, 0.006, 0.006])):
    dst = os.path.join(MODELS, f"procedural_{s}")
    shutil.copytree(os.path.join(MODELS_SRC, f"procedural_{s}"), dst)
    vt = np.load(os.path.join(dst, "v_template.npy"))
    np.save(os.path.join(dst, "v_template.npy"), (vt + np.array(offset, dtype=vt.dtype)).astype(vt.dtype))
HANDS = {s: Hand(os.path.join(MODELS, f"procedural_{s}")) for s in ("right", "left")}
check(all(np.linalg.norm(HANDS[s].j0(np.zeros(10))) > 0.05 for s in HANDS), "shifted hand models keep J_0 at 0")


def betas_of(h, t):
    b = np.asarray(h["betas"], dtype=np.float64)
    return b[t] if b.ndim == 2 else b


def posed(seq_dir):
    """Per frame: every hand vertex and object mesh vertex of the sequence's initial estimate, camera frame."""
    ini = json.load(open(os.path.join(seq_dir, "initial.json")))
    T = len(ini["object"]["rotation"])
    out = {}
    for s in ("right", "left"):
        h = ini[s]
        out[s] = np.array([HANDS[s].vertices(np.array(h["global_orient"][t]), h["hand_pose"][t], betas_of(h, t),
                                             np.array(h["transl"][t]), h["flat_hand_mean"]) for t in range(T)])
    o = ini["object"]
    V, _ = ply(os.path.join(seq_dir, o["mesh"]))
    out["object"] = np.array([o["scale"] * V @ rot(o["rotation"][t]).T + o["translation"][t] for t in range(T)])
    return out


# ---------------------------------------------------------------------------------------------------------
# A stand-in for trimesh, only so that misc/STEP.npy pickles as HOLD's does: a trimesh.base.Trimesh whose
# state keeps its arrays in _data (trimesh.caching.DataStore, dict 'data') as TrackedArray ndarray subclasses,
# next to a Cache bound to the store and a visual referring back to the mesh.

FAKE_TRIMESH = {
    "__init__.py": "from .base import Trimesh\n",
    "caching.py": (
        "import numpy as np\n"
        "class TrackedArray(np.ndarray):\n    pass\n"
        "class DataStore:\n    def __init__(self):\n        self.data = {}\n"
        "class Cache:\n    def __init__(self, id_function):\n        self.id_function = id_function\n"
        "        self.cache = {}\n"
    ),
    "visual/__init__.py": "",
    "visual/color.py": "class ColorVisuals:\n    def __init__(self, mesh):\n        self.mesh = mesh\n",
    "base.py": (
        "import numpy as np\n"
        "from .caching import TrackedArray, DataStore, Cache\n"
        "from .visual.color import ColorVisuals\n"
        "class Trimesh:\n"
        "    def __init__(self, vertices, faces, process=False):\n"
        "        self._data = DataStore()\n"
        "        self._cache = Cache(id_function=self._data.__hash__)\n"
        "        self._data.data['vertices'] = np.asarray(vertices, np.float64).view(TrackedArray)\n"
        "        self._data.data['faces'] = np.asarray(faces, np.int64).view(TrackedArray)\n"
        "        self.visual = ColorVisuals(self)\n"
        "        self.metadata = {}\n"
    ),
}


def obj_write(path, V, F):
    """As trimesh exports OBJ (mesh_cano/*.obj): 8 decimals, 1-based faces."""
    with open(path, "w") as f:
        f.write("# https://github.com/mikedh/trimesh\n")
        f.writelines(f"v {x:.8f} {y:.8f} {z:.8f}\n" for x, y, z in V)
        f.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F)


# ---------------------------------------------------------------------------------------------------------
# Fixtures.

T, W, H, SEED = 4, 64, 48, 7
src = {}
for name, noise in (("data", "0.5"), ("ckpt", "1")):
    d = os.path.join(tmp, f"s_{name}")
    r = run([BINARY, "synth", "--out", d, "--frames", str(T), "--size", f"{W}x{H}", "--object", "box",
             "--seed", str(SEED), "--noise", noise, "--frame-format", "png", "--models", MODELS_SRC])
    if r.returncode != 0:
        print("convert_hold: FAILED: handsplat synth:", r.stdout, r.stderr)
        sys.exit(1)
    src[name] = d
seq_json = json.load(open(os.path.join(src["data"], "sequence.json")))
ini = {k: json.load(open(os.path.join(d, "initial.json"))) for k, d in src.items()}
gt_a, gt_b = (json.load(open(os.path.join(d, "gt.json"))) for d in src.values())
check(gt_a["right"]["transl"] == gt_b["right"]["transl"], "the two synthetic sequences do not share their ground truth")
check(ini["data"]["right"]["hand_pose"] != ini["ckpt"]["right"]["hand_pose"], "the two initial estimates are equal")
want = {k: posed(d) for k, d in src.items()}

# HOLD's world (build_dataset.py, no_fixed_shift): normalize_shift = -D median + (0, 0, -1), the median over
# frames of the object points' median in the camera frame; X_cam = D (X_w - shift).
median = np.median(np.median(want["data"]["object"], axis=1), axis=0)
shift = -D @ median + np.array([0.0, 0.0, -1.0])
check(np.linalg.norm(shift) > 0.1 and np.abs(shift).min() > 0, f"normalize_shift {shift} is too trivial")
intr = seq_json["intrinsics"]
K = np.array([[intr["fx"], 0, intr["cx"] - 0.5], [0, intr["fy"], intr["cy"] - 0.5], [0, 0, 1]])
K_pad = np.eye(4)
K_pad[:3, :3] = K
extr = np.eye(4)
extr[:3, :3] = D
extr[:3, 3] = -D @ shift
# normalize_cameras: scale_mat diag(a, a, a, 1), a = 3 |camera centre| / 6, float32.
a = 3.0 * np.linalg.norm(shift) / 6.0
scale_mat = np.diag([a, a, a, 1.0]).astype(np.float32)
cameras = {}
for i in range(T):
    cameras[f"scale_mat_{i}"] = scale_mat
    cameras[f"world_mat_{i}"] = K_pad @ extr


def hold_hand(h, side):
    """cv2gl_mano then + shift: R(Φ_w) = D R(Φ_c), Γ_w = D (J_0 + Γ_c) - J_0 + shift."""
    beta = betas_of(h, 0)
    j0 = HANDS[side].j0(beta)
    phi = np.array([log(D @ rot(p)) for p in h["global_orient"]])
    gamma = np.array([D @ (j0 + np.array(g)) - j0 + shift for g in h["transl"]])
    return phi, np.array(h["hand_pose"]), gamma, beta


# The object in a COLMAP frame: metric canonical points s_c V = s_h (X_col - o), o an arbitrary origin.
COLMAP_ORIGIN = np.array([0.8, -0.35, 1.9])
OBJ_SCALE = {"data": 0.29, "ckpt": 0.31}  # HOLD's obj_scale before and after training
mesh = {}
for k, d in src.items():
    V, F = ply(os.path.join(d, ini[k]["object"]["mesh"]))
    mesh[k] = (ini[k]["object"]["scale"] * V / OBJ_SCALE[k] + COLMAP_ORIGIN, F)
lo, hi = mesh["data"][0].min(axis=0), mesh["data"][0].max(axis=0)
centre = (lo + hi) / 2
rho = np.linalg.norm(mesh["data"][0] - centre, axis=1).max()
N = np.eye(4)
N[:3, :3] /= rho
N[:3, 3] = -centre / rho
N = N.astype(np.float32).astype(np.float64)  # HOLD keeps it as a torch.FloatTensor
check(abs(rho - 1) > 0.1 and np.abs(centre).min() > 0.1, f"normalisation too trivial: rho {rho}, c {centre}")


def normalised(X):
    return X @ N[:3, :3].T + N[:3, 3]


def hold_object(o, s_h):
    """o2w in the camera frame (R_c, t_c - s_h R_c o), then build_dataset's Rt_o[1:3] *= -1 and + shift;
    the rotation through float32 as HOLD's matrix_to_axis_angle(torch.FloatTensor(...)) gives it."""
    rows = []
    for r, t in zip(o["rotation"], o["translation"]):
        Rc = rot(r)
        tc = np.array(t) - s_h * Rc @ COLMAP_ORIGIN
        rw = log(D @ Rc).astype(np.float32).astype(np.float64)
        rows.append(np.concatenate([rw, D @ tc + shift]))
    return np.array(rows)


build = os.path.join(tmp, "hold", "build")
os.makedirs(os.path.join(build, "image"))
os.makedirs(os.path.join(build, "mask"))
entities = {}
for side in ("right", "left"):
    phi, theta, gamma, beta = hold_hand(ini["data"][side], side)
    entities[side] = {"hand_poses": np.concatenate([phi, theta], axis=1), "hand_trans": gamma,
                      "mean_shape": beta.astype(np.float32)}
entities["object"] = {"obj_scale": OBJ_SCALE["data"], "pts.cano": normalised(mesh["data"][0]),
                      "norm_mat": torch.FloatTensor(N), "object_poses": hold_object(ini["data"]["object"],
                                                                                    OBJ_SCALE["data"])}
data = {"seq_name": "synth_hold", "cameras": cameras, "scene_bounding_sphere": 6.0, "max_radius_ratio": 3.0,
        "entities": entities, "normalize_shift": shift}
np.save(os.path.join(build, "data.npy"), data)
for i, f in enumerate(seq_json["frames"]):
    shutil.copyfile(os.path.join(src["data"], f["image"]), os.path.join(build, "image", f"{i:04}.png"))
    lab = np.zeros((H, W), np.uint8)
    for agent in ("right", "left", "object"):  # HOLD's order: the object label overwrites the hands
        lab[png_grey(os.path.join(src["data"], f["masks"][agent])) > 127] = {"right": 150, "left": 250, "object": 50}[agent]
    png_write(os.path.join(build, "mask", f"{i:04}.png"), lab)
check(len(np.unique(lab)) >= 3, f"label map holds only {np.unique(lab)}")
mesh_data_obj = os.path.join(tmp, "hold", "object_data_normalised.obj")
obj_write(mesh_data_obj, normalised(mesh["data"][0]), mesh["data"][1])
mesh_data_ply = os.path.join(tmp, "hold", "object_data_normalised.ply")  # ASCII, with a colour per vertex
with open(mesh_data_ply, "w") as f:
    Vn, Fn = normalised(mesh["data"][0]), mesh["data"][1]
    f.write(f"ply\nformat ascii 1.0\nelement vertex {len(Vn)}\nproperty double x\nproperty double y\n"
            f"property double z\nproperty uchar red\nelement face {len(Fn)}\n"
            "property list uchar int vertex_indices\nend_header\n")
    f.writelines(f"{x!r} {y!r} {z!r} 200\n" for x, y, z in Vn)
    f.writelines(f"3 {a} {b} {c}\n" for a, b, c in Fn)

# HOLD's trained result: logs/EXP/checkpoints/last.ckpt, misc/STEP.npy, mesh_cano/*.obj.
log_dir = os.path.join(tmp, "hold", "logs", "exp1")
for sub in ("checkpoints", "misc", "mesh_cano"):
    os.makedirs(os.path.join(log_dir, sub))
sd = OrderedDict()
gen = torch.Generator().manual_seed(0)
for side in ("right", "left"):
    phi, theta, gamma, beta = hold_hand(ini["ckpt"][side], side)
    for name, v in (("betas", beta[None]), ("global_orient", phi), ("transl", gamma), ("pose", theta)):
        sd[f"model.nodes.{side}.params.{name}.weight"] = torch.tensor(v, dtype=torch.float32)
    sd[f"model.nodes.{side}.implicit_network.lin0.weight"] = torch.randn(8, 3, generator=gen)
op = hold_object(ini["ckpt"]["object"], OBJ_SCALE["ckpt"])
sd["model.nodes.object.params.global_orient.weight"] = torch.tensor(op[:, :3], dtype=torch.float32)
sd["model.nodes.object.params.transl.weight"] = torch.tensor(op[:, 3:], dtype=torch.float32)
base = "model.nodes.object.server.object_model."
sd[base + "obj_scale"] = torch.FloatTensor([OBJ_SCALE["ckpt"]])
sd[base + "v3d_cano"] = torch.FloatTensor(entities["object"]["pts.cano"])
sd[base + "norm_mat"] = torch.FloatTensor(N)
sd[base + "denorm_mat"] = torch.inverse(sd[base + "norm_mat"])
sd["model.background.bg_implicit_network.lin0.weight"] = torch.randn(4, 4, generator=gen)
ckpt = {"epoch": 199, "global_step": 40000, "pytorch-lightning_version": "1.5.7", "state_dict": sd,
        "loops": {"fit_loop": {"state_dict": {}}}, "callbacks": {},
        "optimizer_states": [{"state": {}, "param_groups": [{"lr": 5e-5, "params": [0, 1]}]}], "lr_schedulers": []}
ckpt_path = os.path.join(log_dir, "checkpoints", "last.ckpt")


@contextlib.contextmanager
def saved_from_gpu():
    """HOLD trains on cuda:0, so its checkpoint and misc tensors record that device (loading them on a
    machine without CUDA needs map_location): tag every storage written meanwhile as cuda:0."""
    import torch.serialization as ts

    tag = ts.location_tag
    ts.location_tag = lambda storage: "cuda:0"
    try:
        yield
    finally:
        ts.location_tag = tag


with saved_from_gpu():
    torch.save(ckpt, ckpt_path)
try:
    torch.load(ckpt_path)
    check(torch.cuda.is_available(), "the checkpoint does not record cuda:0")
except RuntimeError:
    pass  # as on a CPU-only machine: plain torch.load fails, the converter must map it to the CPU

fake = os.path.join(tmp, "fake_trimesh")
for rel, text in FAKE_TRIMESH.items():
    os.makedirs(os.path.dirname(os.path.join(fake, "trimesh", rel)), exist_ok=True)
    open(os.path.join(fake, "trimesh", rel), "w").write(text)
sys.path.insert(0, fake)
import trimesh  # noqa: E402  (the stand-in)

cano = normalised(mesh["ckpt"][0])


def write_misc(path, K4):
    misc = {"object.obj_scale": sd[base + "obj_scale"], "img_paths": [f"./data/synth_hold/build/image/{i:04}.png"
                                                                      for i in range(T)],
            "K": torch.FloatTensor(K4), "w2c": torch.FloatTensor(extr), "scale": np.float32(1.0 / scale_mat[0, 0]),
            "right_cano": trimesh.Trimesh(HANDS["right"].T, np.zeros((1, 3), np.int64)),
            "left_cano": trimesh.Trimesh(HANDS["left"].T, np.zeros((1, 3), np.int64)),
            "object_cano": trimesh.Trimesh(cano, mesh["ckpt"][1])}
    with saved_from_gpu():
        np.save(path, misc)


misc_path = os.path.join(log_dir, "misc", "000040000.npy")
write_misc(misc_path, K_pad)
obj_write(os.path.join(log_dir, "mesh_cano", "mesh_cano_object_step_misc.obj"), cano, mesh["ckpt"][1])

# ---------------------------------------------------------------------------------------------------------
# Conversions, each against its source.

common = ["--right-model", os.path.join(MODELS, "procedural_right"), "--left-model",
          os.path.join(MODELS, "procedural_left"), "--hand-model", "procedural"]


sys.path.insert(0, os.path.join(ROOT, "tools"))
import convert_hold  # noqa: E402


def tool(args, subprocess_=False):
    """convert_hold.py ARGS, in this process (torch imported once) or as a script; (returncode, stderr)."""
    if subprocess_:
        r = run([sys.executable, TOOL, *args])
        return types.SimpleNamespace(returncode=r.returncode, stderr=r.stderr)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = convert_hold.main(args)
        except SystemExit as e:  # argparse
            rc = e.code
        except Exception:
            rc = "exception"
            traceback.print_exc(file=err)
    return types.SimpleNamespace(returncode=rc, stderr=err.getvalue())


def convert(name, *extra, as_script=False):
    out = os.path.join(tmp, name)
    r = tool([build, "--out", out, *common, *extra], as_script)
    check(r.returncode == 0, f"{name}: convert failed: {r.stderr}")
    check("warning" not in r.stderr, f"{name}: unexpected warning: {r.stderr}")
    return out


def attach_ground_truth(seq_dir, source):
    """Gives a converted sequence its source's ground truth, so evaluate --initial can score it."""
    for rel in ("gt.json", "gt", os.path.join("meshes", "object_gt.ply")):
        s, d = os.path.join(source, rel), os.path.join(seq_dir, rel)
        shutil.copytree(s, d) if os.path.isdir(s) else shutil.copyfile(s, d)
    p = os.path.join(seq_dir, "sequence.json")
    j = json.load(open(p))
    j["ground_truth"] = "gt.json"
    json.dump(j, open(p, "w"))


def scores(seq_dir):
    path = os.path.join(seq_dir, "scores.json")
    r = run([BINARY, "evaluate", "--initial", "--gt", seq_dir, "--models", MODELS, "--json", path])
    check(r.returncode == 0, f"evaluate --initial {seq_dir}: {r.stderr}")
    return json.load(open(path)) if r.returncode == 0 else {}


def flat(j, prefix=""):
    if isinstance(j, dict):
        return {k2: v for k, x in j.items() for k2, v in flat(x, f"{prefix}{k}.").items()}
    if isinstance(j, list):
        return {k2: v for i, x in enumerate(j) for k2, v in flat(x, f"{prefix}{i}.").items()}
    return {prefix[:-1]: j}


def compare(name, out, source, object_map=None):
    if not os.path.exists(os.path.join(out, "sequence.json")):
        check(False, f"{name}: no sequence written")
        return {"converted_from": {"object_mesh": ""}}
    seq = json.load(open(os.path.join(out, "sequence.json")))
    k = seq["intrinsics"]
    check(all(abs(k[f] - intr[f]) < 1e-9 for f in ("fx", "fy", "cx", "cy")) and k["width"] == W and k["height"] == H,
          f"{name}: intrinsics {k}, expected {intr}")
    check(seq["agents"] == ["right", "left", "object"] and seq["masks"] == "label_map", f"{name}: agents/masks")
    check(seq["frames"][3] == {"image": "image/0003.png", "label": "mask/0003.png"}, f"{name}: frames {seq['frames'][3]}")
    got, exp = posed(out), want[source]
    for agent in ("right", "left"):
        err = np.abs(got[agent] - exp[agent]).max()
        check(err < TOL, f"{name}: {agent} hand vertices off by up to {err:.3g} m (tolerance {TOL})")
    g = got["object"]
    if object_map is None:
        check(g.shape == exp["object"].shape, f"{name}: object mesh has {g.shape[1]} vertices, expected "
              f"{exp['object'].shape[1]}")
        e = exp["object"] if g.shape == exp["object"].shape else None
    else:  # the hull: each of its vertices is one of the source's, matched in frame 0
        d = np.linalg.norm(g[0][:, None] - exp["object"][0][None], axis=2)
        e = exp["object"][:, d.argmin(axis=1)]
    if e is not None:
        err = np.abs(g - e).max()
        check(err < TOL, f"{name}: object points off by up to {err:.3g} m (tolerance {TOL})")
    return seq


out = convert("c_data", "--object-mesh", mesh_data_obj, as_script=True)
compare("data.npy + --object-mesh", out, "data")
compare("data.npy + --object-mesh PLY", convert("c_data_ply", "--object-mesh", mesh_data_ply), "data")
out_hull = convert("c_hull")
compare("data.npy, hull of pts.cano", out_hull, "data", object_map=True)
out_ckpt = convert("c_ckpt", "--checkpoint", ckpt_path, "--misc", misc_path)
seq = compare("--checkpoint --misc", out_ckpt, "ckpt")
check(seq["converted_from"]["object_mesh"].endswith("000040000.npy:object_cano"), f"mesh {seq['converted_from']}")
out_obj = convert("c_ckpt_obj", "--checkpoint", ckpt_path)
seq = compare("--checkpoint, mesh_cano obj", out_obj, "ckpt")
check(seq["converted_from"]["object_mesh"].endswith("mesh_cano_object_step_misc.obj"), "mesh_cano obj not used")
out_theta = convert("c_theta", "--checkpoint", ckpt_path, "--misc", misc_path, "--hand-pose-from", "data")
j = json.load(open(os.path.join(out_theta, "initial.json"))) if os.path.exists(os.path.join(out_theta, "initial.json")) else {}
jc = json.load(open(os.path.join(out_ckpt, "initial.json"))) if os.path.exists(os.path.join(out_ckpt, "initial.json")) else {}
for side in ("right", "left") if j and jc else ():
    check(np.allclose(j[side]["hand_pose"], ini["data"][side]["hand_pose"], rtol=0, atol=1e-12),
          f"--hand-pose-from data: {side} θ is not data.npy's")
    check(j[side]["global_orient"] == jc[side]["global_orient"] and j[side]["betas"] == jc[side]["betas"],
          f"--hand-pose-from data: {side} Φ / β not the checkpoint's")

# evaluate --initial: converted and source score the same (float32 parameters move points by < 1e-7 m).
for name, out_dir, source in (("data.npy", out, "data"), ("checkpoint", out_ckpt, "ckpt")):
    if not os.path.exists(os.path.join(out_dir, "initial.json")):
        continue  # already failed
    attach_ground_truth(out_dir, src[source])
    a, b = flat(scores(src[source])), flat(scores(out_dir))
    check(a.keys() == b.keys() and len(a) > 5, f"{name}: score fields differ: {sorted(a)} vs {sorted(b)}")
    for key in a:
        if isinstance(a[key], float):
            check(abs(a[key] - b.get(key, np.inf)) <= 1e-4 * max(1.0, abs(a[key])),
                  f"{name}: evaluate --initial {key}: converted {b.get(key)}, source {a[key]}")

# ---------------------------------------------------------------------------------------------------------
# Errors and warnings.


def convert_err(name, *extra, hide_torch=False):
    args = [build, "--out", os.path.join(tmp, name), *common, *extra]
    if not hide_torch:
        return tool(args)
    # As on a machine without python3-torch: a fresh interpreter where `import torch` fails.
    code = ("import sys, runpy; sys.modules['torch'] = None; sys.argv = sys.argv[1:]; "
            "runpy.run_path(sys.argv[0], run_name='__main__')")
    return run([sys.executable, "-c", code, TOOL, *args])


r = convert_err("e_torch", hide_torch=True)
check(r.returncode == 1 and "python3-torch" in r.stderr and "Traceback" not in r.stderr,
      f"data.npy without torch: rc {r.returncode}, {r.stderr}")
# A data.npy without tensors needs no torch; a checkpoint always does.
np.save(os.path.join(build, "data.npy"), dict(data, entities=dict(entities, object=dict(entities["object"], norm_mat=N))))
r = convert_err("e_no_tensors", hide_torch=True)
check(r.returncode == 0, f"data.npy without tensors, no torch: rc {r.returncode}, {r.stderr}")
r = convert_err("e_torch_ckpt", "--checkpoint", ckpt_path, hide_torch=True)
check(r.returncode == 1 and "checkpoint" in r.stderr and "python3-torch" in r.stderr and "Traceback" not in r.stderr,
      f"checkpoint without torch: rc {r.returncode}, {r.stderr}")
np.save(os.path.join(build, "data.npy"), data)

short = dict(ckpt, state_dict=OrderedDict((k, v[:-1] if ".params." in k and "betas" not in k else v)
                                          for k, v in sd.items()))
short_path = os.path.join(tmp, "short.ckpt")
with saved_from_gpu():
    torch.save(short, short_path)
r = convert_err("e_frames", "--checkpoint", short_path)
check(r.returncode == 1 and "3 rows, expected 4" in r.stderr and "another sequence" in r.stderr,
      f"checkpoint with T - 1 frames: {r.stderr}")

bad_misc = os.path.join(tmp, "bad_misc.npy")
K_bad = K_pad.copy()
K_bad[0, 0] *= 1.1
write_misc(bad_misc, K_bad)
r = convert_err("e_misc", "--checkpoint", ckpt_path, "--misc", bad_misc)
check(r.returncode == 1 and "differs from data.npy's intrinsics" in r.stderr, f"misc with another K: {r.stderr}")

r = convert_err("e_misc_alone", "--misc", misc_path)
check(r.returncode == 1 and "--misc needs --checkpoint" in r.stderr, f"--misc alone: {r.stderr}")

left_fixed = os.path.join(tmp, "procedural_left_fixed")
shutil.copytree(os.path.join(MODELS_SRC, "procedural_left"), left_fixed)
meta = json.load(open(os.path.join(left_fixed, "model.json")))
meta["left_shapedirs_fixed"] = True
json.dump(meta, open(os.path.join(left_fixed, "model.json"), "w"))
r = convert_err("w_left", "--left-model", left_fixed)
check(r.returncode == 0 and "warning" in r.stderr and "--fix-left-shapedirs" in r.stderr,
      f"left model with fixed shapedirs: rc {r.returncode}, {r.stderr}")

r = tool([build, "--out", os.path.join(tmp, "e_model")])
check(r.returncode == 1 and "--right-model" in r.stderr, f"missing model message: {r.stderr}")

aniso = dict(data, entities=dict(entities, object=dict(entities["object"], norm_mat=torch.FloatTensor(
    np.diag([1 / rho, 1 / rho, 2 / rho, 1.0])))))
np.save(os.path.join(build, "data.npy"), aniso)
r = convert_err("e_norm")
check(r.returncode == 1 and "norm_mat" in r.stderr and "ρ I" in r.stderr, f"anisotropic norm_mat: {r.stderr}")

del cameras["world_mat_2"]
np.save(os.path.join(build, "data.npy"), data)
r = convert_err("e_camera")
check(r.returncode == 1 and "missing 'world_mat_2'" in r.stderr, f"missing camera message: {r.stderr}")

print("convert_hold:", "FAILED" if failures else "ok", f"({len(failures)} failures)")
if not failures:
    shutil.rmtree(tmp, ignore_errors=True)
sys.exit(1 if failures else 0)
