#!/usr/bin/python3
"""Runs a list of reconstruction experiments and writes their fit table (docs/training.md, "Fitting the frames").

    tools/fit_table.py EXPERIMENTS.json [--root out/fit] [--handsplat build/handsplat] [--models data/models]
                       [--only-seq NAME ...] [--only-config NAME ...] [--stage1-only] [--force]

EXPERIMENTS.json (tools/fit_experiments.json is an example):

    {
      "base": {"profile": "fast"},                      optional, the configuration every entry starts from
      "sequences": [
        {"name": "sample", "dir": "data/sample"},
        {"name": "box5_flat", "dir": "out/seqs/box5_flat",
         "synth": ["--object", "box", "--seed", "5", "--noise", "0", "--shading", "flat"]}
      ],
      "configs": [
        {"name": "fast", "config": {}},
        {"name": "fast_3000", "config": {"single": {"iterations": 3000}}}
      ]
    }

A sequence whose folder has no sequence.json is generated with `handsplat synth --out DIR <synth args>`
(without synth args it is an error). Each configuration's overrides are merged (recursively) over
`base`; the result is written to ROOT/configs/<config>.json and checked with `handsplat reconstruct
--print-config` before anything runs. Each (sequence, config) pair runs

    handsplat reconstruct DIR --config ROOT/configs/<config>.json --out ROOT/<sequence>/<config> --models M --quiet

unless ROOT/<sequence>/<config>/summary.json exists from a run of the same configuration and sequence
(--force reruns it). --stage1-only adds {"joint": {"iterations": 0}} and switches off renders, video,
EXR and meshes (the joint columns then repeat stage 1). Relative paths in EXPERIMENTS.json are taken
from the current folder (run it from the repository root).

Writes ROOT/table.md and ROOT/table.json: per pair, PSNR inside each agent's visible mask and inside
their union (summary.json psnr_agent_db, psnr_masked_db), CD_h, CD, F10, MPJPE (mean of the hands, and
per hand from the stages' evaluation.json) for initial -> stage 1 -> stage 2, and the wall time
(summary.json timings.total_seconds). A pair that fails is reported in the table and by the exit code
(1); the other pairs still run. Python 3 and numpy only.
"""
import argparse
import copy
import json
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

STAGES = ("initial", "single", "joint")
AGENTS = ("right", "left", "object")
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
STAGE1_ONLY = {"joint": {"iterations": 0}, "output": {"renders": False, "video": False, "exr": False, "meshes": False}}
# Where each stage's evaluation.json lies inside a run's folder (host/train/reconstruct.cpp).
EVALUATION_FILES = {"initial": "stages/initial/evaluation.json", "single": "stages/single/evaluation.json",
                    "joint": "evaluation.json"}


class FitTableError(Exception):
    """A problem the user can fix: bad experiments file, missing binary, a failed command."""


def merge(base, over):
    """Recursive merge of JSON objects: `over` wins, objects are merged key by key, anything else replaced."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def kind(v):
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}.get(
        type(v), "a number")


def load_experiments(path):
    """Returns (base, sequences, configs), each entry checked; errors name the file and the field."""
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except OSError as e:
        raise FitTableError(f"{path}: cannot read: {e.strerror}")
    except json.JSONDecodeError as e:
        raise FitTableError(f"{path}: not valid JSON: {e.msg} at line {e.lineno}, column {e.colno}")

    def fail(field, what):
        raise FitTableError(f"{path}: {field}: {what}")

    if not isinstance(doc, dict):
        fail("(top level)", f"is {kind(doc)}, expected an object with 'sequences' and 'configs'")
    for key in doc:
        if key not in ("base", "sequences", "configs", "comment"):
            fail(key, "unknown field, expected one of base, sequences, configs, comment")
    base = doc.get("base", {"profile": "fast"})
    if not isinstance(base, dict):
        fail("base", f"is {kind(base)}, expected a configuration object such as {{\"profile\": \"fast\"}}")

    def entries(key, fields):
        lst = doc.get(key)
        if not isinstance(lst, list) or not lst:
            fail(key, f"is {'missing' if lst is None else kind(lst)}, expected a non-empty list")
        names = set()
        for i, e in enumerate(lst):
            where = f"{key}[{i}]"
            if not isinstance(e, dict):
                fail(where, f"is {kind(e)}, expected an object")
            for k in e:
                if k not in fields:
                    fail(f"{where}.{k}", f"unknown field, expected one of {', '.join(fields)}")
            name = e.get("name")
            if not isinstance(name, str) or not NAME_RE.match(name):
                fail(f"{where}.name", f"is {json.dumps(name)}, expected a name of letters, digits, '.', '_', '-'")
            if name in names:
                fail(f"{where}.name", f"'{name}' is used twice")
            names.add(name)
        return lst

    seqs = entries("sequences", ("name", "dir", "synth", "comment"))
    for i, s in enumerate(seqs):
        if not isinstance(s.get("dir"), str) or not s["dir"]:
            fail(f"sequences[{i}].dir", f"is {json.dumps(s.get('dir'))}, expected a folder path")
        synth = s.get("synth")
        if synth is not None:
            if not isinstance(synth, list) or not all(isinstance(a, str) for a in synth):
                fail(f"sequences[{i}].synth", f"is {json.dumps(synth)}, expected a list of strings "
                     "(handsplat synth arguments, e.g. [\"--object\", \"box\", \"--seed\", \"5\"])")
            if "--out" in synth:
                fail(f"sequences[{i}].synth", "holds --out; the folder is 'dir'")
    cfgs = entries("configs", ("name", "config", "comment"))
    for i, c in enumerate(cfgs):
        if not isinstance(c.get("config", {}), dict):
            fail(f"configs[{i}].config", f"is {kind(c['config'])}, expected an object of configuration overrides")
    return base, seqs, cfgs


def run(cmd, what):
    """Runs cmd; raises FitTableError with the tail of its output when it fails."""
    try:
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    except OSError as e:
        raise FitTableError(f"{what}: cannot run {cmd[0]}: {e.strerror}")
    if p.returncode != 0:
        tail = "\n".join((p.stderr.strip() or p.stdout.strip()).splitlines()[-12:])
        raise FitTableError(f"{what}: exit code {p.returncode}:\n{tail}")
    return p.stdout


def write_atomically(path, text):
    d = os.path.dirname(path) or "."
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", dir=d)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def ensure_sequence(handsplat, seq, log):
    d = seq["dir"]
    if os.path.exists(os.path.join(d, "sequence.json")):
        return
    if seq.get("synth") is None:
        raise FitTableError(f"sequence '{seq['name']}': {d} has no sequence.json and the entry has no 'synth' "
                            "arguments to generate it")
    log(f"generating {seq['name']}: handsplat synth --out {d} {' '.join(seq['synth'])}")
    run([handsplat, "synth", "--out", d] + seq["synth"], f"handsplat synth for sequence '{seq['name']}'")


def effective_config(handsplat, config_file, name):
    out = run([handsplat, "reconstruct", "--config", config_file, "--print-config"], f"configuration '{name}'")
    try:
        return json.loads(out)
    except json.JSONDecodeError:
        raise FitTableError(f"configuration '{name}': handsplat --print-config printed no JSON")


def number(v):
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def hand_mpjpe(run_dir, stage):
    """Mean over frames of each hand's MPJPE (mm) from the stage's evaluation.json; None where absent."""
    path = os.path.join(run_dir, EVALUATION_FILES[stage])
    try:
        with open(path, encoding="utf-8") as f:
            frames = json.load(f).get("frames", [])
    except (OSError, json.JSONDecodeError):
        return {"right": None, "left": None}
    out = {}
    for hand in ("right", "left"):
        vals = np.array([number(fr.get(f"mpjpe_{hand}")) for fr in frames], dtype=float)
        vals = vals[np.isfinite(vals)]
        out[hand] = float(np.mean(vals)) if vals.size else None
    return out


def row_of(seq, cfg, run_dir, stage1_only):
    with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as f:
        s = json.load(f)
    metrics = s.get("metrics") or {}
    agent_psnr = s.get("psnr_agent_db") or {}
    union_psnr = s.get("psnr_masked_db") or {}
    row = {"sequence": seq["name"], "config": cfg["name"], "dir": run_dir, "stage1_only": stage1_only,
           "psnr_agent_db": {st: {a: number((agent_psnr.get(st) or {}).get(a)) for a in AGENTS} for st in STAGES},
           "psnr_masked_db": {st: number(union_psnr.get(st)) for st in STAGES},
           "wall_seconds": number((s.get("timings") or {}).get("total_seconds"))}
    for key in ("cd_h", "cd_h_right", "cd_h_left", "cd", "f5", "f10", "mpjpe"):
        row[key] = {st: number((metrics.get(st) or {}).get(key)) for st in STAGES}
    per_hand = {st: hand_mpjpe(run_dir, st) for st in STAGES}
    for hand in ("right", "left"):
        row[f"mpjpe_{hand}"] = {st: per_hand[st][hand] for st in STAGES}
    return row


def cell(values, digits):
    def one(v):
        return "—" if v is None else f"{v:.{digits}f}"
    return " → ".join(one(v) for v in values)


def markdown(rows, stage1_only):
    head = ["sequence", "config", "PSNR right (dB)", "PSNR left (dB)", "PSNR object (dB)", "PSNR union (dB)",
            "CD_h (cm²)", "CD (cm²)", "F10 (%)", "MPJPE (mm)", "wall (s)"]
    lines = ["Each cell: initial → stage 1 → stage 2" + (" (--stage1-only: stage 2 not run, it repeats stage 1)"
                                                          if stage1_only else "") +
             ". PSNR inside each agent's visible mask and inside their union; MPJPE is the mean of both hands"
             " (per hand in table.json).", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['sequence']} | {r['config']} | failed: {r['error'].splitlines()[0]} |" +
                         " |" * (len(head) - 3))
            continue
        cols = [r["sequence"], r["config"]]
        cols += [cell([r["psnr_agent_db"][st][a] for st in STAGES], 1) for a in AGENTS]
        cols.append(cell([r["psnr_masked_db"][st] for st in STAGES], 1))
        cols.append(cell([r["cd_h"][st] for st in STAGES], 2))
        cols.append(cell([r["cd"][st] for st in STAGES], 2))
        cols.append(cell([r["f10"][st] for st in STAGES], 1))
        cols.append(cell([r["mpjpe"][st] for st in STAGES], 2))
        cols.append("—" if r["wall_seconds"] is None else f"{r['wall_seconds']:.0f}")
        lines.append("| " + " | ".join(cols) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("experiments", help="experiments JSON file (see tools/fit_experiments.json)")
    ap.add_argument("--root", default="out/fit", help="output folder of every run and the table (default out/fit)")
    ap.add_argument("--handsplat", default="build/handsplat", help="the handsplat binary (default build/handsplat)")
    ap.add_argument("--models", default="data/models", help="hand models folder (default data/models)")
    ap.add_argument("--only-seq", action="append", default=[], metavar="NAME",
                    help="run only this sequence (repeatable, or comma-separated)")
    ap.add_argument("--only-config", action="append", default=[], metavar="NAME",
                    help="run only this configuration (repeatable, or comma-separated)")
    ap.add_argument("--stage1-only", action="store_true",
                    help="joint.iterations 0 and no renders, video, EXR or meshes (faster)")
    ap.add_argument("--force", action="store_true", help="rerun pairs whose summary.json exists")
    ap.add_argument("--quiet", action="store_true", help="print only the table")
    args = ap.parse_args(argv)
    log = (lambda msg: None) if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))

    try:
        handsplat = args.handsplat
        if not os.path.isfile(handsplat) or not os.access(handsplat, os.X_OK):
            raise FitTableError(f"--handsplat {handsplat}: no such executable; build it (cmake --build build "
                                "--target handsplat_cli) or pass --handsplat PATH")
        handsplat = os.path.abspath(handsplat)
        base, seqs, cfgs = load_experiments(args.experiments)

        def pick(entries, only, flag):
            wanted = [n for o in only for n in o.split(",") if n]
            if not wanted:
                return entries
            known = {e["name"] for e in entries}
            for n in wanted:
                if n not in known:
                    raise FitTableError(f"{flag} {n}: not in {args.experiments} (names: {', '.join(sorted(known))})")
            return [e for e in entries if e["name"] in wanted]

        seqs = pick(seqs, args.only_seq, "--only-seq")
        cfgs = pick(cfgs, args.only_config, "--only-config")

        # Every configuration is checked by handsplat itself before anything runs.
        config_files, effective = {}, {}
        for c in cfgs:
            full = merge(base, c.get("config", {}))
            if args.stage1_only:
                full = merge(full, STAGE1_ONLY)
            path = os.path.join(args.root, "configs", c["name"] + (".stage1.json" if args.stage1_only else ".json"))
            write_atomically(path, json.dumps(full, indent=2) + "\n")
            config_files[c["name"]] = path
            effective[c["name"]] = effective_config(handsplat, path, c["name"])

        rows, failed = [], 0
        for s in seqs:
            try:
                ensure_sequence(handsplat, s, log)
            except FitTableError as e:
                for c in cfgs:
                    rows.append({"sequence": s["name"], "config": c["name"], "error": str(e)})
                failed += len(cfgs)
                log(f"error: {e}")
                continue
            for c in cfgs:
                run_dir = os.path.join(args.root, s["name"], c["name"])
                summary = os.path.join(run_dir, "summary.json")
                fresh = True
                if os.path.exists(summary) and not args.force:
                    try:
                        with open(summary, encoding="utf-8") as f:
                            old = json.load(f)
                        same = (old.get("config") == effective[c["name"]] and
                                os.path.normpath(old.get("sequence", "")) == os.path.abspath(s["dir"]))
                    except (OSError, json.JSONDecodeError):
                        same = False
                    if same:
                        fresh = False
                        log(f"{s['name']} / {c['name']}: summary.json exists, skipped (--force reruns it)")
                    else:
                        log(f"{s['name']} / {c['name']}: summary.json is from another configuration or sequence, "
                            "rerunning")
                if fresh:
                    log(f"{s['name']} / {c['name']}: handsplat reconstruct {s['dir']} -> {run_dir}")
                    try:
                        run([handsplat, "reconstruct", s["dir"], "--config", config_files[c["name"]], "--out", run_dir,
                             "--models", args.models, "--quiet"], f"reconstruct {s['name']} / {c['name']}")
                    except FitTableError as e:
                        rows.append({"sequence": s["name"], "config": c["name"], "error": str(e)})
                        failed += 1
                        log(f"error: {e}")
                        continue
                rows.append(row_of(s, c, run_dir, args.stage1_only))

        table = markdown(rows, args.stage1_only)
        write_atomically(os.path.join(args.root, "table.md"), table)
        write_atomically(os.path.join(args.root, "table.json"),
                         json.dumps({"experiments": os.path.abspath(args.experiments), "handsplat": handsplat,
                                     "stage1_only": args.stage1_only, "stages": list(STAGES), "rows": rows},
                                    indent=2) + "\n")
        print(table, end="")
        log(f"wrote {os.path.join(args.root, 'table.md')} and table.json")
        return 1 if failed else 0
    except FitTableError as e:
        print(f"fit_table.py: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
