#!/usr/bin/env python3
"""Writes handsplat's LPIPS-VGG weights folder (docs/lpips.md) from torchvision's VGG16 state dict
(vgg16-397923af.pth) and LPIPS v0.1's lin weights (lpips/weights/v0.1/vgg.pth), or from .npz files
holding the same keys. Read by host/io/lpips_weights.cpp; tested by tests/io/test_lpips_weights.cpp.

  python3 tools/convert_lpips.py --vgg vgg16-397923af.pth --lin vgg.pth --out weights/lpips_vgg

torch is imported only for .pth inputs; everything else needs numpy alone.
"""
import argparse
import json
import os
import re
import sys
import tempfile

import numpy as np

FEATURE_KEY = re.compile(r"^(?:features\.)?(\d+)\.(weight|bias)$")
LIN_KEY = re.compile(r"^lin(\d+)\.model\.(\d+)\.weight$")


def load_state(path):
    """A flat {name: numpy array} from a .pth (torch state dict) or .npz file."""
    if path.endswith(".npz"):
        with np.load(path, allow_pickle=False) as z:
            return {k: np.asarray(z[k]) for k in z.files}
    try:
        import torch  # noqa: WPS433 (only needed for .pth)
    except ImportError:
        sys.exit(f"{path}: reading .pth needs PyTorch; convert it to .npz elsewhere (numpy.savez of the state dict)")
    state = torch.load(path, map_location="cpu")
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    return {k: v.detach().cpu().numpy() for k, v in state.items() if hasattr(v, "detach")}


def vgg_blocks(state, path, n_blocks):
    """Convolutions of torchvision's vgg16().features in order, grouped into blocks.

    In features, conv, ReLU pairs follow each other (indices 2 apart) and a max-pool sits between
    blocks (3 apart), so the index gaps give the blocks; the first n_blocks are LPIPS's five slices."""
    convs = {}
    for key, value in state.items():
        m = FEATURE_KEY.match(key)
        if m:
            convs.setdefault(int(m.group(1)), {})[m.group(2)] = np.asarray(value)
    if not convs:
        sys.exit(f"{path}: no 'features.<i>.weight' entries; is this torchvision's VGG16 state dict?")
    blocks, last = [], None
    for idx in sorted(convs):
        entry = convs[idx]
        for part in ("weight", "bias"):
            if part not in entry:
                sys.exit(f"{path}: features.{idx}.{part} missing")
        if last is None or idx - last == 3:
            blocks.append([])
        elif idx - last != 2:
            sys.exit(f"{path}: features.{idx} follows features.{last}; expected VGG layout (gaps of 2 or 3)")
        blocks[-1].append(entry)
        last = idx
    if len(blocks) < n_blocks:
        sys.exit(f"{path}: {len(blocks)} convolution blocks, expected at least {n_blocks}")
    return blocks[:n_blocks]


def lin_weights(state, path):
    lins = {}
    for key, value in state.items():
        m = LIN_KEY.match(key)
        if m:
            lins[int(m.group(1))] = np.asarray(value)
    if not lins or sorted(lins) != list(range(len(lins))):
        sys.exit(f"{path}: expected lin0.model.<k>.weight ... lin<n>.model.<k>.weight (LPIPS v0.1 vgg.pth), "
                 f"found {sorted(state)[:8]}")
    return [lins[i] for i in range(len(lins))]


def save_npy_atomic(path, array):
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix=".tmp")
    with os.fdopen(fd, "wb") as f:
        np.save(f, array)
    os.replace(tmp, path)


def write_folder(out, blocks, lins, source):
    """blocks: [[{'weight': (cout, cin, 3, 3), 'bias': (cout,)}, ...], ...]; lins: [(1, C, 1, 1) or (C,)]."""
    if len(lins) != len(blocks):
        sys.exit(f"{len(lins)} lin layers for {len(blocks)} VGG blocks")
    os.makedirs(out, exist_ok=True)
    cin, widths = 3, []
    for b, block in enumerate(blocks):
        widths.append([])
        for j, conv in enumerate(block):
            w = conv["weight"].astype(np.float32)
            bias = conv["bias"].astype(np.float32)
            if w.ndim != 4 or w.shape[1:] != (cin, 3, 3):
                sys.exit(f"conv{b + 1}_{j + 1}: weight shape {w.shape}, expected (cout, {cin}, 3, 3)")
            if bias.shape != (w.shape[0],):
                sys.exit(f"conv{b + 1}_{j + 1}: bias shape {bias.shape}, expected ({w.shape[0]},)")
            if not (np.isfinite(w).all() and np.isfinite(bias).all()):
                sys.exit(f"conv{b + 1}_{j + 1}: non-finite values")
            save_npy_atomic(os.path.join(out, f"conv{b + 1}_{j + 1}.weight.npy"), np.ascontiguousarray(w))
            save_npy_atomic(os.path.join(out, f"conv{b + 1}_{j + 1}.bias.npy"), bias)
            cin = w.shape[0]
            widths[-1].append(int(cin))
        lin = lins[b].astype(np.float32).reshape(-1)
        if lin.shape != (cin,):
            sys.exit(f"lin{b}: {lins[b].shape}, expected (1, {cin}, 1, 1) or ({cin},)")
        if not np.isfinite(lin).all() or (lin < 0).any():
            sys.exit(f"lin{b}: weights must be finite and non-negative")
        save_npy_atomic(os.path.join(out, f"lin{b}.npy"), lin)
    header = {"format": "handsplat-lpips", "version": 1, "net": "vgg", "lpips": "0.1", "blocks": widths,
              "source": source}
    fd, tmp = tempfile.mkstemp(dir=out, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(header, f, indent=2)
        f.write("\n")
    os.replace(tmp, os.path.join(out, "lpips.json"))  # last: a folder with lpips.json is complete


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vgg", required=True, help="torchvision VGG16 state dict (.pth) or .npz with the same keys")
    ap.add_argument("--lin", required=True, help="LPIPS v0.1 vgg.pth (lin0..lin4) or .npz with the same keys")
    ap.add_argument("--out", required=True, help="output folder (gets lpips.json and .npy files)")
    args = ap.parse_args(argv)
    lins = lin_weights(load_state(args.lin), args.lin)
    blocks = vgg_blocks(load_state(args.vgg), args.vgg, len(lins))
    write_folder(args.out, blocks, lins, {"vgg": os.path.basename(args.vgg), "lin": os.path.basename(args.lin)})
    print(f"wrote {args.out}: {sum(len(b) for b in blocks)} convolutions in {len(blocks)} blocks, {len(lins)} lin layers")


if __name__ == "__main__":
    main()
