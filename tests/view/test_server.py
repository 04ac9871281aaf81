#!/usr/bin/python3
"""view.server: `handsplat view` over HTTP, on a short reconstruction (cli.reconstruct_short's output).

Every route with its content type and what its bytes must hold (docs/viewer.md); refusals with a status
and a message: a frame out of range (404) or not a number (400), an unknown stage or agent (404), paths
that leave the served folders (403: `..` raw and percent-encoded, a backslash, a symbolic link planted in
the output folder that points out of it), an unknown route (404); static files sent uncompressed whatever
Accept-Encoding says; concurrent requests answered alike; SIGINT stopping the server with exit 0 and the
port released; a folder that is no reconstruction refused before any device work.
Environment: HANDSPLAT_BINARY, HANDSPLAT_VIEW_RUN.
"""

import http.client
import json
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

BINARY = os.environ["HANDSPLAT_BINARY"]
RUN = os.environ["HANDSPLAT_VIEW_RUN"]
failures = []


def check(cond, msg):
    print(("ok   " if cond else "FAIL ") + msg)
    if not cond:
        failures.append(msg)


def start(folder):
    proc = subprocess.Popen([BINARY, "view", folder, "--port", "0"], stdout=subprocess.PIPE, text=True)
    deadline = time.time() + 30
    while time.time() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        print("server:", line.rstrip())
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        if m:
            return proc, int(m.group(1))
    proc.kill()
    raise SystemExit("handsplat view printed no URL")


def get(port, path, headers=None):
    """(status, headers, body) for a GET sent with `path` exactly as given (no client-side normalising)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    conn.putrequest("GET", path, skip_accept_encoding=True)
    for k, v in (headers or {}).items():
        conn.putheader(k, v)
    conn.endheaders()
    res = conn.getresponse()
    body = res.read()
    conn.close()
    return res.status, {k.lower(): v for k, v in res.getheaders()}, body


def png_size(body):
    if body[:8] != b"\x89PNG\r\n\x1a\n":
        return None
    return struct.unpack(">II", body[16:24])


proc, port = start(RUN)
try:
    # Routes and content types.
    for path, ctype, must_hold in [
        ("/", "text/html", b'type="importmap"'),
        ("/app/viewer.js", "text/javascript", b"SparkRenderer"),
        ("/app/style.css", "text/css", b"#view3d"),
        ("/vendor/three/build/three.module.js", "text/javascript", b"export"),
        ("/vendor/three/examples/jsm/controls/OrbitControls.js", "text/javascript", b"OrbitControls"),
        ("/files/summary.json", "application/json", b'"psnr_masked_db"'),
    ]:
        status, headers, body = get(port, path)
        check(status == 200 and headers.get("content-type", "").startswith(ctype) and must_hold in body,
              f"{path}: 200 {ctype} holding {must_hold!r} (got {status} {headers.get('content-type')}, {len(body)} bytes)")

    # Static files go out as they are, even to a client that accepts brotli (httplib's brotli takes
    # seconds on Spark's module).
    t0 = time.time()
    status, headers, body = get(port, "/vendor/spark/spark.module.js", {"Accept-Encoding": "br, gzip"})
    check(status == 200 and "content-encoding" not in headers and b"SplatMesh" in body and time.time() - t0 < 5,
          f"/vendor/spark/spark.module.js: 200, uncompressed ({len(body)} bytes, {headers.get('content-encoding')}, "
          f"{time.time() - t0:.2f} s)")

    status, headers, body = get(port, "/api/scene")
    scene = json.loads(body)
    cam = scene["camera"]
    check(status == 200 and headers.get("content-type") == "application/json", "/api/scene: 200 application/json")
    check(len(scene["frames"]) == 8 and scene["stages"] == ["initial", "single", "joint"]
          and scene["agents"] == ["right", "left", "object"] and (cam["width"], cam["height"]) == (128, 128)
          and len(cam["world_to_camera"]) == 16,
          f"/api/scene: 8 frames, three stages and agents, a 128x128 camera (got {len(scene['frames'])} frames, "
          f"stages {scene['stages']}, agents {scene['agents']}, {cam['width']}x{cam['height']})")
    for kind in ["input", "mask"]:
        status, headers, body = get(port, f"/api/frames/3/{kind}.png")
        check(status == 200 and headers.get("content-type") == "image/png" and png_size(body) == (128, 128),
              f"/api/frames/3/{kind}.png: a 128x128 PNG (got {status}, {png_size(body)})")

    def splat(frame, stage, agent):
        status, headers, body = get(port, f"/api/frames/{frame}/{stage}/{agent}.splat")
        if status != 200:
            return status, headers, body, []
        return status, headers, body, [struct.unpack_from("<6f8B", body, i) for i in range(0, len(body), 32)]

    for agent in scene["agents"]:
        status, headers, body, rows = splat(3, "joint", agent)
        ok = status == 200 and headers.get("content-type") == "application/octet-stream" and len(body) % 32 == 0
        ok = ok and len(rows) > 0
        # In front of the camera (the sample's camera is the world frame), positive scales, unit rotations.
        ok = ok and all(r[2] > 0.05 and min(r[3:6]) > 0 for r in rows)
        ok = ok and all(abs(sum(((q - 128) / 128) ** 2 for q in r[10:14]) - 1) < 0.05 for r in rows)
        check(ok, f"/api/frames/3/joint/{agent}.splat: {len(rows)} records of 32 bytes, in front of the camera, "
                  f"positive scales, unit quaternions (status {status})")
    differs = lambda a, b: a[2] != b[2]
    check(differs(splat(0, "joint", "right"), splat(7, "joint", "right")), "right hand: frame 0 and frame 7 differ")
    check(differs(splat(3, "initial", "object"), splat(3, "joint", "object")), "object: initial and joint differ")
    same = splat(5, "single", "left")[2] == splat(5, "single", "left")[2]
    check(same, "the same request twice: the same bytes")

    status, headers, body = get(port, "/api/frames/3/joint/object.mesh")
    ok = status == 200 and len(body) >= 12
    if ok:
        magic, v, f = struct.unpack_from("<3I", body)
        faces = struct.unpack_from(f"<{3 * f}I", body, 12 + 12 * v) if len(body) == 12 + 12 * (v + f) else ()
        ok = magic == 0x314D5348 and v > 3 and f > 0 and len(faces) == 3 * f and max(faces) < v
    check(ok, f"/api/frames/3/joint/object.mesh: HSM1, V vertices, F faces, ids < V (status {status})")
    # The joint stage's meshes are those `handsplat reconstruct` wrote to meshes/ (the same posing).
    for agent in scene["agents"]:
        status, _, body = get(port, f"/api/frames/3/joint/{agent}.mesh")
        v = struct.unpack_from("<3I", body)[1] if status == 200 else 0
        served = struct.unpack_from(f"<{3 * v}f", body, 12) if v else ()
        with open(os.path.join(RUN, "meshes", f"{3:06d}_{agent}.ply"), "rb") as f:
            ply = f.read()
        header, data = ply.split(b"end_header\n", 1)
        n = int(re.search(rb"element vertex (\d+)", header).group(1))
        stride = 12 + 3 * (b"property uchar red" in header)
        written = [x for i in range(n) for x in struct.unpack_from("<3f", data, i * stride)]
        check(v == n and max(abs(a - b) for a, b in zip(served, written)) < 1e-6,
              f"/api/frames/3/joint/{agent}.mesh: the {n} vertices of meshes/000003_{agent}.ply (got {v})")

    # Refusals, each with a status and a message that says why.
    for path, want, says in [
        ("/api/frames/8/joint/right.splat", 404, "frame 8 is out of range: this output has 8 frames, 0..7"),
        ("/api/frames/-1/joint/right.mesh", 404, "out of range"),
        ("/api/frames/8/input.png", 404, "out of range"),
        ("/api/frames/x1/joint/right.splat", 400, "not a frame number"),
        ("/api/frames/3/stage3/right.splat", 404, "no stage 'stage3': this output has initial, single, joint"),
        ("/api/frames/3/joint/thumb.splat", 404, "no agent 'thumb'"),
        ("/files/../run.json", 403, "leaves the served folder"),
        ("/files/%2e%2e/%2e%2e/etc/passwd", 403, "leaves"),
        ("/files/renders/..%2f..%2frun.json", 403, "leaves"),
        ("/files/..%5crun.json", 403, "leaves"),
        ("/app/../../CMakeLists.txt", 403, "leaves"),
        ("/vendor/three/../../package-lock.json", 403, "leaves"),
        ("/vendor/spark/../package.json", 403, "leaves"),
        ("/files//etc/passwd", 404, "not a file"),
        ("/files/renders", 404, "not a file"),
        ("/files/no_such.json", 404, "not a file"),
        ("/etc/passwd", 404, "no such page"),
    ]:
        status, headers, body = get(port, path)
        check(status == want and says.encode() in body,
              f"{path}: {want} saying {says!r} (got {status} {body[:90]!r})")

    # A symbolic link inside the output folder that points out of it is refused as well.
    outside = tempfile.NamedTemporaryFile(prefix="handsplat_view_secret_", suffix=".txt", delete=False)
    outside.write(b"secret")
    outside.close()
    link = os.path.join(RUN, ".view_test_link.txt")
    if os.path.lexists(link):
        os.remove(link)
    os.symlink(outside.name, link)
    try:
        status, _, body = get(port, "/files/.view_test_link.txt")
        check(status == 403 and b"secret" not in body, f"/files/<link out of the folder>: 403 (got {status})")
    finally:
        os.remove(link)
        os.remove(outside.name)

    # Concurrent requests: engine posing (serialised on the device) mixed with files, all answered, and
    # each the same as when asked alone.
    paths = [f"/api/frames/{t}/{s}/{a}.splat" for t in (1, 4) for s in ("initial", "joint") for a in ("right", "object")]
    paths += ["/api/frames/2/joint/left.mesh", "/api/frames/6/input.png", "/files/summary.json", "/app/viewer.js"] * 2
    alone = {p: get(port, p)[2] for p in set(paths)}
    t0 = time.time()
    with ThreadPoolExecutor(max_workers=len(paths)) as pool:
        results = list(pool.map(lambda p: get(port, p), paths))
    check(all(r[0] == 200 and r[2] == alone[p] for p, r in zip(paths, results)),
          f"{len(paths)} concurrent requests: all 200 and equal to the answers alone ({time.time() - t0:.2f} s)")

    # SIGINT: a clean stop, exit code 0, the port released.
    proc.send_signal(signal.SIGINT)
    try:
        code = proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        code = None
    rest = proc.stdout.read() if code is not None else ""
    check(code == 0 and "stopped" in rest, f"SIGINT: exit code 0 and 'stopped' (got {code}, {rest.strip()!r})")
    with socket.socket() as s:
        refused = s.connect_ex(("127.0.0.1", port)) != 0
    check(refused, f"after SIGINT nothing listens on port {port}")
finally:
    if proc.poll() is None:
        proc.kill()
        proc.wait()

# A folder that is no reconstruction: refused, naming the file it lacks.
with tempfile.TemporaryDirectory() as empty:
    r = subprocess.run([BINARY, "view", empty, "--port", "0"], capture_output=True, text=True, timeout=30)
    check(r.returncode != 0 and "config.json" in r.stderr, f"an empty folder: refused naming config.json ({r.stderr.strip()!r})")

print(f"{len(failures)} failed" if failures else "all checks passed")
sys.exit(1 if failures else 0)
