#!/usr/bin/python3
"""Converts the official MANO_RIGHT.pkl / MANO_LEFT.pkl (Python-2 pickles holding chumpy objects and a
scipy sparse J_regressor) into handsplat's hand model folder (docs/hand_model_format.md), with numpy
only: chumpy and scipy classes are replaced on load by stubs that keep their pickled state.
Partners: host/models/hand_model_io.cpp (reader), tests/models/test_convert_mano.py (synthetic pickle).

Usage: /usr/bin/python3 tools/convert_mano.py MANO_RIGHT.pkl OUT_DIR [--fix-left-shapedirs]
                                                     [--fingertips T I M R P] [--float64]
The MANO files are licensed by the Max Planck Institute; never commit the converted folders.
"""
import argparse
import json
import os
import pickle
import sys
import tempfile

import numpy as np

MANO_PARENTS = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14]
# Fingertip vertices of the official mesh (thumb, index, middle, ring, pinky), as smplx's MANO layer uses.
MANO_FINGERTIPS = [744, 320, 443, 554, 671]


class ConversionError(Exception):
    pass


class _Stub:
    """Stands in for any chumpy or scipy.sparse object; keeps what the pickle gives it."""

    _module = ""
    _name = ""

    def __new__(cls, *args, **kwargs):
        obj = object.__new__(cls)
        obj.__dict__["_args"] = args
        return obj

    def __init__(self, *args, **kwargs):
        pass

    def __setstate__(self, state):
        if isinstance(state, tuple) and len(state) == 2 and isinstance(state[1], dict):
            state = {**(state[0] or {}), **state[1]}  # (dict, slots) form
        if not isinstance(state, dict):
            state = {"_state": state}
        self.__dict__.update(state)


_stub_classes = {}


def _stub_class(module, name):
    key = (module, name)
    if key not in _stub_classes:
        _stub_classes[key] = type(name, (_Stub,), {"_module": module, "_name": name})
    return _stub_classes[key]


class _Unpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if module.split(".")[0] == "chumpy" or module.startswith("scipy.sparse"):
            return _stub_class(module, name)
        return super().find_class(module, name)


def _sparse_to_dense(obj, field):
    """Rebuilds a pickled scipy.sparse matrix (csc, csr or coo) as a dense float64 array."""
    d = obj.__dict__
    shape = d.get("_shape", d.get("shape"))
    if shape is None:
        raise ConversionError(f"{field}: sparse matrix without a shape (state keys {sorted(d)})")
    rows, cols = (int(s) for s in shape)
    out = np.zeros((rows, cols))
    fmt = obj._name[:3]
    if fmt in ("csc", "csr") and all(k in d for k in ("data", "indices", "indptr")):
        data, idx, ptr = np.asarray(d["data"], np.float64), np.asarray(d["indices"]), np.asarray(d["indptr"])
        major = cols if fmt == "csc" else rows
        if len(ptr) != major + 1 or ptr[-1] > len(data):
            raise ConversionError(f"{field}: inconsistent {fmt} index arrays")
        for j in range(major):
            sl = slice(ptr[j], ptr[j + 1])
            if fmt == "csc":
                np.add.at(out[:, j], idx[sl], data[sl])
            else:
                np.add.at(out[j, :], idx[sl], data[sl])
        return out
    if fmt == "coo" and all(k in d for k in ("data", "row", "col")):
        np.add.at(out, (np.asarray(d["row"]), np.asarray(d["col"])), np.asarray(d["data"], np.float64))
        return out
    raise ConversionError(f"{field}: unsupported sparse matrix {obj._module}.{obj._name} (state keys {sorted(d)})")


def to_array(value, field, depth=0):
    """A numpy array from an ndarray, a chumpy stub (its 'x' term, recursively), a sparse stub or a list."""
    if depth > 20:
        raise ConversionError(f"{field}: chumpy object nested too deeply")
    if isinstance(value, np.ndarray):
        return value
    if isinstance(value, _Stub):
        if value._module.startswith("scipy.sparse"):
            return _sparse_to_dense(value, field)
        d = value.__dict__
        # A plain chumpy Ch keeps its value in the differentiable term 'x'; wrappers (ch.array) too.
        for key in ("x", "_x", "r", "a"):
            if key in d and d[key] is not None:
                return to_array(d[key], field, depth + 1)
        raise ConversionError(f"{field}: cannot find the array inside chumpy object {value._module}.{value._name} "
                              f"(state keys {sorted(k for k in d if not k.startswith('_'))})")
    if isinstance(value, (list, tuple)):
        return np.asarray(value)
    raise ConversionError(f"{field}: expected an array, found {type(value).__name__}")


def load_mano_pickle(path):
    with open(path, "rb") as f:
        try:
            data = _Unpickler(f, encoding="latin1").load()
        except (pickle.UnpicklingError, EOFError, ValueError, ImportError, AttributeError) as e:
            raise ConversionError(f"{path}: not a readable MANO pickle ({e})") from e
    if not isinstance(data, dict):
        raise ConversionError(f"{path}: expected a dict at the top level, found {type(data).__name__}")
    return data


def convert(data, source, fix_left_shapedirs=False, fingertips=None):
    """The arrays of our format from a MANO dict; raises ConversionError naming the field on any mismatch."""
    def get(key, shape=None, dtype=np.float64):
        if key not in data:
            raise ConversionError(f"{source}: field '{key}' is missing (found {sorted(data)})")
        a = to_array(data[key], f"{source}: field '{key}'")
        a = np.asarray(a, dtype=dtype)
        if shape is not None and (a.ndim != len(shape) or any(s not in (-1, t) for s, t in zip(shape, a.shape))):
            raise ConversionError(f"{source}: field '{key}' has shape {a.shape}, expected {tuple(shape)}")
        if dtype == np.float64 and not np.isfinite(a).all():
            raise ConversionError(f"{source}: field '{key}' contains NaN or Inf")
        return a

    v = get("v_template", (-1, 3))
    nv = v.shape[0]
    faces = get("f", (-1, 3), np.int64)
    if faces.min() < 0 or faces.max() >= nv:
        raise ConversionError(f"{source}: field 'f' has vertex ids outside 0..{nv - 1}")
    jreg = get("J_regressor", (16, nv))
    weights = get("weights", (nv, 16))
    shapedirs = get("shapedirs", (nv, 3, -1))
    if shapedirs.shape[2] < 10:
        raise ConversionError(f"{source}: field 'shapedirs' has {shapedirs.shape[2]} shape directions, expected 10")
    shapedirs = shapedirs[:, :, :10].copy()
    posedirs = get("posedirs", (nv, 3, 135))
    hands_mean = get("hands_mean", (45,))
    kintree = get("kintree_table", (2, 16), np.int64)
    parents = [int(p) for p in kintree[0]]
    parents[0] = -1  # MANO stores the root's parent as 2^32 - 1
    if parents != MANO_PARENTS or list(kintree[1]) != list(range(16)):
        raise ConversionError(f"{source}: field 'kintree_table' gives parents {parents}, expected {MANO_PARENTS}")
    if fix_left_shapedirs:
        # The distributed MANO_LEFT.pkl has the x component of its shape directions mirrored the wrong way.
        shapedirs[:, 0, :] *= -1
    tips = list(fingertips) if fingertips is not None else list(MANO_FINGERTIPS)
    if len(tips) != 5 or min(tips) < 0 or max(tips) >= nv:
        raise ConversionError(f"{source}: fingertip ids {tips} are not 5 vertex ids in 0..{nv - 1}")
    return {"v_template": v, "faces": faces, "j_regressor": jreg, "weights": weights, "shapedirs": shapedirs,
            "posedirs": posedirs, "hands_mean": hands_mean, "fingertip_ids": tips}


def side_of(path, data, v):
    """'right' or 'left' from the file name, else from the template (MANO's right hand lies at +x)."""
    base = os.path.basename(path).lower()
    if "left" in base:
        return "left"
    if "right" in base:
        return "right"
    return "right" if v[:, 0].mean() > 0 else "left"


def _save_atomic(path, array):
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".tmp_", suffix=".npy")
    with os.fdopen(fd, "wb") as f:
        np.save(f, np.ascontiguousarray(array))
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def write_model(out_dir, m, name, side, source, float64=False, fixed=False):
    os.makedirs(out_dir, exist_ok=True)
    ft = "<f8" if float64 else "<f4"
    arrays = {
        "v_template": m["v_template"].astype(ft), "faces": m["faces"].astype("<i4"),
        "j_regressor": m["j_regressor"].astype(ft), "weights": m["weights"].astype(ft),
        "shapedirs": m["shapedirs"].astype(ft), "posedirs": m["posedirs"].astype(ft),
        "hands_mean": m["hands_mean"].astype(ft),
    }
    for key, arr in arrays.items():
        _save_atomic(os.path.join(out_dir, key + ".npy"), arr)
    header = {
        "format": "handsplat-hand-model", "version": 1, "name": name, "side": side, "units": "metres",
        "num_vertices": int(m["v_template"].shape[0]), "num_faces": int(m["faces"].shape[0]), "num_joints": 16,
        "num_shape": 10, "num_pose_features": 135, "flat_hand_mean": False, "parents": MANO_PARENTS,
        "fingertip_ids": [int(t) for t in m["fingertip_ids"]], "files": {k: k + ".npy" for k in arrays},
        "generator": "tools/convert_mano.py", "source": os.path.basename(source),
        "left_shapedirs_fixed": bool(fixed),
        "license": "MANO licence (Max Planck Institute): do not redistribute",
    }
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=".tmp_", suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(header, f, indent=2)
        f.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, os.path.join(out_dir, "model.json"))


def main(argv=None):
    ap = argparse.ArgumentParser(description="Convert an official MANO pickle to a handsplat hand model folder.")
    ap.add_argument("pkl", help="MANO_RIGHT.pkl or MANO_LEFT.pkl")
    ap.add_argument("out", help="output folder (created)")
    ap.add_argument("--fix-left-shapedirs", action="store_true",
                    help="negate the x component of shapedirs (the known MANO_LEFT.pkl issue); off by default")
    ap.add_argument("--side", choices=["right", "left"], help="override the side read from the file name")
    ap.add_argument("--name", help="model name (default mano_<side>)")
    ap.add_argument("--fingertips", type=int, nargs=5, metavar="ID",
                    help=f"fingertip vertex ids thumb index middle ring pinky (default {MANO_FINGERTIPS})")
    ap.add_argument("--float64", action="store_true", help="store float64 arrays (default float32)")
    args = ap.parse_args(argv)
    try:
        data = load_mano_pickle(args.pkl)
        m = convert(data, args.pkl, args.fix_left_shapedirs, args.fingertips)
        side = args.side or side_of(args.pkl, data, m["v_template"])
        if args.fix_left_shapedirs and side != "left":
            print("warning: --fix-left-shapedirs applied to a right-hand model", file=sys.stderr)
        write_model(args.out, m, args.name or f"mano_{side}", side, args.pkl, args.float64, args.fix_left_shapedirs)
    except (ConversionError, OSError) as e:
        print(f"convert_mano: {e}", file=sys.stderr)
        return 1
    print(f"wrote {args.out}: {m['v_template'].shape[0]} vertices, {m['faces'].shape[0]} faces, side {side}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
