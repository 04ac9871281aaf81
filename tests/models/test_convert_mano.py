#!/usr/bin/python3
"""tools/convert_mano.py on a pickle with the structure of the official MANO files, built here with a
stand-in `chumpy` package (Ch objects pickled through their __getstate__) and a scipy csc J_regressor;
the converter then runs in a process where chumpy cannot be imported. Run by CTest as models.convert_mano;
`--make-fake DIR` only writes DIR/MANO_RIGHT.pkl and DIR/MANO_LEFT.pkl (used by test_convert_mano_cpp.cpp).
"""
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import unittest

import numpy as np

ROOT = os.environ.get("HANDSPLAT_SOURCE_DIR", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
TOOL = os.path.join(ROOT, "tools", "convert_mano.py")
PY = "/usr/bin/python3"

# The fake chumpy mirrors what matters for unpickling: class paths chumpy.ch.Ch and
# chumpy.reordering.Select, state = __dict__ minus the weak references (as chumpy's __getstate__).
FAKE_CHUMPY = {
    "chumpy/__init__.py": "from .ch import Ch\n",
    "chumpy/ch.py": textwrap.dedent("""
        import copy
        class Ch(object):
            dterms = ['x']
            def __init__(self, x):
                self.x = x
                self._dirty_vars = set(['x'])
                self._itr = None
                self._depends_on_deps = {}
                self._make_dense = False
                self._parents = object()   # unpicklable in chumpy; removed by __getstate__
                self._cache = {'r': None}
            def __getstate__(self):
                d = copy.copy(self.__dict__)
                del d['_parents']
                del d['_cache']
                return d
            def __setstate__(self, d):
                d['_parents'] = object()
                d['_cache'] = {'r': None}
                self.__dict__ = d
    """),
    "chumpy/reordering.py": textwrap.dedent("""
        from .ch import Ch
        class Select(Ch):
            dterms = ['a']
            def __init__(self, a):
                Ch.__init__(self, None)
                del self.x
                self.a = a
    """),
}

MAKE_PICKLE = textwrap.dedent("""
    import pickle, sys
    import numpy as np
    import scipy.sparse as sp
    from chumpy import Ch
    from chumpy.reordering import Select
    rng = np.random.default_rng(int(sys.argv[2]))
    V, F = 778, 1538
    jreg = rng.random((16, V)) * (rng.random((16, V)) < 0.02)
    jreg /= np.maximum(jreg.sum(1, keepdims=True), 1e-9)
    w = rng.random((V, 16))
    w /= w.sum(1, keepdims=True)
    kintree = np.array([[4294967295, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14], list(range(16))], dtype=np.int64)
    d = {
        'v_template': Ch(rng.normal(size=(V, 3)) * 0.05 + np.array([0.09 * float(sys.argv[3]), 0, 0])),
        'f': rng.integers(0, V, size=(F, 3)).astype(np.uint32),
        'J_regressor': sp.csc_matrix(jreg),
        'weights': Ch(w),
        'shapedirs': Select(Ch(rng.normal(size=(V, 3, 10)) * 0.01)),
        'posedirs': rng.normal(size=(V, 3, 135)) * 0.001,
        'hands_mean': rng.normal(size=45) * 0.2,
        'hands_components': rng.normal(size=(45, 45)),
        'hands_coeffs': rng.normal(size=(1554, 45)),
        'kintree_table': kintree,
        'J': rng.normal(size=(16, 3)),
        'bs_style': 'lbs',
        'bs_type': 'lrotmin',
    }
    with open(sys.argv[1], 'wb') as f:
        pickle.dump(d, f, protocol=2)
""")


def make_fake(folder):
    """Writes MANO_RIGHT.pkl and MANO_LEFT.pkl into folder; returns the arrays for comparison."""
    pkg = os.path.join(folder, "fakepkg")
    for rel, text in FAKE_CHUMPY.items():
        os.makedirs(os.path.dirname(os.path.join(pkg, rel)), exist_ok=True)
        with open(os.path.join(pkg, rel), "w") as f:
            f.write(text)
    script = os.path.join(pkg, "make.py")
    with open(script, "w") as f:
        f.write(MAKE_PICKLE)
    env = dict(os.environ, PYTHONPATH=pkg)
    for name, seed, side in (("MANO_RIGHT.pkl", 1, 1.0), ("MANO_LEFT.pkl", 2, -1.0)):
        subprocess.run([PY, script, os.path.join(folder, name), str(seed), str(side)], env=env, check=True)
    return pkg


def load_reference(folder, name):
    """The fake pickle read back with the fake chumpy importable (the ground truth)."""
    code = textwrap.dedent(f"""
        import pickle, numpy as np
        d = pickle.load(open({os.path.join(folder, name)!r}, 'rb'))
        np.savez({os.path.join(folder, name + '.npz')!r}, v=d['v_template'].x, f=d['f'], j=d['J_regressor'].toarray(),
                 w=d['weights'].x, s=d['shapedirs'].a.x, p=d['posedirs'], m=d['hands_mean'])
    """)
    subprocess.run([PY, "-c", code], env=dict(os.environ, PYTHONPATH=os.path.join(folder, "fakepkg")), check=True)
    return np.load(os.path.join(folder, name + ".npz"))


def run_tool(*args):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([PY, TOOL, *args], env=env, capture_output=True, text=True)


class ConvertMano(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.dir = cls.tmp.name
        make_fake(cls.dir)
        cls.ref = {n: load_reference(cls.dir, n) for n in ("MANO_RIGHT.pkl", "MANO_LEFT.pkl")}

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def convert(self, name, out, *extra):
        r = run_tool(os.path.join(self.dir, name), os.path.join(self.dir, out), *extra)
        self.assertEqual(r.returncode, 0, r.stderr)
        folder = os.path.join(self.dir, out)
        with open(os.path.join(folder, "model.json")) as f:
            header = json.load(f)
        arrays = {k: np.load(os.path.join(folder, v)) for k, v in header["files"].items()}
        return header, arrays

    def test_chumpy_is_not_importable_where_the_tool_runs(self):
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        r = subprocess.run([PY, "-c", "import chumpy"], env=env, capture_output=True)
        self.assertNotEqual(r.returncode, 0, "the test is only meaningful without chumpy installed")

    def test_right_hand_arrays_and_header(self):
        header, a = self.convert("MANO_RIGHT.pkl", "right")
        ref = self.ref["MANO_RIGHT.pkl"]
        self.assertEqual(header["format"], "handsplat-hand-model")
        self.assertEqual(header["side"], "right")
        self.assertEqual(header["name"], "mano_right")
        self.assertEqual(header["num_vertices"], 778)
        self.assertEqual(header["num_faces"], 1538)
        self.assertEqual(header["parents"], [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14])
        self.assertEqual(header["fingertip_ids"], [744, 320, 443, 554, 671])
        self.assertFalse(header["flat_hand_mean"])
        self.assertEqual(a["faces"].dtype, np.dtype("<i4"))
        np.testing.assert_array_equal(a["faces"], ref["f"].astype(np.int64))
        for key, rkey in (("v_template", "v"), ("j_regressor", "j"), ("weights", "w"), ("shapedirs", "s"),
                          ("posedirs", "p"), ("hands_mean", "m")):
            self.assertEqual(a[key].dtype, np.dtype("<f4"), key)
            self.assertEqual(a[key].shape, ref[rkey].shape, key)
            np.testing.assert_allclose(a[key], ref[rkey], rtol=1e-6, atol=1e-7, err_msg=key)

    def test_left_kept_as_distributed_unless_fixed(self):
        _, plain = self.convert("MANO_LEFT.pkl", "left")
        header, fixed = self.convert("MANO_LEFT.pkl", "left_fixed", "--fix-left-shapedirs", "--float64")
        ref = self.ref["MANO_LEFT.pkl"]["s"]
        self.assertEqual(header["side"], "left")
        self.assertTrue(header["left_shapedirs_fixed"])
        np.testing.assert_allclose(plain["shapedirs"], ref, rtol=1e-6, atol=1e-7)
        self.assertEqual(fixed["shapedirs"].dtype, np.dtype("<f8"))
        np.testing.assert_array_equal(fixed["shapedirs"][:, 0, :], -ref[:, 0, :])
        np.testing.assert_array_equal(fixed["shapedirs"][:, 1:, :], ref[:, 1:, :])

    def test_fingertip_override_and_side_override(self):
        header, _ = self.convert("MANO_RIGHT.pkl", "tips", "--fingertips", "1", "2", "3", "4", "5", "--side", "left",
                                 "--name", "custom")
        self.assertEqual(header["fingertip_ids"], [1, 2, 3, 4, 5])
        self.assertEqual(header["side"], "left")
        self.assertEqual(header["name"], "custom")

    def test_errors_name_the_field(self):
        bad = os.path.join(self.dir, "not_a_pickle.pkl")
        with open(bad, "wb") as f:
            f.write(b"hello")
        r = run_tool(bad, os.path.join(self.dir, "x"))
        self.assertEqual(r.returncode, 1)
        self.assertIn("not_a_pickle.pkl", r.stderr)
        # A pickle whose posedirs has the wrong shape and which lacks hands_mean.
        code = textwrap.dedent(f"""
            import pickle, numpy as np
            d = pickle.load(open({os.path.join(self.dir, 'MANO_RIGHT.pkl')!r}, 'rb'))
            d['posedirs'] = d['posedirs'][:, :, :100]
            pickle.dump(d, open({os.path.join(self.dir, 'bad_pose.pkl')!r}, 'wb'), protocol=2)
            del d['hands_mean']
            d['posedirs'] = np.zeros((778, 3, 135))
            pickle.dump(d, open({os.path.join(self.dir, 'no_mean.pkl')!r}, 'wb'), protocol=2)
        """)
        subprocess.run([PY, "-c", code], env=dict(os.environ, PYTHONPATH=os.path.join(self.dir, "fakepkg")), check=True)
        r = run_tool(os.path.join(self.dir, "bad_pose.pkl"), os.path.join(self.dir, "y"))
        self.assertEqual(r.returncode, 1)
        self.assertIn("field 'posedirs' has shape (778, 3, 100), expected (778, 3, 135)", r.stderr)
        r = run_tool(os.path.join(self.dir, "no_mean.pkl"), os.path.join(self.dir, "z"))
        self.assertEqual(r.returncode, 1)
        self.assertIn("field 'hands_mean' is missing", r.stderr)
        self.assertFalse(os.path.exists(os.path.join(self.dir, "z", "model.json")))


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--make-fake":
        os.makedirs(sys.argv[2], exist_ok=True)
        make_fake(sys.argv[2])
        sys.exit(0)
    unittest.main()
