#!/usr/bin/python3
"""Writes the bundled demo scene data/scenes/sample.ply (18k Gaussians, SH degree 1, standard 3DGS layout) and
data/scenes/sample_camera.json (320x240, 60 degree horizontal FOV) for `handsplat render`.

A rainbow torus around a golden sphere, with two small spheres in front of and behind the ring, built from
surface-aligned flat Gaussians. Lighting is baked into f_dc; f_rest carries a small view-dependent term (brighter
where the surface faces the viewer) so the degree-1 path is exercised. Deterministic (fixed seed).
Partners: host/io/gaussian_ply.cpp (reader), docs/formats_render.md (the convention), tests/io/test_gaussian_ply.cpp.
Run: /usr/bin/python3 tools/make_sample_scene.py [--out-dir data/scenes]
"""
import argparse
import json
import os
import sys

import numpy as np

SH_C0 = 0.28209479177387814
SH_C1 = 0.4886025119029199
OPACITY = 0.95
LIGHT = np.array([-0.45, 0.75, 0.5]) / np.linalg.norm([-0.45, 0.75, 0.5])  # world y is up
EYE = np.array([0.0, 1.15, 3.55])
TARGET = np.array([0.0, 0.0, 0.0])
WIDTH, HEIGHT = 320, 240
FOV_X_DEG = 60.0


def tangent_frames(normals):
    """Two unit tangents per normal, orthogonal to it and to each other."""
    helper = np.where(np.abs(normals[:, 1:2]) < 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t1 = np.cross(helper, normals)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    return t1, t2


def quats_from_frames(t1, t2, n):
    """(w, x, y, z) of the rotation whose columns are (t1, t2, n): local axis 2 (the thin one) along n."""
    m = np.stack([t1, t2, n], axis=2)  # [N, 3, 3], columns are the local axes
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    q = np.zeros((len(m), 4))
    # Shepperd's method, picking the largest of w, x, y, z for stability.
    cases = np.argmax(np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1), axis=1)
    for i, (mm, c) in enumerate(zip(m, cases)):
        if c == 0:
            s = np.sqrt(1.0 + tr[i]) * 2
            q[i] = [0.25 * s, (mm[2, 1] - mm[1, 2]) / s, (mm[0, 2] - mm[2, 0]) / s, (mm[1, 0] - mm[0, 1]) / s]
        elif c == 1:
            s = np.sqrt(1.0 + mm[0, 0] - mm[1, 1] - mm[2, 2]) * 2
            q[i] = [(mm[2, 1] - mm[1, 2]) / s, 0.25 * s, (mm[0, 1] + mm[1, 0]) / s, (mm[0, 2] + mm[2, 0]) / s]
        elif c == 2:
            s = np.sqrt(1.0 + mm[1, 1] - mm[0, 0] - mm[2, 2]) * 2
            q[i] = [(mm[0, 2] - mm[2, 0]) / s, (mm[0, 1] + mm[1, 0]) / s, 0.25 * s, (mm[1, 2] + mm[2, 1]) / s]
        else:
            s = np.sqrt(1.0 + mm[2, 2] - mm[0, 0] - mm[1, 1]) * 2
            q[i] = [(mm[1, 0] - mm[0, 1]) / s, (mm[0, 2] + mm[2, 0]) / s, (mm[1, 2] + mm[2, 1]) / s, 0.25 * s]
    return q


def hsv_to_rgb(h, s, v):
    i = np.floor(h * 6).astype(int) % 6
    f = h * 6 - np.floor(h * 6)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    table = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)]
    out = np.zeros((len(h), 3))
    for k, (r, g, b) in enumerate(table):
        sel = i == k
        out[sel] = np.stack([np.broadcast_to(r, h.shape)[sel], np.broadcast_to(g, h.shape)[sel],
                             np.broadcast_to(b, h.shape)[sel]], axis=1)
    return out


def torus(rng, n_major, n_minor, major, minor, tilt_deg):
    u, v = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    # A little jitter hides the grid without opening holes.
    u = (u.ravel() + rng.uniform(-0.15, 0.15, u.size)) * 2 * np.pi / n_major
    v = (v.ravel() + rng.uniform(-0.15, 0.15, v.size)) * 2 * np.pi / n_minor
    ring = major + minor * np.cos(v)
    pos = np.stack([ring * np.cos(u), minor * np.sin(v), ring * np.sin(u)], axis=1)
    normal = np.stack([np.cos(v) * np.cos(u), np.sin(v), np.cos(v) * np.sin(u)], axis=1)
    t_u = np.stack([-np.sin(u), np.zeros_like(u), np.cos(u)], axis=1)
    t_v = np.cross(normal, t_u)
    # Cell sizes along u and v, so neighbouring discs overlap by about a third.
    sigma_u = ring * 2 * np.pi / n_major * 0.6
    sigma_v = np.full_like(u, minor * 2 * np.pi / n_minor * 0.6)
    scales = np.stack([sigma_u, sigma_v, 0.15 * np.minimum(sigma_u, sigma_v)], axis=1)
    a = np.radians(tilt_deg)
    rot = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    pos, normal, t_u, t_v = pos @ rot.T, normal @ rot.T, t_u @ rot.T, t_v @ rot.T
    albedo = hsv_to_rgb((u / (2 * np.pi) + 0.08) % 1.0, np.full_like(u, 0.8), np.full_like(u, 0.95))
    return pos, normal, t_u, t_v, scales, albedo


def sphere(n, centre, radius, rgb):
    # Fibonacci lattice: near-uniform spacing without random clumps.
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    r = np.sqrt(1 - z * z)
    normal = np.stack([r * np.cos(phi), z, r * np.sin(phi)], axis=1)
    pos = centre + radius * normal
    t1, t2 = tangent_frames(normal)
    spacing = np.sqrt(4 * np.pi * radius**2 / n)
    scales = np.tile([0.6 * spacing, 0.6 * spacing, 0.1 * spacing], (n, 1))
    return pos, normal, t1, t2, scales, np.tile(rgb, (n, 1))


def look_at(eye, target, up=np.array([0.0, 1.0, 0.0])):
    """world_to_camera in OpenCV axes (x right, y down, z forward)."""
    f = (target - eye) / np.linalg.norm(target - eye)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    d = np.cross(f, r)
    m = np.eye(4)
    m[:3, :3] = np.stack([r, d, f])
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def build(seed=7):
    rng = np.random.default_rng(seed)
    parts = [
        torus(rng, 180, 60, 1.0, 0.3, tilt_deg=28.0),                  # 10800
        sphere(4800, np.array([0.0, 0.0, 0.0]), 0.48, [0.95, 0.72, 0.25]),   # gold, inside the ring
        sphere(1200, np.array([-1.0, -0.32, 1.0]), 0.22, [0.15, 0.75, 0.8]),  # teal, in front
        sphere(1200, np.array([1.1, 0.62, -0.7]), 0.22, [0.9, 0.25, 0.55]),    # magenta, behind
    ]
    pos, normal, t1, t2, scales, albedo = (np.concatenate(x) for x in zip(*parts))
    n = len(pos)

    shade = 0.3 + 0.7 * np.clip(normal @ LIGHT, 0.0, None)
    rgb = np.clip(albedo * shade[:, None], 0.0, 1.0)
    f_dc = (rgb - 0.5) / SH_C0

    # Degree-1 SH for "k * (facing)" with facing = -dir·n and dir the unit vector from the camera to the
    # Gaussian: the basis is (-C1 y, C1 z, -C1 x), so the coefficients are k/C1 * (n_y, -n_z, n_x).
    k = 0.12
    sh1 = (k / SH_C1) * np.stack([normal[:, 1], -normal[:, 2], normal[:, 0]], axis=1)  # [n, 3 coeffs]
    f_rest = np.repeat(sh1[:, None, :], 3, axis=1) * (0.6 + 0.4 * rgb[:, :, None])  # [n, channel, coeff]
    f_rest = f_rest.reshape(n, 9)  # channel-major, as the reference writes

    quats = quats_from_frames(t1, t2, normal)
    opacity = np.full((n, 1), np.log(OPACITY / (1 - OPACITY)))
    cols = [pos, np.zeros((n, 3)), f_dc, f_rest, opacity, np.log(scales), quats]
    table = np.concatenate(cols, axis=1).astype("<f4")

    fx = (WIDTH / 2) / np.tan(np.radians(FOV_X_DEG / 2))
    camera = {
        "width": WIDTH,
        "height": HEIGHT,
        "fx": round(float(fx), 6),
        "fy": round(float(fx), 6),
        "cx": WIDTH / 2,
        "cy": HEIGHT / 2,
        "world_to_camera": [[float(v) + 0.0 for v in row] for row in look_at(EYE, TARGET)],  # + 0.0: no "-0.0"
        "near": 0.01,
    }
    return table, camera


PROPERTIES = (["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"] + [f"f_rest_{i}" for i in range(9)]
              + ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"])


def write_atomically(path, data, mode):
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, mode) as f:
        f.write(data)
    os.replace(tmp, path)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    parser.add_argument("--out-dir", default=os.path.join(root, "data", "scenes"))
    args = parser.parse_args()
    table, camera = build()
    assert table.shape[1] == len(PROPERTIES) and np.all(np.isfinite(table))
    header = "ply\nformat binary_little_endian 1.0\nelement vertex {}\n{}end_header\n".format(
        len(table), "".join(f"property float {p}\n" for p in PROPERTIES))
    os.makedirs(args.out_dir, exist_ok=True)
    ply_path = os.path.join(args.out_dir, "sample.ply")
    write_atomically(ply_path, header.encode("ascii") + table.tobytes(), "wb")
    # One matrix row per line, so the file reads as the 4x4 it is.
    text = json.dumps(camera, indent=2)
    for row in camera["world_to_camera"]:
        text = text.replace(json.dumps(row, indent=2).replace("\n", "\n    "), json.dumps(row), 1)
    write_atomically(os.path.join(args.out_dir, "sample_camera.json"), text + "\n", "w")
    print(f"{ply_path}: {len(table)} Gaussians, SH degree 1, {os.path.getsize(ply_path)} bytes", file=sys.stderr)


if __name__ == "__main__":
    main()
