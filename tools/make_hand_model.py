#!/usr/bin/python3
"""Generates the openly usable procedural hand (data/models/procedural_{right,left}/): a closed
~1.1k-vertex surface lofted around MANO's 16-joint skeleton, with regressor, skinning weights, 10 shape
directions, 135 pose correctives and a curled mean pose. Deterministic, numpy only.
Partners: docs/hand_model_format.md (format, meaning of every array), host/models/hand_model_io.cpp
(the C++ reader), tests/models/test_procedural_hand.cpp (closedness, mirror, sizes).

Usage: /usr/bin/python3 tools/make_hand_model.py [--out data/models] [--check]
"""
import argparse
import json
import os
import sys
import tempfile

import numpy as np

# Right hand, rest frame shared with MANO: fingers point to -x, the palm faces -y (dorsal side +y), the
# thumb is on the +z side; metres; the wrist joint is at the origin.
MANO_PARENTS = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14]
JOINT_BASE = {"index": 1, "middle": 4, "pinky": 7, "ring": 10, "thumb": 13}
SLOT_ORDER = ["pinky", "ring", "middle", "index"]  # finger slots on the knuckle line, -z to +z
N_AROUND = 12          # vertices per finger / thumb ring
SLOT_COLS = 5          # dorsal quads per finger slot: the palm ring has 2 * (4 * 5 + 1) = 42 vertices
PALM_RINGS = 8         # rings from the wrist end (r = 0) to the knuckle line (r = 7)
HOLE_RINGS = (1, 4)    # thumb opening: palm rings 1..4 ...
HOLE_COLS = (20, 23)   # ... columns 20..23 (radial side to radial-palmar corner)
# Slot boundaries as normalised z (t = (z - zc) / half_width) on the knuckle line: widths follow the
# fingers (pinky 17, ring 18, middle 19, index 20 mm).
SLOT_T = np.array([-0.97, -0.524, -0.051, 0.447, 0.97])
RING_ANGLES = np.radians(165.0 - 30.0 * np.arange(N_AROUND))  # d0..d5 on top, then p5..p0 below

SHAPE_DIRECTIONS = [
    ("size", "uniform scale about the wrist, +5% per unit"),
    ("palm_width", "palm width and finger spacing, +6% per unit"),
    ("palm_length", "wrist-to-knuckle length (and thumb base), +6% per unit"),
    ("thumb_length", "thumb bone lengths, +7% per unit"),
    ("index_length", "index finger phalanges, +6% per unit"),
    ("middle_length", "middle finger phalanges, +6% per unit"),
    ("ring_length", "ring finger phalanges, +6% per unit"),
    ("pinky_length", "little finger phalanges, +6% per unit"),
    ("thickness", "finger radii and palm thickness, +10% per unit"),
    ("thumb_spread", "thumb abduction away from the index finger, +8 degrees per unit"),
]


def design(beta):
    """Design parameters for one shape vector (10 entries, see SHAPE_DIRECTIONS)."""
    b = np.asarray(beta, dtype=np.float64)
    return {
        "size": 1.0 + 0.05 * b[0],
        "palm_width": 1.0 + 0.06 * b[1],
        "palm_length": 1.0 + 0.06 * b[2],
        "length": {"thumb": 1.0 + 0.07 * b[3], "index": 1.0 + 0.06 * b[4], "middle": 1.0 + 0.06 * b[5],
                   "ring": 1.0 + 0.06 * b[6], "pinky": 1.0 + 0.06 * b[7]},
        "thickness": 1.0 + 0.10 * b[8],
        "thumb_spread": np.radians(8.0) * b[9],
    }


FINGER = {  # knuckle x as a fraction of palm length, spread (deg, + toward thumb), phalanges (m), radius
    "index": (0.957, 6.0, (0.040, 0.024, 0.021), 0.0092),
    "middle": (1.000, 0.0, (0.045, 0.028, 0.022), 0.0095),
    "ring": (0.946, -5.0, (0.042, 0.026, 0.021), 0.0088),
    "pinky": (0.848, -12.0, (0.033, 0.019, 0.019), 0.0080),
}
PALM_LENGTH = 0.092
HALF_WIDTH_WRIST, HALF_WIDTH_KNUCKLE = 0.030, 0.0395
THUMB_CMC = np.array([-0.024, -0.007, 0.017])
THUMB_DIRS = [np.array([-0.50, -0.35, 0.80]), np.array([-0.75, -0.30, 0.55]), np.array([-0.88, -0.25, 0.35])]
THUMB_LENGTHS = (0.044, 0.031, 0.028)
THUMB_RADII = (0.0115, 0.0105, 0.0097, 0.0086)  # metacarpal, MCP, IP, tip
THUMB_NAIL = np.array([0.25, 0.55, 0.80])  # roughly where the thumbnail faces in the flat hand


def unit(v):
    return v / np.linalg.norm(v)


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


class Topology:
    """Vertex bookkeeping and quads; fixed for every shape so blend shapes are vertex-wise differences."""

    def __init__(self):
        self.count = 0
        self.palm = {}       # (ring, col) -> vertex id
        self.quads = []      # (a, b, c, d) in ring order
        self.tris = []
        self.info = []       # per vertex: (region, finger, s-parameter)

    def new(self, info):
        self.info.append(info)
        self.count += 1
        return self.count - 1


def palm_columns():
    """Normalised z of the 21 dorsal columns (shared by all palm rings)."""
    t = []
    for f in range(4):
        seg = np.linspace(SLOT_T[f], SLOT_T[f + 1], SLOT_COLS + 1)
        t.extend(seg if f == 0 else seg[1:])
    return np.array(t)


def palm_col(c):
    """Palm ring column c -> (dorsal column index j, side +1 dorsal / -1 palmar)."""
    ncol = 4 * SLOT_COLS + 1
    return (c, 1.0) if c < ncol else (2 * ncol - 1 - c, -1.0)


def in_hole_interior(r, c):
    return HOLE_RINGS[0] < r < HOLE_RINGS[1] and HOLE_COLS[0] < c < HOLE_COLS[1]


def finger_samples(lengths):
    """Arc-length positions of finger rings after the base ring, plus cap angles (radians)."""
    l1, l2, l3 = lengths
    s = [l1 * k / 4 for k in range(1, 5)] + [l1 + l2 * k / 3 for k in range(1, 4)]
    return s, l1, l1 + l2


def build(beta, topo=None):
    """Vertex positions for shape `beta`; builds the topology on the first call (topo=None)."""
    d = design(beta)
    first = topo is None
    if first:
        topo = Topology()
    pos = {}
    joints = np.zeros((16, 3))
    meta = {"finger_rings": {}, "thumb_rings": [], "frames": {}}

    def vert(key, p, info):
        if first:
            vid = topo.new(info)
            topo.__dict__.setdefault("keys", {})[key] = vid
        vid = topo.keys[key]
        pos[vid] = p
        return vid

    pw, pl, th = d["palm_width"], d["palm_length"], d["thickness"]
    tcol = palm_columns()
    ncol = 2 * len(tcol)
    half_w_k = HALF_WIDTH_KNUCKLE * pw
    zc_k = -0.0025 * pw
    # Knuckle x per dorsal column: piecewise linear through the slot centres.
    centres_t = [(SLOT_T[f] + SLOT_T[f + 1]) / 2 for f in range(4)]
    knuckle_x = [-PALM_LENGTH * pl * FINGER[n][0] for n in SLOT_ORDER]
    col_knuckle_x = np.interp(tcol, centres_t, knuckle_x)

    # Palm rings.
    for r in range(PALM_RINGS):
        u = r / (PALM_RINGS - 1)
        a = HALF_WIDTH_WRIST * pw + (half_w_k - HALF_WIDTH_WRIST * pw) * smoothstep(u * 1.4)
        b = (0.0105 + 0.0035 * np.sin(np.pi * u)) * th
        zc = zc_k * u
        for c in range(ncol):
            if in_hole_interior(r, c):
                continue
            j, side = palm_col(c)
            t = tcol[j]
            x = col_knuckle_x[j] * u
            y = side * b * (1 - abs(t) ** 4) ** 0.25
            # The palmar side of the mid palm is fuller than the back of the hand.
            if side < 0:
                y -= 0.002 * th * np.sin(np.pi * u) * (1 - abs(t) ** 2)
            vert(("palm", r, c), np.array([x, y, zc + a * t]), ("palm", None, r))
            if first:
                topo.palm[(r, c)] = topo.keys[("palm", r, c)]
    # Wrist cap: an inner ring and a pole.
    ring0 = np.array([pos[topo.keys[("palm", 0, c)]] for c in range(ncol)])
    centre0 = ring0.mean(axis=0)
    for c in range(ncol):
        p = centre0 + 0.55 * (ring0[c] - centre0) + np.array([0.006 * th, 0, 0])
        vert(("wrist_in", c), p, ("palm", None, -1))
    vert(("wrist_pole",), centre0 + np.array([0.009 * th, 0, 0]), ("palm", None, -1))
    joints[0] = np.array([0.0, 0.0, 0.0])

    # Fingers.
    for f, name in enumerate(SLOT_ORDER):
        kx, spread, lengths, radius = FINGER[name]
        lengths = np.array(lengths) * d["length"][name]
        radius *= th
        base_cols = list(range(SLOT_COLS * f, SLOT_COLS * f + SLOT_COLS + 1))
        base = [topo.keys[("palm", PALM_RINGS - 1, c)] for c in base_cols]
        base += [topo.keys[("palm", PALM_RINGS - 1, ncol - 1 - c)] for c in reversed(base_cols)]
        tc = (SLOT_T[f] + SLOT_T[f + 1]) / 2
        mcp = np.array([-PALM_LENGTH * pl * kx, 0.0, zc_k + half_w_k * tc])
        dirv = np.array([-np.cos(np.radians(spread)), 0.0, np.sin(np.radians(spread))])
        up = np.array([0.0, 1.0, 0.0])
        side = unit(np.cross(up, dirv)) * -1.0  # toward +z
        if side[2] < 0:
            side = -side
        jb = JOINT_BASE[name]
        joints[jb] = mcp
        joints[jb + 1] = mcp + lengths[0] * dirv
        joints[jb + 2] = mcp + (lengths[0] + lengths[1]) * dirv
        total = lengths.sum()
        rings = [base]
        s_list, s_pip, s_dip = finger_samples(lengths)
        cap_r = 0.82 * radius * 0.9
        s_c = total - cap_r
        s_list += [s_dip + (s_c - s_dip) * k / 2 for k in (1, 2)]
        ring_s = [0.0]

        def prof(s):
            bump = 0.05 * (np.exp(-((s - s_pip) / 0.004) ** 2) + np.exp(-((s - s_dip) / 0.004) ** 2))
            return radius * (1 - 0.22 * s / total) * (1 + bump)

        for k, s in enumerate(s_list):
            rw = prof(s)
            rh = 0.84 * rw
            c = mcp + s * dirv
            ids = [vert(("finger", name, k, i), c + rw * np.cos(a) * side + rh * np.sin(a) * up,
                        ("finger", name, s)) for i, a in enumerate(RING_ANGLES)]
            rings.append(ids)
            ring_s.append(s)
        rw_c = prof(s_c)
        for k, phi in enumerate(np.radians([35.0, 68.0])):
            c = mcp + (s_c + cap_r * np.sin(phi)) * dirv
            ids = [vert(("fcap", name, k, i), c + rw_c * np.cos(phi) * (np.cos(a) * side + 0.84 * np.sin(a) * up),
                        ("finger", name, s_c + cap_r * np.sin(phi))) for i, a in enumerate(RING_ANGLES)]
            rings.append(ids)
            ring_s.append(s_c + cap_r * np.sin(phi))
        pole = vert(("ftip", name), mcp + (s_c + cap_r) * dirv, ("finger", name, total))
        meta["finger_rings"][name] = (rings, ring_s, pole, s_pip, s_dip)
        meta["frames"][name] = (dirv, up)

    # Thumb: lofted from the opening in the palm along CMC -> MCP -> IP -> tip.
    tl = d["length"]["thumb"]
    spin = rot_y(d["thumb_spread"])
    cmc = THUMB_CMC * np.array([pl, th, pw])
    dirs = [spin @ unit(v) for v in THUMB_DIRS]
    mcp_t = cmc + THUMB_LENGTHS[0] * tl * dirs[0]
    ip_t = mcp_t + THUMB_LENGTHS[1] * tl * dirs[1]
    tip_t = ip_t + THUMB_LENGTHS[2] * tl * dirs[2]
    joints[13], joints[14], joints[15] = cmc, mcp_t, ip_t
    r0, r1 = HOLE_RINGS
    c0, c1 = HOLE_COLS
    hole = [(r0, c) for c in range(c0, c1 + 1)] + [(r, c1) for r in range(r0 + 1, r1 + 1)]
    hole += [(r1, c) for c in range(c1 - 1, c0 - 1, -1)] + [(r, c0) for r in range(r1 - 1, r0, -1)]
    hole_ids = [topo.keys[("palm", r, c)] for r, c in hole]
    hole_pos = np.array([pos[i] for i in hole_ids])
    h = hole_pos.mean(axis=0)
    nail = spin @ unit(THUMB_NAIL)

    def frame(tangent):
        up = unit(nail - np.dot(nail, tangent) * tangent)
        return up, np.cross(tangent, up)

    t0 = unit(mcp_t - h)
    up0, side0 = frame(t0)
    rel = hole_pos - h
    base_ang = np.unwrap(np.arctan2(rel @ up0, rel @ side0))
    sigma = np.sign(base_ang[-1] - base_ang[0]) if abs(base_ang[-1] - base_ang[0]) > 1e-9 else 1.0
    steps = sigma * 2 * np.pi * np.arange(N_AROUND) / N_AROUND
    offset = np.angle(np.mean(np.exp(1j * (base_ang - steps))))
    angles = offset + steps
    # Path samples: (point, tangent, radius, s along the thumb).
    seg = [(h, mcp_t), (mcp_t, ip_t), (ip_t, tip_t)]
    seg_len = [np.linalg.norm(b - a) for a, b in seg]
    cap_r = 0.84 * THUMB_RADII[3] * th
    samples = []
    for k in (1, 2):
        w = k / 2
        tan = unit((1 - w) * t0 + w * unit(dirs[0] + dirs[1])) if k == 2 else t0
        rad = (THUMB_RADII[0] + (THUMB_RADII[1] - THUMB_RADII[0]) * w) * th
        samples.append((h + w * (mcp_t - h), tan, rad, w * seg_len[0]))
    for k in (1, 2, 3):
        w = k / 3
        tan = dirs[1] if k < 3 else unit(dirs[1] + dirs[2])
        rad = (THUMB_RADII[1] + (THUMB_RADII[2] - THUMB_RADII[1]) * w) * th
        samples.append((mcp_t + w * (ip_t - mcp_t), tan, rad, seg_len[0] + w * seg_len[1]))
    s_cap = seg_len[2] - cap_r
    for k in (1, 2):
        w = s_cap * k / 2 / seg_len[2]
        rad = (THUMB_RADII[2] + (THUMB_RADII[3] - THUMB_RADII[2]) * w) * th
        samples.append((ip_t + w * (tip_t - ip_t), dirs[2], rad, seg_len[0] + seg_len[1] + w * seg_len[2]))
    rings = [hole_ids]
    ring_s = [0.0]
    for k, (c, tan, rad, s) in enumerate(samples):
        up, side = frame(tan)
        ids = [vert(("thumb", k, i), c + rad * np.cos(a) * side + 0.85 * rad * np.sin(a) * up, ("thumb", "thumb", s))
               for i, a in enumerate(angles)]
        rings.append(ids)
        ring_s.append(s)
    cap_c = ip_t + s_cap * dirs[2]
    up, side = frame(dirs[2])
    rad_c = THUMB_RADII[3] * th
    for k, phi in enumerate(np.radians([35.0, 68.0])):
        c = cap_c + cap_r * np.sin(phi) * dirs[2]
        s = seg_len[0] + seg_len[1] + s_cap + cap_r * np.sin(phi)
        ids = [vert(("tcap", k, i), c + rad_c * np.cos(phi) * (np.cos(a) * side + 0.85 * np.sin(a) * up),
                    ("thumb", "thumb", s)) for i, a in enumerate(angles)]
        rings.append(ids)
        ring_s.append(s)
    tpole = vert(("ttip",), cap_c + cap_r * dirs[2], ("thumb", "thumb", sum(seg_len)))
    meta["thumb_rings"] = (rings, ring_s, tpole, seg_len[0], seg_len[0] + seg_len[1])
    meta["frames"]["thumb"] = (dirs, nail)
    meta["hole"] = hole_ids

    if first:
        make_faces(topo, ncol, meta)
    v = np.array([pos[i] for i in range(topo.count)])
    # Uniform scale about the wrist joint (at the origin) last, so it scales every other direction too.
    return topo, v * d["size"], joints * d["size"], meta


def make_faces(topo, ncol, meta):
    q = topo.quads
    for r in range(PALM_RINGS - 1):
        for c in range(ncol):
            c2 = (c + 1) % ncol
            if HOLE_RINGS[0] <= r < HOLE_RINGS[1] and HOLE_COLS[0] <= c < HOLE_COLS[1]:
                continue
            q.append((topo.palm[(r, c)], topo.palm[(r, c2)], topo.palm[(r + 1, c2)], topo.palm[(r + 1, c)]))
    inner = [topo.keys[("wrist_in", c)] for c in range(ncol)]
    outer = [topo.palm[(0, c)] for c in range(ncol)]
    pole = topo.keys[("wrist_pole",)]
    for c in range(ncol):
        c2 = (c + 1) % ncol
        q.append((outer[c], outer[c2], inner[c2], inner[c]))
        topo.tris.append((inner[c], inner[c2], pole))

    def tube(rings, pole):
        for a, b in zip(rings[:-1], rings[1:]):
            n = len(a)
            for i in range(n):
                q.append((a[i], a[(i + 1) % n], b[(i + 1) % n], b[i]))
        last = rings[-1]
        for i in range(len(last)):
            topo.tris.append((last[i], last[(i + 1) % len(last)], pole))

    for name in SLOT_ORDER:
        rings, _, pole, _, _ = meta["finger_rings"][name]
        tube(rings, pole)
    rings, _, pole, _, _ = meta["thumb_rings"]
    tube(rings, pole)


def triangulate(topo, v):
    """Quads split along the shorter diagonal (decided once, on the mean shape), then oriented outward."""
    tris = list(topo.tris)
    for a, b, c, d in topo.quads:
        if np.linalg.norm(v[a] - v[c]) <= np.linalg.norm(v[b] - v[d]):
            tris += [(a, b, c), (a, c, d)]
        else:
            tris += [(a, b, d), (b, c, d)]
    return orient(np.array(tris, dtype=np.int64), v)


def orient(faces, v):
    """Consistent winding by breadth-first propagation across shared edges, then outward (volume > 0)."""
    edge_faces = {}
    for fi, f in enumerate(faces):
        for k in range(3):
            e = (min(f[k], f[(k + 1) % 3]), max(f[k], f[(k + 1) % 3]))
            edge_faces.setdefault(e, []).append(fi)
    bad = [e for e, fs in edge_faces.items() if len(fs) != 2]
    if bad:
        raise RuntimeError(f"surface is not closed: {len(bad)} edges not shared by exactly two faces, e.g. {bad[:3]}")
    faces = faces.copy()
    done = np.zeros(len(faces), dtype=bool)
    done[0] = True
    stack = [0]
    while stack:
        fi = stack.pop()
        f = faces[fi]
        for k in range(3):
            a, b = f[k], f[(k + 1) % 3]
            for g in edge_faces[(min(a, b), max(a, b))]:
                if g == fi or done[g]:
                    continue
                fg = list(faces[g])
                # A consistent neighbour traverses the shared edge as (b, a).
                if any(fg[m] == a and fg[(m + 1) % 3] == b for m in range(3)):
                    faces[g] = faces[g][::-1]
                done[g] = True
                stack.append(g)
    if not done.all():
        raise RuntimeError("surface has more than one connected component")
    vol = np.einsum("ij,ij->i", v[faces[:, 0]], np.cross(v[faces[:, 1]], v[faces[:, 2]])).sum() / 6
    return faces if vol > 0 else faces[:, ::-1].copy()


def vertex_normals(v, faces):
    n = np.zeros_like(v)
    fn = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def neighbours(faces, nv):
    nb = [set() for _ in range(nv)]
    for f in faces:
        for k in range(3):
            nb[f[k]].update((f[(k + 1) % 3], f[(k + 2) % 3]))
    return [sorted(s) for s in nb]


def regressor_row(v, ids, target):
    """Weights on `ids` closest to uniform (min-norm) that sum to 1 and reproduce `target` exactly."""
    ids = np.asarray(ids)
    w0 = np.full(len(ids), 1.0 / len(ids))
    a = np.vstack([v[ids].T, np.ones(len(ids))])
    rhs = np.append(target, 1.0)
    # Rings are planar, so the system is rank 3 there: the pseudo-inverse gives the min-norm solution.
    w = w0 + np.linalg.pinv(a) @ (rhs - a @ w0)
    if np.abs(a @ w - rhs).max() > 1e-6:
        raise RuntimeError(f"joint {target} is not reproducible from its vertex ring")
    row = np.zeros(len(v))
    row[ids] = w
    return row


def skinning(topo, v, faces, meta):
    nv = len(v)
    w = np.zeros((nv, 16))
    delta = 0.005

    def s_step(s, b):
        return smoothstep((s - b + delta) / (2 * delta))

    for i, (region, finger, s) in enumerate(topo.info):
        if region == "palm":
            w[i, 0] = 1.0
        elif region == "finger":
            rings, ring_s, pole, s_pip, s_dip = meta["finger_rings"][finger]
            jb = JOINT_BASE[finger]
            w[i, jb] = 1 - s_step(s, s_pip)
            w[i, jb + 1] = s_step(s, s_pip) - s_step(s, s_dip)
            w[i, jb + 2] = s_step(s, s_dip)
        else:
            rings, ring_s, pole, s_mcp, s_ip = meta["thumb_rings"]
            w[i, 13] = 1 - s_step(s, s_mcp)
            w[i, 14] = s_step(s, s_mcp) - s_step(s, s_ip)
            w[i, 15] = s_step(s, s_ip)
    # Shared boundaries between the palm and each digit: half palm, half the digit's first joint.
    for name in SLOT_ORDER:
        for vid in meta["finger_rings"][name][0][0]:
            if w[vid, 0] == 1.0:
                w[vid] = 0
                w[vid, 0] = 0.5
            w[vid, 0] = 0.5
            w[vid, JOINT_BASE[name]] += 0.5
    for vid in meta["hole"]:
        w[vid] = 0
        w[vid, 0] = 0.5
        w[vid, 13] = 0.5
    w /= w.sum(axis=1, keepdims=True)
    nb = neighbours(faces, nv)
    for _ in range(3):  # diffusion over the mesh graph makes the joint blends smooth
        avg = np.array([w[n].mean(axis=0) for n in nb])
        w = 0.5 * w + 0.5 * avg
    w[w < 1e-4] = 0
    return w / w.sum(axis=1, keepdims=True)


def flexion_axes(joints, meta):
    """Per joint 1..15: (axis of flexion toward the palm, bone direction, dorsal direction) in the rest frame."""
    axes = {}
    palmar = np.array([0.0, -1.0, 0.0])
    for name in SLOT_ORDER:
        dirv, up = meta["frames"][name]
        a = unit(np.cross(dirv, palmar))
        for k in range(3):
            axes[JOINT_BASE[name] + k] = (a, dirv, up)
    dirs, nail = meta["frames"]["thumb"]
    for k in range(3):
        up = unit(nail - np.dot(nail, dirs[k]) * dirs[k])
        axes[13 + k] = (unit(np.cross(dirs[k], -up)), dirs[k], up)
    return axes


def pose_correctives(v, faces, joints, axes):
    """Knuckle bulges: flexing joint k by angle a pushes the dorsal skin at the joint out by 2.5 mm·sin a
    and the palmar crease in by 1.5 mm·sin a (Gaussian along the bone, sigma 6 mm, within 20 mm)."""
    nv = len(v)
    p = np.zeros((nv, 3, 135))
    n = vertex_normals(v, faces)
    for k in range(1, 16):
        a, dirv, up = axes[k]
        rel = v - joints[k]
        along = rel @ dirv
        perp = np.linalg.norm(rel - np.outer(along, dirv), axis=1)
        g = np.exp(-0.5 * (along / 0.006) ** 2) * (perp < 0.02)
        dorsal = np.clip(n @ up, 0, None)
        palm = np.clip(-(n @ up), 0, None)
        bulge = (0.0025 * dorsal - 0.0015 * palm)[:, None] * g[:, None] * n
        # s_k = a · vee(X - Xᵀ)/2 with X = R_k - I equals sin(angle) for a flexion about a.
        base = 9 * (k - 1)
        for (r, c), coef in (((2, 1), a[0]), ((1, 2), -a[0]), ((0, 2), a[1]), ((2, 0), -a[1]),
                             ((1, 0), a[2]), ((0, 1), -a[2])):
            p[:, :, base + 3 * r + c] += bulge * (coef / 2)
    return p


MEAN_FLEXION = {"index": (0.10, 0.22, 0.12), "middle": (0.14, 0.28, 0.14), "ring": (0.18, 0.32, 0.16),
                "pinky": (0.24, 0.34, 0.18), "thumb": (0.05, 0.12, 0.18)}


def make_right():
    zero = np.zeros(10)
    topo, v, joints, meta = build(zero)
    faces = triangulate(topo, v)
    shapedirs = np.zeros((len(v), 3, 10))
    for i in range(10):
        b = np.zeros(10)
        b[i] = 1.0
        shapedirs[:, :, i] = build(b, topo)[1] - v
    # Regressor rows: the ring of vertices around each joint (wrist: the wrist ring; thumb CMC, which lies
    # inside the palm: its 24 nearest vertices), weighted to reproduce the designed joint exactly.
    jreg = np.zeros((16, len(v)))
    ncol = 2 * (4 * SLOT_COLS + 1)
    jreg[0] = regressor_row(v, [topo.palm[(0, c)] for c in range(ncol)], joints[0])
    for name in SLOT_ORDER:
        rings, ring_s, _, s_pip, s_dip = meta["finger_rings"][name]
        jb = JOINT_BASE[name]
        jreg[jb] = regressor_row(v, rings[0], joints[jb])
        jreg[jb + 1] = regressor_row(v, rings[int(np.argmin(np.abs(np.array(ring_s) - s_pip)))], joints[jb + 1])
        jreg[jb + 2] = regressor_row(v, rings[int(np.argmin(np.abs(np.array(ring_s) - s_dip)))], joints[jb + 2])
    near = np.argsort(np.linalg.norm(v - joints[13], axis=1))[:24]
    jreg[13] = regressor_row(v, near, joints[13])
    rings, ring_s, _, s_mcp, s_ip = meta["thumb_rings"]
    jreg[14] = regressor_row(v, rings[int(np.argmin(np.abs(np.array(ring_s) - s_mcp)))], joints[14])
    jreg[15] = regressor_row(v, rings[int(np.argmin(np.abs(np.array(ring_s) - s_ip)))], joints[15])
    weights = skinning(topo, v, faces, meta)
    axes = flexion_axes(joints, meta)
    posedirs = pose_correctives(v, faces, joints, axes)
    hands_mean = np.zeros(45)
    for name, angles in MEAN_FLEXION.items():
        for k in range(3):
            j = JOINT_BASE[name] + k
            hands_mean[3 * (j - 1):3 * j] = angles[k] * axes[j][0]
    tips = [meta["thumb_rings"][2]] + [meta["finger_rings"][n][2] for n in ("index", "middle", "ring", "pinky")]
    return {"v_template": v, "faces": faces, "j_regressor": jreg, "weights": weights, "shapedirs": shapedirs,
            "posedirs": posedirs, "hands_mean": hands_mean, "fingertip_ids": tips}


def mirror(m):
    """Left hand = right hand mirrored in x: M = diag(-1, 1, 1), M R M for rotations."""
    sign = np.array([-1.0, 1.0, 1.0])
    out = dict(m)
    out["v_template"] = m["v_template"] * sign
    out["faces"] = m["faces"][:, ::-1].copy()
    out["shapedirs"] = m["shapedirs"] * sign[None, :, None]
    # Feature entry (a, b) of M X M is m_a m_b X_ab, and the displacement itself is mirrored (m_c).
    feat = np.array([sign[a] * sign[b] for a in range(3) for b in range(3)] * 15)
    out["posedirs"] = m["posedirs"] * sign[None, :, None] * feat[None, None, :]
    out["hands_mean"] = (m["hands_mean"].reshape(15, 3) * np.array([1.0, -1.0, -1.0])).reshape(-1)
    return out


def save_atomic(path, array):
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".tmp_", suffix=".npy")
    with os.fdopen(fd, "wb") as f:
        np.save(f, array)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def write_model(folder, m, name, side):
    os.makedirs(folder, exist_ok=True)
    arrays = {
        "v_template": m["v_template"].astype("<f4"),
        "faces": m["faces"].astype("<i4"),
        "j_regressor": m["j_regressor"].astype("<f4"),
        "weights": m["weights"].astype("<f4"),
        "shapedirs": m["shapedirs"].astype("<f4"),
        "posedirs": m["posedirs"].astype("<f4"),
        "hands_mean": m["hands_mean"].astype("<f4"),
    }
    for key, arr in arrays.items():
        save_atomic(os.path.join(folder, key + ".npy"), np.ascontiguousarray(arr))
    header = {
        "format": "handsplat-hand-model", "version": 1, "name": name, "side": side, "units": "metres",
        "num_vertices": int(len(m["v_template"])), "num_faces": int(len(m["faces"])), "num_joints": 16,
        "num_shape": 10, "num_pose_features": 135, "flat_hand_mean": False, "parents": MANO_PARENTS,
        "fingertip_ids": [int(i) for i in m["fingertip_ids"]],
        "files": {k: k + ".npy" for k in arrays},
        "generator": "tools/make_hand_model.py",
        "license": "generated by handsplat project code; same licence as the project",
        "shape_directions": [f"{n}: {d}" for n, d in SHAPE_DIRECTIONS],
    }
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp_", suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(header, f, indent=2)
        f.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, os.path.join(folder, "model.json"))


def check(m):
    v, f = m["v_template"], m["faces"]
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    j = m["j_regressor"] @ v
    print(f"vertices {len(v)}, faces {len(f)}, min face area {area.min():.3e} m^2, "
          f"hand length (wrist to middle tip) {np.linalg.norm(v[m['fingertip_ids'][2]] - j[0]):.4f} m, "
          f"bbox {np.round(v.min(0), 4)} .. {np.round(v.max(0), 4)}", file=sys.stderr)
    print(f"self-intersecting triangle pairs: {count_self_intersections(v, f)}", file=sys.stderr)


def count_self_intersections(v, f):
    """Edge-triangle crossings between faces that share no vertex (a coarse but exact test)."""
    edges = np.unique(np.sort(np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    hits = 0
    p0, p1 = v[edges[:, 0]], v[edges[:, 1]]
    for fi in range(len(f)):
        a, b, c = v[f[fi]]
        keep = ~np.isin(edges, f[fi]).any(axis=1)
        q0, q1 = p0[keep], p1[keep]
        n = np.cross(b - a, c - a)
        d0, d1 = (q0 - a) @ n, (q1 - a) @ n
        cross = d0 * d1 < 0
        if not cross.any():
            continue
        t = d0[cross] / (d0[cross] - d1[cross])
        x = q0[cross] + t[:, None] * (q1[cross] - q0[cross])
        ok = np.ones(len(x), dtype=bool)
        for u, w in ((a, b), (b, c), (c, a)):
            ok &= np.cross(w - u, x - u) @ n >= 0
        hits += int(ok.sum())
    return hits


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "models"))
    ap.add_argument("--check", action="store_true", help="print sizes and count self-intersections")
    args = ap.parse_args()
    right = make_right()
    left = mirror(right)
    if args.check:
        check(right)
    write_model(os.path.join(args.out, "procedural_right"), right, "procedural_right", "right")
    write_model(os.path.join(args.out, "procedural_left"), left, "procedural_left", "left")


if __name__ == "__main__":
    main()
