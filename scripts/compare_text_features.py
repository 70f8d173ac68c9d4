#!/usr/bin/env python3
"""Compares the word vectors of two `llanim embed-text` caches of the same corpus (e.g. one made
with runtime.precision 32 and one with bf16-mixed; docs/performance.md "bfloat16"): the cosine
between the two vectors of every word of every track, and their relative difference, over all
tracks both caches hold.

    /usr/bin/python3 scripts/compare_text_features.py CACHE_A CACHE_B

Prints the number of words, the mean, 1st percentile and minimum cosine, and the mean and maximum
relative L2 difference |a - b| / |a|. Needs numpy (Debian's python3-numpy).
"""
import argparse
import json
import pathlib

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("a", type=pathlib.Path)
    ap.add_argument("b", type=pathlib.Path)
    args = ap.parse_args()
    ia = json.loads((args.a / "text_index.json").read_text())
    ib = json.loads((args.b / "text_index.json").read_text())
    if ia.get("key") != ib.get("key"):
        raise SystemExit("the caches were made with different models or settings (key differs)")
    cos, rel = [], []
    def stems(index):  # text index version 2: a list of {split, prefix, role, ...} (docs/formats.md)
        return {f"{e['split']}/{e['prefix']}_{e['role']}" for e in index["tracks"]}

    tracks = sorted(stems(ia) & stems(ib))
    for t in tracks:
        a = np.load(args.a / f"{t}.text.npy").astype(np.float64)
        b = np.load(args.b / f"{t}.text.npy").astype(np.float64)
        if a.shape != b.shape:
            raise SystemExit(f"{t}: shapes differ {a.shape} {b.shape}")
        if a.size == 0:
            continue
        na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
        ok = (na > 0) & (nb > 0)
        cos.append((a * b).sum(1)[ok] / (na[ok] * nb[ok]))
        rel.append(np.linalg.norm(a - b, axis=1)[ok] / na[ok])
    cos, rel = np.concatenate(cos), np.concatenate(rel)
    print(f"{len(tracks)} tracks, {cos.size} words: {ia['settings'].get('precision', '?')} against "
          f"{ib['settings'].get('precision', '?')}: cosine mean {cos.mean():.6f}, 1st percentile "
          f"{np.percentile(cos, 1):.6f}, min {cos.min():.6f}; relative L2 difference mean {rel.mean():.2e}, "
          f"max {rel.max():.2e}")


if __name__ == "__main__":
    main()
