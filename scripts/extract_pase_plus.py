#!/usr/bin/env python3
"""Extract PASE+ features for a GENEA 2023 corpus, for `llanim embed-audio --encoder pase-npy:DIR`.

Runs the official PASE+ (https://github.com/santi-pdp/pase) in your own Python environment; llanim
never runs Python itself and CI does not run this script. It reproduces the windowing of the UEA
GENEA 2023 reference code (SPEC section 1): every track is mixed to mono and resampled to 16 kHz;
motion frame t (30 fps) is the 534-sample window starting at sample floor(t * 16000 / 30) (hops of
533, 533, 534: one extra sample every third frame; zeros past the end); each window goes through
PASE+, which returns 3 vectors of 256 (10 ms hop), flattened to 768 values per frame in the
reference's order ((256, 3) in C order: value 3 * channel + k).

Frames per track: the BVH's "Frames:" count when the track has motion, else
round(samples * 30 / sample_rate) of the WAV -- the same rule as llanim, so the files match the
motion exactly (llanim accepts up to audio.frame_tolerance = 2 frames of difference).

Output: OUT/<split>/<prefix>_<role>.npy, float32 (N, 768). Existing files are kept (the script
resumes) unless --force; each file is written under a temporary name and renamed.

Recipe:
  git clone https://github.com/santi-pdp/pase && cd pase && pip install -r requirements.txt && python setup.py install
  # download the pre-trained PASE+ model FE_e199.ckpt (link in the pase README) and use cfg/frontend/PASE+.cfg
  python scripts/extract_pase_plus.py --data GENEA_ROOT --out pase_features \
      --cfg pase/cfg/frontend/PASE+.cfg --ckpt FE_e199.ckpt [--device cuda]
  llanim embed-audio --data GENEA_ROOT --out CACHE --encoder pase-npy:pase_features
"""
import argparse
import math
import os
import sys

ROLES = ("main-agent", "interloctr")
SPLITS = ("trn", "val", "tst")
RATE = 16000
FPS = 30
WINDOW = RATE // FPS + 1  # 534


def frame_start(t):
    return (t * RATE) // FPS  # floor(t * 16000 / 30), exact in integers


def bvh_frames(path):
    """The "Frames:" count of a BVH file, read up to that line only."""
    motion = False
    with open(path, "r", encoding="utf-8", errors="replace") as f:
        for line in f:
            s = line.strip()
            if not motion:
                motion = s == "MOTION"
                continue
            if not s:
                continue
            if s.startswith("Frames:"):
                return int(s[len("Frames:"):].strip())
            break
    raise SystemExit(f"{path}: no 'Frames:' line after MOTION")


def load_mono_16k(path):
    import numpy as np
    import soundfile as sf
    from scipy.signal import resample_poly

    x, rate = sf.read(path, dtype="float32", always_2d=True)
    if x.shape[0] == 0:
        raise SystemExit(f"{path}: no audio samples")
    x = x.mean(axis=1)
    n_frames_audio = int(round(x.shape[0] * FPS / rate))
    if rate != RATE:
        g = math.gcd(rate, RATE)
        x = resample_poly(x, RATE // g, rate // g).astype(np.float32)
    return x, n_frames_audio


def windows(x, n):
    """(n, WINDOW) float32: frame t = x[floor(t*16000/30) : +534], zero-padded past the end."""
    import numpy as np

    out = np.zeros((n, WINDOW), dtype=np.float32)
    for t in range(n):
        s = frame_start(t)
        seg = x[s:s + WINDOW]
        out[t, :seg.shape[0]] = seg
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="GENEA 2023 layout root (trn/ val/ tst/)")
    ap.add_argument("--out", required=True, help="output directory of .npy files")
    ap.add_argument("--cfg", required=True, help="PASE+ config, e.g. pase/cfg/frontend/PASE+.cfg")
    ap.add_argument("--ckpt", required=True, help="pre-trained PASE+ weights, e.g. FE_e199.ckpt")
    ap.add_argument("--device", default="cpu", help="torch device (cpu, cuda)")
    ap.add_argument("--batch", type=int, default=256, help="windows per PASE+ call")
    ap.add_argument("--splits", nargs="*", default=list(SPLITS))
    ap.add_argument("--force", action="store_true", help="recompute existing files")
    args = ap.parse_args()

    import numpy as np
    import torch
    from pase.models.frontend import wf_builder

    pase = wf_builder(args.cfg).eval()
    pase.load_pretrained(args.ckpt, load_last=True, verbose=True)
    pase.to(args.device)

    jobs = []
    for split in args.splits:
        for role in ROLES:
            wav_dir = os.path.join(args.data, split, role, "wav")
            if not os.path.isdir(wav_dir):
                continue
            for name in sorted(os.listdir(wav_dir)):
                if name.endswith(".wav") and not name.startswith("."):
                    jobs.append((split, role, os.path.join(wav_dir, name)))
    if not jobs:
        raise SystemExit(f"{args.data}: no WAV files under <split>/<role>/wav/")

    for i, (split, role, wav) in enumerate(jobs, 1):
        stem = os.path.splitext(os.path.basename(wav))[0]
        out = os.path.join(args.out, split, stem + ".npy")
        if os.path.exists(out) and not args.force:
            print(f"[{i}/{len(jobs)}] {out}: exists, kept", flush=True)
            continue
        x, n = load_mono_16k(wav)
        bvh = os.path.join(args.data, split, role, "bvh", stem + ".bvh")
        if os.path.exists(bvh):
            n = bvh_frames(bvh)
        w = windows(x, n)
        feats = np.zeros((n, 768), dtype=np.float32)
        with torch.no_grad():
            for a in range(0, n, args.batch):
                chunk = torch.from_numpy(w[a:a + args.batch]).to(args.device).unsqueeze(1)  # (B, 1, 534)
                y = pase(chunk)  # (B, 256, 3)
                if y.dim() != 3 or y.shape[1] * y.shape[2] != 768:
                    raise SystemExit(f"{args.ckpt}: PASE+ returned {tuple(y.shape)} for 534-sample windows, "
                                     "expected (B, 256, 3)")
                feats[a:a + chunk.shape[0]] = y.reshape(y.shape[0], -1).cpu().numpy()
        os.makedirs(os.path.dirname(out), exist_ok=True)
        tmp = out + f".tmp-{os.getpid()}.npy"
        np.save(tmp, feats)
        os.replace(tmp, out)
        print(f"[{i}/{len(jobs)}] {out}: {n} frames", flush=True)


if __name__ == "__main__":
    sys.exit(main())
