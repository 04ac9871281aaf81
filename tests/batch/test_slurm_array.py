#!/usr/bin/python3
"""tools/slurm/ end to end on a real single-node SLURM that this test starts and stops itself.

munged with a fresh key, slurmctld and slurmd (Debian slurm-wlm) as root from a generated slurm.conf without
cgroups (proctrack/linuxproc, task/none, select/cons_tres, state and spool folders in a temporary folder, ports
of its own, SLURM_CONF pointing at it), two fake GPUs (character devices made with mknod) as gres so --gpu has
something to grant. A manifest of three tiny `handsplat synth` sequences, one broken, goes through
tools/slurm/submit.sh as a job array: the broken task fails and the others finish, one log per task names the
GPU SLURM granted, `handsplat report` tabulates the set; a resubmission with --unfinished queues only the broken
entry and leaves the finished ones alone; a task granted a GPU that handsplat cannot use refuses to train.
Skipped (exit 77) with the reason where SLURM cannot start (no slurm-wlm/munge, not root); a failure under CI=true.
"""

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time

ROOT = os.path.abspath(os.environ.get("HANDSPLAT_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", "..")))
BINARY = os.environ.get("HANDSPLAT_BINARY", os.path.join(ROOT, "build", "handsplat"))
SUBMIT = os.path.join(ROOT, "tools", "slurm", "submit.sh")
MODELS = os.path.join(ROOT, "data", "models")
SKIP = 77  # CTest SKIP_RETURN_CODE
SEARCH = os.environ.get("PATH", "") + ":/usr/sbin:/sbin"
failures = []


def skip(msg):
    if os.environ.get("CI") == "true":
        print("slurm_array: FAILED:", msg, "(CI=true: a skipped test fails)")
        sys.exit(1)
    print("slurm_array: SKIPPED:", msg)
    sys.exit(SKIP)


def check(cond, msg):
    if not cond:
        failures.append(msg)
        print("FAIL:", msg)


def tool(name):
    path = shutil.which(name, path=SEARCH)
    if not path:
        skip(f"'{name}' not found (Debian slurm-wlm and munge; tools/setup.sh installs them)")
    return path


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def tail(path, n=15):
    try:
        with open(path, errors="replace") as f:
            return "".join(f.readlines()[-n:])
    except OSError:
        return "(none)"


class Slurm:
    """munged, slurmctld and slurmd in `tmp`; every process is started here and stopped by its own pid."""

    def __init__(self, tmp):
        self.tmp = tmp
        self.procs = []
        self.node = socket.gethostname().split(".")[0]
        self.gpus = 0
        self.env = dict(os.environ, SLURM_CONF=os.path.join(tmp, "slurm.conf"), PATH=SEARCH)

    def spawn(self, name, args):
        log = open(os.path.join(self.tmp, name + ".out"), "w")
        p = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=self.env, start_new_session=True)
        self.procs.append((name, p))
        return p

    def start(self):
        t = self.tmp
        munge_dir = os.path.join(t, "munge")
        os.makedirs(munge_dir, mode=0o700)
        key = os.path.join(munge_dir, "munge.key")
        with open(key, "wb") as f:
            f.write(os.urandom(1024))
        os.chmod(key, 0o400)
        sock = os.path.join(munge_dir, "munge.socket")
        self.spawn("munged", [tool("munged"), "-F", "--force", f"--socket={sock}", f"--key-file={key}",
                              f"--pid-file={munge_dir}/pid", f"--seed-file={munge_dir}/seed", f"--log-file={munge_dir}/log"])
        for _ in range(50):
            if os.path.exists(sock):
                break
            time.sleep(0.1)
        else:
            skip("munged did not start: " + tail(os.path.join(t, "munged.out")))
        # Two fake GPUs: slurmd wants character devices; without mknod the array runs without --gpu.
        try:
            for i in range(2):
                os.mknod(os.path.join(t, f"gpu{i}"), 0o600 | 0o020000, os.makedev(1, 3))
            self.gpus = 2
        except OSError as e:
            print(f"slurm_array: note: no fake GPUs ({e}); the array runs without --gpu")
        for d in ("state", "spool"):
            os.makedirs(os.path.join(t, d))
        gres = f"Gres=gpu:{self.gpus} " if self.gpus else ""
        conf = f"""ClusterName=handsplattest
SlurmctldHost={self.node}(127.0.0.1)
SlurmUser=root
SlurmdUser=root
SlurmctldPort={free_port()}
SlurmdPort={free_port()}
AuthType=auth/munge
AuthInfo=socket={sock}
CredType=cred/munge
StateSaveLocation={t}/state
SlurmdSpoolDir={t}/spool
SlurmctldPidFile={t}/slurmctld.pid
SlurmdPidFile={t}/slurmd.pid
SlurmctldLogFile={t}/slurmctld.log
SlurmdLogFile={t}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
{"GresTypes=gpu" if self.gpus else ""}
NodeName={self.node} NodeAddr=127.0.0.1 CPUs={os.cpu_count()} RealMemory=1000 {gres}State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
"""
        with open(os.path.join(t, "slurm.conf"), "w") as f:
            f.write(conf)
        if self.gpus:
            with open(os.path.join(t, "gres.conf"), "w") as f:
                f.write(f"NodeName={self.node} Name=gpu File={t}/gpu[0-1]\n")
        conf_file = os.path.join(t, "slurm.conf")
        self.spawn("slurmctld", [tool("slurmctld"), "-D", "-f", conf_file])
        self.spawn("slurmd", [tool("slurmd"), "-D", "-f", conf_file, "-N", self.node])
        deadline = time.time() + 30
        state = ""
        while time.time() < deadline:
            for name, p in self.procs:
                if p.poll() is not None:
                    skip(f"{name} exited with {p.returncode}:\n{tail(os.path.join(t, name + '.out'))}"
                         f"{tail(os.path.join(t, name + '.log'))}")
            r = subprocess.run([tool("sinfo"), "-h", "-o", "%T"], env=self.env, capture_output=True, text=True)
            state = r.stdout.strip()
            if state == "idle":
                return
            time.sleep(0.3)
        skip(f"the node did not become idle in 30 s (sinfo: '{state}'):\n{tail(os.path.join(t, 'slurmctld.log'))}"
             f"{tail(os.path.join(t, 'slurmd.log'))}")

    def stop(self):
        try:
            subprocess.run([shutil.which("scancel", path=SEARCH) or "scancel", "--user=root"], env=self.env,
                           capture_output=True, timeout=15)
        except (OSError, subprocess.TimeoutExpired):
            pass
        for _, p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
        for _, p in reversed(self.procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def submit(slurm, manifest, root, *args, env_extra=None):
    """submit.sh, then waits for the array to leave the queue (sbatch --wait polls in growing steps)."""
    env = dict(slurm.env, HANDSPLAT_BIN=BINARY, **(env_extra or {}))
    env.pop("SLURM_ARRAY_TASK_ID", None)
    r = subprocess.run(["bash", SUBMIT, manifest, root, *args, "--", "--parsable", "--cpus-per-task=1"], env=env,
                       capture_output=True, text=True)
    print(r.stdout + r.stderr, end="")
    if r.returncode != 0:
        failures.append(f"submit.sh {' '.join(args)} exited with {r.returncode}")
        return None, r.stdout
    job = r.stdout.strip().splitlines()[-1].split(";")[0]
    deadline = time.time() + 120
    while time.time() < deadline:
        q = subprocess.run([tool("squeue"), "-h", "-j", job, "-o", "%i"], env=slurm.env, capture_output=True, text=True)
        if not q.stdout.strip():
            break
        time.sleep(0.3)
    else:
        failures.append(f"job {job} still queued after 120 s")
    return job, r.stdout


def exit_codes(slurm, job):
    """ArrayTaskId -> exit status, from scontrol (no accounting database here)."""
    r = subprocess.run([tool("scontrol"), "show", "job", job], env=slurm.env, capture_output=True, text=True)
    codes = {}
    for record in r.stdout.split("\n\n"):
        task = re.search(r"ArrayTaskId=(\d+)", record)
        code = re.search(r"ExitCode=(\d+):\d+", record)
        if task and code:
            codes[int(task.group(1))] = int(code.group(1))
    return codes


def status(root, name):
    with open(os.path.join(root, name, "status.json")) as f:
        return json.load(f)


def read(path):
    with open(path, errors="replace") as f:
        return f.read()


def main():
    if not os.path.exists(BINARY):
        print("slurm_array: FAILED: no handsplat binary at", BINARY)
        return 1
    for name in ("munged", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo", "scontrol"):
        tool(name)
    if os.geteuid() != 0:
        skip("slurmd must run as root to start jobs (run the test as root, as CI does)")
    tmp = tempfile.mkdtemp(prefix="handsplat-slurm-")
    slurm = Slurm(tmp)
    try:
        # Three tiny sequences: a (box), broken (sequence.json cut short), c (bottle).
        seqs = os.path.join(tmp, "seqs")
        for name, seed, obj in (("a", 1, "box"), ("broken", 3, "box"), ("c", 2, "bottle")):
            subprocess.run([BINARY, "synth", "--out", os.path.join(seqs, name), "--frames", "4", "--size", "64x64",
                            "--seed", str(seed), "--object", obj, "--supersample", "1", "--models", MODELS],
                           check=True, capture_output=True)
        with open(os.path.join(seqs, "broken", "sequence.json"), "w") as f:
            f.write('{"format": "handsplat-sequence",')
        tiny = {"profile": "fast", "raster": {"deterministic": True},
                "agents": {"hand_gaussians": 256, "object_gaussians": 256, "triplane_resolution": 16,
                           "triplane_channels": 8, "appearance": [16], "deformation": [16]},
                "single": {"iterations": 6}, "joint": {"iterations": 4, "batch_frames": 2},
                "schedule": {"log_every": 2, "checkpoint_every": 2},
                "output": {"video": False, "renders": False, "exr": False, "meshes": False, "diagnostic_frames": 0}}
        manifest = os.path.join(tmp, "manifest.json")
        with open(manifest, "w") as f:
            json.dump({"format": "handsplat-manifest", "version": 1, "config": tiny, "models": MODELS,
                       "sequences": [{"name": n, "path": f"seqs/{n}"} for n in ("a", "broken", "c")]}, f)
        root = os.path.join(tmp, "runs")

        slurm.start()
        t0 = time.time()
        gpu = ["--gpu"] if slurm.gpus else []
        # HANDSPLAT_REQUIRE_GPU=0: the granted GPUs are fake, the tasks train on this machine's OpenCL device.
        job, out = submit(slurm, manifest, root, *gpu, env_extra={"HANDSPLAT_REQUIRE_GPU": "0"})
        print(f"slurm_array: array of 3 done in {time.time() - t0:.1f} s")
        check("--array=0-2" in out, f"submit.sh did not queue entries 0-2: {out}")
        if job:
            check(exit_codes(slurm, job) == {0: 0, 1: 1, 2: 0},
                  f"task exit codes {exit_codes(slurm, job)}, expected 0 for a and c, 1 for the broken one")
            logs = {i: os.path.join(root, "logs", f"{job}_{i}.log") for i in range(3)}
            for i, log in logs.items():
                check(os.path.exists(log), f"no log {log} for task {i}")
            if all(os.path.exists(log) for log in logs.values()):
                for i, log in logs.items():
                    text = read(log)
                    check(f"handsplat task {job}_{i} " in text, f"task {i}'s log does not name its task:\n{text[:400]}")
                    check(f"batch [{i + 1}/3]" in text, f"task {i}'s log does not show entry {i} running")
                    if slurm.gpus:
                        granted = re.search(r"granted GPUs: (\d+) \(SLURM_JOB_GPUS=\d+ CUDA_VISIBLE_DEVICES=(\d+)", text)
                        check(granted is not None, f"task {i}'s log does not name the GPU SLURM granted:\n{text[:400]}")
                check("sequence.json" in read(logs[1]), "the broken task's log does not name its sequence.json")
        for name, want in (("a", "done"), ("broken", "failed"), ("c", "done")):
            s = status(root, name)
            check(s["state"] == want and s["attempts"] == 1, f"{name}: {s['state']} after {s['attempts']} attempts, expected {want} after 1")
        check("sequence.json" in (status(root, "broken")["error"] or ""), "broken's error does not name its sequence.json")

        report = os.path.join(tmp, "report.json")
        r = subprocess.run([BINARY, "report", root, "--json", report, "--markdown", os.path.join(tmp, "report.md")],
                           capture_output=True, text=True)
        check(r.returncode == 0, f"handsplat report exited with {r.returncode}: {r.stderr}")
        if r.returncode == 0:
            rep = json.load(open(report))
            check(rep["by_state"] == {"done": ["a", "c"], "failed": ["broken"]}, f"report states {rep['by_state']}")
            cd_h = [status(root, n)["metrics"]["joint"]["cd_h"] for n in ("a", "c")]
            mean = rep["means"]["joint"]["cd_h"]
            check(mean["count"] == 2 and abs(mean["mean"] - sum(cd_h) / 2) < 1e-9 * abs(sum(cd_h)),
                  f"joint CD_h mean {mean}, expected the mean of {cd_h}")
            check("| broken | failed | 1 |" in r.stdout, "the printed report lacks the failed sequence")

        # Resubmission: only the unfinished entry is queued, and a and c are left alone. At the same time a
        # task granted a (fake) GPU without HANDSPLAT_REQUIRE_GPU=0 must refuse to run on a CPU.
        a_summary = read(os.path.join(root, "a", "summary.json"))
        job2, out2 = submit(slurm, manifest, root, "--unfinished", *gpu, env_extra={"HANDSPLAT_REQUIRE_GPU": "0"})
        check("1 of 3 sequences" in out2 and "--array=1 " in out2, f"--unfinished queued more than the broken entry: {out2}")
        check(status(root, "broken")["attempts"] == 2, "the broken entry did not run again")
        check(status(root, "a")["attempts"] == 1 and status(root, "c")["attempts"] == 1, "a finished entry ran again")
        check(read(os.path.join(root, "a", "summary.json")) == a_summary, "a's summary.json changed")
        if slurm.gpus:
            cpu_only = "[GPU]" not in subprocess.run([BINARY, "devices"], capture_output=True, text=True).stdout
            if cpu_only:
                job3, _ = submit(slurm, manifest, root, "--unfinished", "--gpu", env_extra={"HANDSPLAT_REQUIRE_GPU": ""})
                if job3:
                    text = read(os.path.join(root, "logs", f"{job3}_1.log"))
                    check("not a GPU" in text and exit_codes(slurm, job3) == {1: 3},
                          f"a task granted a GPU ran on a CPU device (exit {exit_codes(slurm, job3)}):\n{text[-600:]}")
                    check(status(root, "broken")["attempts"] == 2, "the refusing task still ran handsplat batch")
        print(f"slurm_array: whole test {time.time() - t0:.1f} s after SLURM started")
    finally:
        slurm.stop()
        if failures:
            for name in ("slurmctld.log", "slurmd.log"):
                print(f"--- {name}\n{tail(os.path.join(tmp, name))}")
        shutil.rmtree(tmp, ignore_errors=True)
    if failures:
        print(f"slurm_array: {len(failures)} failure(s)")
        return 1
    print("slurm_array: passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
