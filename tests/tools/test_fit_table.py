#!/usr/bin/python3
"""tools/fit_table.py end to end on a 4-frame 64x64 flat-shaded synthetic sequence it generates itself,
with a configuration of a few iterations: the table lists per-agent PSNR and the metrics of every stage,
a second run skips the finished pair, and a bad experiments file or a missing binary fails with a
message naming the field or the path. Run by CTest as tools.fit_table (HANDSPLAT_BINARY = the built
handsplat).
"""
import json
import os
import subprocess
import sys
import tempfile
import unittest

ROOT = os.environ.get("HANDSPLAT_SOURCE_DIR", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
TOOL = os.path.join(ROOT, "tools", "fit_table.py")
BINARY = os.environ.get("HANDSPLAT_BINARY", os.path.join(ROOT, "build", "handsplat"))
MODELS = os.path.join(ROOT, "data", "models")

TINY = {
    "frames": {"count": 4},
    "agents": {"hand_gaussians": 256, "object_gaussians": 256, "triplane_resolution": 16, "triplane_channels": 8,
               "appearance": [16], "deformation": [16]},
    "single": {"iterations": 4},
    "joint": {"iterations": 2, "batch_frames": 2},
    "schedule": {"log_every": 2, "checkpoint_every": 5},
    "output": {"renders": False, "video": False, "exr": False, "meshes": False, "diagnostic_frames": 2},
}


def tool(*args):
    return subprocess.run([sys.executable, TOOL, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


class FitTable(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory(prefix="handsplat-fit-table-")
        cls.dir = cls.tmp.name
        cls.root = os.path.join(cls.dir, "fit")
        cls.experiments = os.path.join(cls.dir, "experiments.json")
        with open(cls.experiments, "w") as f:
            json.dump({"base": {"profile": "fast"},
                       "sequences": [{"name": "box_flat", "dir": os.path.join(cls.dir, "seqs", "box_flat"),
                                      "synth": ["--frames", "4", "--size", "64x64", "--object", "box", "--seed", "5",
                                                "--noise", "0", "--shading", "flat", "--models", MODELS]}],
                       "configs": [{"name": "tiny", "config": TINY}]}, f)
        cls.first = tool(cls.experiments, "--root", cls.root, "--handsplat", BINARY, "--models", MODELS)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_table_has_every_stage_and_agent(self):
        self.assertEqual(self.first.returncode, 0, self.first.stderr)
        with open(os.path.join(self.root, "table.json")) as f:
            table = json.load(f)
        self.assertEqual(len(table["rows"]), 1)
        row = table["rows"][0]
        self.assertEqual((row["sequence"], row["config"]), ("box_flat", "tiny"))
        for stage in ("initial", "single", "joint"):
            for agent in ("right", "left", "object"):
                self.assertIsInstance(row["psnr_agent_db"][stage][agent], float, (stage, agent))
            for key in ("psnr_masked_db", "cd_h", "cd", "f10", "mpjpe"):
                self.assertIsInstance(row[key][stage], float, (key, stage))
        # Exact initial parameters: the initial hands are the truth.
        self.assertLess(row["mpjpe"]["initial"], 1e-3)
        self.assertLess(row["mpjpe_right"]["initial"], 1e-3)
        self.assertGreater(row["wall_seconds"], 0)
        with open(os.path.join(self.root, "table.md")) as f:
            md = f.read()
        self.assertIn("| box_flat | tiny |", md)
        self.assertIn("PSNR object (dB)", md)
        self.assertIn(" → ", md)
        # The sequence was generated flat, and the run wrote its side-by-side pictures.
        with open(os.path.join(self.dir, "seqs", "box_flat", "sequence.json")) as f:
            self.assertEqual(json.load(f)["generator"], {"shading": "flat"})
        for stage in ("initial", "single", "joint"):
            self.assertTrue(os.path.exists(os.path.join(self.root, "box_flat", "tiny", "diagnostics", stage + ".png")))

    def test_second_run_skips_the_finished_pair(self):
        self.assertEqual(self.first.returncode, 0, self.first.stderr)
        again = tool(self.experiments, "--root", self.root, "--handsplat", BINARY, "--models", MODELS)
        self.assertEqual(again.returncode, 0, again.stderr)
        self.assertIn("skipped", again.stderr)

    def test_bad_experiments_name_the_field(self):
        bad = os.path.join(self.dir, "bad.json")
        with open(bad, "w") as f:
            json.dump({"sequences": [{"name": "s", "dir": "x", "synth": "--object box"}], "configs": [{"name": "c"}]}, f)
        p = tool(bad, "--root", os.path.join(self.dir, "bad"), "--handsplat", BINARY)
        self.assertEqual(p.returncode, 2)
        self.assertIn("sequences[0].synth", p.stderr)
        with open(bad, "w") as f:
            f.write('{"sequences": [}')
        p = tool(bad, "--handsplat", BINARY)
        self.assertEqual(p.returncode, 2)
        self.assertIn("not valid JSON", p.stderr)
        # A configuration field handsplat does not know is refused by handsplat, with its name.
        with open(bad, "w") as f:
            json.dump({"sequences": [{"name": "s", "dir": self.dir}],
                       "configs": [{"name": "c", "config": {"single": {"iteratons": 3}}}]}, f)
        p = tool(bad, "--root", os.path.join(self.dir, "bad"), "--handsplat", BINARY)
        self.assertEqual(p.returncode, 2)
        self.assertIn("single.iteratons", p.stderr)

    def test_missing_binary_is_named(self):
        p = tool(self.experiments, "--handsplat", os.path.join(self.dir, "no-such-handsplat"))
        self.assertEqual(p.returncode, 2)
        self.assertIn("no-such-handsplat", p.stderr)


if __name__ == "__main__":
    unittest.main()
