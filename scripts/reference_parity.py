#!/usr/bin/python3
"""Numerical parity fixtures from the UEA GENEA 2023 release (JonathanPWindle/UEA-DH-GENEA23).

Run by hand (Debian's python3, with python3-torch python3-numpy python3-scipy python3-sklearn
python3-yaml python3-matplotlib installed; no pip packages):

    git --git-dir=/work/.mirror/JonathanPWindle+UEA-DH-GENEA23/repo archive HEAD | tar -x -C CHECKOUT
    /usr/bin/python3 scripts/reference_parity.py --uea CHECKOUT --out tests/fixtures/uea_parity \
        [--assets ../shared/assets] [--commit SHA]

The script never copies the authors' code into this repository. It copies their checkout into a
temporary directory, applies the patches below to that copy only, imports / executes their
modules from there (chdir into the copy, because their code opens 'utils/ds_files/...' by
relative path), and writes numbers only (.npy + JSON) to --out, with a README.md saying what every
file is. Takes a few seconds on one core.

Patches and stand-ins (every one of them; also listed in the fixture's README.md and
manifest.json):
  S1 pytorch3d (not packaged in Debian): a stand-in module `pytorch3d.transforms` with
     rotation_6d_to_matrix, matrix_to_rotation_6d, euler_angles_to_matrix,
     matrix_to_euler_angles, written here with pytorch3d's exact conventions:
       * rotation_6d_to_matrix(d6): b1 = normalize(d6[..., :3]), b2 = normalize(a2 - (b1.a2) b1),
         b3 = b1 x b2, returned as ROWS: torch.stack((b1, b2, b3), dim=-2); normalize is
         torch.nn.functional.normalize (x / max(|x|, 1e-12)).
       * matrix_to_rotation_6d(M) = M[..., :2, :] flattened: the first two ROWS.
       * euler_angles_to_matrix(e, "ABC") = R_A(e0) @ R_B(e1) @ R_C(e2), with the
         column-vector axis matrices R_X(t) = [[1,0,0],[0,c,-s],[0,s,c]], R_Y(t) =
         [[c,0,s],[0,1,0],[-s,0,c]], R_Z(t) = [[c,-s,0],[s,c,0],[0,0,1]].
       * matrix_to_euler_angles: pytorch3d's inverse of the above (central angle by asin for
         Tait-Bryan orders, acos for proper Euler orders; the outer two by atan2). Checked here:
         euler_angles_to_matrix(matrix_to_euler_angles(R, c), c) == R for all 12 orders.
  S2 fasttext (only for pre-processing/generate_fasttext.py): a stand-in whose
     get_word_vector(token) returns a 300-d vector [k, len(token), 0, ...] where k is the 1-based
     call count, so the frame table tells which word (and which call) fills each frame.
  S3 pandas, librosa (imported at the top of pre-processing/genea_parser.py, only to import
     its load_bvh_data): empty modules; the functions that need them are not called.
  S4 chdir into the scratch copy (relative paths 'utils/ds_files/...'); sys.path gets the copy's
     root and its pre-processing/ folder; MPLBACKEND=Agg.
  P1 float64 precision of the model (models/CrossAttentiveTransformerXL.py): the 4 occurrences of
     `attn_score.float().masked_fill(` become `attn_score.masked_fill(` in a second copy of the
     file (CrossAttentiveTransformerXL_f64.py). Their code casts the scores to float32 before
     masking whenever the mask has any True entry; in float32 (how they train) this is a no-op,
     in float64 it rounds the scores to float32. The unpatched file is also run on the same
     weights and the difference is recorded (model/*/windows.json: unpatched_max_abs_diff).
  P2 float64 precision of the relative positions: after model.double(), pos_emb.inv_freq is
     recomputed in float64 with their formula 1 / 10000 ** (arange(0, d_model, 2) / d_model)
     (theirs is computed in float32 at construction and only cast). Exported as
     weights/pos_emb.inv_freq.npy. The unpatched run above keeps the float32-rounded values.
  P3 float64 offsets in the loss: train.py's PoseUtils holds torch.Tensor(offsets['01'])
     (float32); the main loss fixture replaces putils.offsets by the same table in float64. The
     float32 variant's terms are recorded too (loss/terms.json: "train_py_float32_offsets").
Nothing else in their code is changed. train.py itself is not run (it trains); its per-step
logic (memory zeroing on a clip change, lines 136-144; the calls into PoseUtils and the loss,
lines 152-159) is re-expressed here call for call and cited in the README.
"""

import argparse
import contextlib
import csv
import hashlib
import importlib.util
import io
import json
import math
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import types
import warnings

os.environ.setdefault("MPLBACKEND", "Agg")
warnings.filterwarnings("ignore")

try:
    import numpy as np  # noqa: E402
    import torch  # noqa: E402
except ImportError:
    # another python3 first on PATH (pyenv, venv): use Debian's, which has python3-torch
    if os.path.exists("/usr/bin/python3") and os.path.realpath(sys.executable) != os.path.realpath("/usr/bin/python3"):
        os.execv("/usr/bin/python3", ["/usr/bin/python3"] + sys.argv)
    raise

torch.set_num_threads(1)

# ----------------------------------------------------------------------------------------------
# S1: pytorch3d stand-in (source written into the scratch dir as a package)
# ----------------------------------------------------------------------------------------------
PYTORCH3D_STUB = r'''
"""Stand-in for pytorch3d.transforms with pytorch3d's conventions (see reference_parity.py S1)."""
import functools
import torch
import torch.nn.functional as F


def rotation_6d_to_matrix(d6):
    a1, a2 = d6[..., :3], d6[..., 3:]
    b1 = F.normalize(a1, dim=-1)
    b2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = F.normalize(b2, dim=-1)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack((b1, b2, b3), dim=-2)


def matrix_to_rotation_6d(matrix):
    batch_dim = matrix.size()[:-2]
    return matrix[..., :2, :].clone().reshape(batch_dim + (6,))


def _axis_angle_rotation(axis, angle):
    cos = torch.cos(angle)
    sin = torch.sin(angle)
    one = torch.ones_like(angle)
    zero = torch.zeros_like(angle)
    if axis == "X":
        flat = (one, zero, zero, zero, cos, -sin, zero, sin, cos)
    elif axis == "Y":
        flat = (cos, zero, sin, zero, one, zero, -sin, zero, cos)
    elif axis == "Z":
        flat = (cos, -sin, zero, sin, cos, zero, zero, zero, one)
    else:
        raise ValueError("letter must be X, Y or Z")
    return torch.stack(flat, -1).reshape(angle.shape + (3, 3))


def euler_angles_to_matrix(euler_angles, convention):
    if euler_angles.dim() == 0 or euler_angles.shape[-1] != 3:
        raise ValueError("Invalid input euler angles.")
    if len(convention) != 3 or convention[1] in (convention[0], convention[2]):
        raise ValueError(f"Invalid convention {convention}.")
    matrices = [_axis_angle_rotation(c, e) for c, e in zip(convention, torch.unbind(euler_angles, -1))]
    return functools.reduce(torch.matmul, matrices)


def _index_from_letter(letter):
    return {"X": 0, "Y": 1, "Z": 2}[letter]


def _angle_from_tan(axis, other_axis, data, horizontal, tait_bryan):
    i1, i2 = {"X": (2, 1), "Y": (0, 2), "Z": (1, 0)}[axis]
    if horizontal:
        i2, i1 = i1, i2
    even = (axis + other_axis) in ["XY", "YZ", "ZX"]
    if horizontal == even:
        return torch.atan2(data[..., i1], data[..., i2])
    if tait_bryan:
        return torch.atan2(-data[..., i2], data[..., i1])
    return torch.atan2(data[..., i2], -data[..., i1])


def matrix_to_euler_angles(matrix, convention):
    if len(convention) != 3 or convention[1] in (convention[0], convention[2]):
        raise ValueError(f"Invalid convention {convention}.")
    i0 = _index_from_letter(convention[0])
    i2 = _index_from_letter(convention[2])
    tait_bryan = i0 != i2
    if tait_bryan:
        central_angle = torch.asin(matrix[..., i0, i2] * (-1.0 if i0 - i2 in [-1, 2] else 1.0))
    else:
        central_angle = torch.acos(matrix[..., i0, i0])
    o = (
        _angle_from_tan(convention[0], convention[1], matrix[..., i2], False, tait_bryan),
        central_angle,
        _angle_from_tan(convention[2], convention[1], matrix[..., i0, :], True, tait_bryan),
    )
    return torch.stack(o, -1)
'''

# S2: fasttext stand-in
FASTTEXT_STUB = r'''
"""Stand-in for fasttext (reference_parity.py S2): vector [k, len(token), 0...], k = call count."""
import numpy as np

CALLS = []


class _Model:
    def get_word_vector(self, token):
        CALLS.append(token)
        v = np.zeros(300, dtype=np.float32)
        v[0] = len(CALLS)
        v[1] = len(token)
        return v


def load_model(path):
    return _Model()
'''

MODEL_FILE = "models/CrossAttentiveTransformerXL.py"
P1_OLD = "attn_score.float().masked_fill("
P1_NEW = "attn_score.masked_fill("


def log(*a):
    print("[reference_parity]", *a, flush=True)


@contextlib.contextmanager
def quiet():
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        yield buf


def load_module(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


class Writer:
    """Writes .npy / .json under the output dir and keeps a manifest of shapes and dtypes."""

    def __init__(self, root):
        self.root = root
        self.files = {}

    def npy(self, rel, arr, meaning=""):
        arr = np.asarray(arr)
        if arr.dtype.kind == "f":
            arr = arr.astype(np.float64)
        elif arr.dtype.kind in "iu" and arr.dtype != np.uint8:
            arr = arr.astype(np.int64)
        path = os.path.join(self.root, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        np.save(path, np.ascontiguousarray(arr))
        self.files[rel] = {"shape": list(arr.shape), "dtype": str(arr.dtype), "meaning": meaning}

    def json(self, rel, obj, meaning=""):
        path = os.path.join(self.root, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            json.dump(obj, f, indent=1, sort_keys=False)
            f.write("\n")
        self.files[rel] = {"shape": None, "dtype": "json", "meaning": meaning}


def to_np(t):
    return t.detach().cpu().numpy()


# ----------------------------------------------------------------------------------------------
# Skeleton helpers (own code; used for cross-checks only)
# ----------------------------------------------------------------------------------------------
def parse_bvh_header(path):
    """Returns nodes in file (DFS) order: dicts name, parent, offset, channels, end."""
    nodes, stack = [], []
    with open(path) as f:
        lines = f.read().split("\n")
    k = 0
    frames = None
    for k, line in enumerate(lines):
        t = line.split()
        if not t:
            continue
        if t[0] in ("ROOT", "JOINT"):
            nodes.append(dict(name=t[1], parent=stack[-1] if stack else -1, offset=None, channels=[], end=False))
            stack.append(len(nodes) - 1)
        elif t[0] == "End":
            nodes.append(dict(name=nodes[stack[-1]]["name"] + " End Site", parent=stack[-1], offset=None,
                              channels=[], end=True))
            stack.append(len(nodes) - 1)
        elif t[0] == "OFFSET":
            nodes[stack[-1]]["offset"] = [float(x) for x in t[1:4]]
        elif t[0] == "CHANNELS":
            nodes[stack[-1]]["channels"] = t[2:]
        elif t[0] == "}":
            stack.pop()
        elif t[0] == "MOTION":
            break
    for j, line in enumerate(lines[k:]):
        if line.strip().lower().startswith("frame time"):
            frames = np.array([[float(x) for x in l.split()] for l in lines[k + j + 1:] if l.strip()])
            break
    return nodes, frames


def axis_col(axis, t):
    c, s = np.cos(t), np.sin(t)
    o, z = np.ones_like(t), np.zeros_like(t)
    if axis == "X":
        m = [o, z, z, z, c, -s, z, s, c]
    elif axis == "Y":
        m = [c, z, s, z, o, z, -s, z, c]
    else:
        m = [c, -s, z, s, c, z, z, z, o]
    return np.stack(m, -1).reshape(t.shape + (3, 3))


def llanim_pose_from_frames(nodes, frames):
    """llanim's documented layout (README 'Data layout', core/motion/pose.h): root xyz from the
    root's position channels, then per joint with rotation channels in file order the first two
    COLUMNS of R = R_c0 R_c1 R_c2 (channel order, column vectors, degrees)."""
    out = []
    col = 0
    root_xyz = None
    per_joint = []
    for n in nodes:
        if n["end"]:
            continue
        ch = n["channels"]
        vals = frames[:, col:col + len(ch)]
        col += len(ch)
        pos = {c[0]: vals[:, i] for i, c in enumerate(ch) if "position" in c.lower()}
        rots = [(c[0], np.radians(vals[:, i])) for i, c in enumerate(ch) if "rotation" in c.lower()]
        if root_xyz is None:
            root_xyz = np.stack([pos["X"], pos["Y"], pos["Z"]], -1)
        R = np.broadcast_to(np.eye(3), (frames.shape[0], 3, 3))
        for a, t in rots:
            R = R @ axis_col(a, t)
        per_joint.append(np.concatenate([R[:, :, 0], R[:, :, 1]], -1))
    out = np.concatenate([root_xyz] + per_joint, -1)
    return out


# ----------------------------------------------------------------------------------------------
def setup_scratch(uea, tmp):
    src = os.path.join(tmp, "uea")
    shutil.copytree(uea, src, ignore=shutil.ignore_patterns(".git"))
    stubs = os.path.join(tmp, "stubs")
    os.makedirs(os.path.join(stubs, "pytorch3d"))
    with open(os.path.join(stubs, "pytorch3d", "__init__.py"), "w") as f:
        f.write("")
    with open(os.path.join(stubs, "pytorch3d", "transforms.py"), "w") as f:
        f.write(PYTORCH3D_STUB)
    with open(os.path.join(stubs, "fasttext.py"), "w") as f:
        f.write(FASTTEXT_STUB)
    # S3
    for name in ("pandas", "librosa"):
        sys.modules[name] = types.ModuleType(name)
    # P1: float64-clean copy of the model file
    text = open(os.path.join(src, MODEL_FILE)).read()
    n = text.count(P1_OLD)
    assert n == 4, f"P1: expected 4 occurrences of {P1_OLD!r}, found {n}"
    with open(os.path.join(src, "models", "CrossAttentiveTransformerXL_f64.py"), "w") as f:
        f.write(text.replace(P1_OLD, P1_NEW))
    sys.path.insert(0, stubs)
    sys.path.insert(0, src)
    sys.path.insert(1, os.path.join(src, "pre-processing"))
    os.chdir(src)  # S4
    return src


def check_pytorch3d_stub():
    from pytorch3d.transforms import euler_angles_to_matrix, matrix_to_euler_angles
    g = torch.Generator().manual_seed(5)
    e = (torch.rand(64, 3, generator=g, dtype=torch.float64) - 0.5) * 2.0 * torch.tensor([3.0, 1.4, 3.0],
                                                                                       dtype=torch.float64)
    worst = 0.0
    orders = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ"]
    for c in orders:
        ee = e.clone()
        if c[0] == c[2]:
            ee[:, 1] = ee[:, 1].abs() + 0.1
        R = euler_angles_to_matrix(ee, c)
        R2 = euler_angles_to_matrix(matrix_to_euler_angles(R, c), c)
        worst = max(worst, (R - R2).abs().max().item())
    assert worst < 1e-12, worst
    return worst


# ----------------------------------------------------------------------------------------------
# 1. Model
# ----------------------------------------------------------------------------------------------
MODEL_BASE = dict(n_encoder_layer=2, n_decoder_layer=2, n_head=2, d_head=4, d_model=8, d_inner=16,
                  dropout=0.2, dropatt=0.0, seq_length=6, mem_len=12, pose_size=7, num_speaker=5,
                  speaker_emb_size=3, embed_size=4, batch=3, n_windows=5)
# audio + text + speaker_emb must be even: their unused PositionalEncoding(feature_size) fails on odd sizes
MODEL_CASES = {"concat": (5, 4, 101), "audio": (5, 0, 102), "text": (0, 5, 103)}
ZERO_BEFORE_WINDOW = {3: [1]}  # window index -> streams whose first-frame clip name changes


def randomise(model, seed):
    g = torch.Generator().manual_seed(seed)
    for name, p in model.named_parameters():
        with torch.no_grad():
            r = torch.randn(p.shape, generator=g, dtype=torch.float64)
            if "layer_norm.weight" in name:
                v = 1.0 + 0.2 * r
            elif name.endswith(".bias") or name in ("r_w_bias", "r_r_bias"):
                v = 0.3 * r
            elif name == "speaker_embedding.weight":
                v = r
            elif p.dim() == 2:
                v = r / math.sqrt(p.shape[1])
            else:
                v = 0.5 * r
            p.copy_(v)


def build_model(mod, cfg, a_size, t_size):
    kw = dict(cfg)
    for k in ("pose_size", "batch", "n_windows", "embed_size", "seq_length"):
        kw.pop(k)
    # exactly as train.py:90: tgt_len=SEQ_LENGTH+1, ext_len=0, pose_embedding_size=embed_size
    return mod.CrossAttentiveTransformerXL(pose_size=cfg["pose_size"], pose_embedding_size=cfg["embed_size"],
                                           tgt_len=cfg["seq_length"] + 1, ext_len=0,
                                           audio_embedding_size=a_size, text_embedding_size=t_size, **kw)


def mask_formula(qlen, mlen, mem_len):
    """Their dec_attn_mask (models/CrossAttentiveTransformerXL.py:755-764), True = masked."""
    klen = mlen + qlen
    ones = torch.ones(qlen, klen)
    mask_len = klen - mem_len
    mask_shift_len = qlen - mask_len if mask_len > 0 else qlen
    return (torch.triu(ones, 1 + mlen) + torch.tril(ones, -mask_shift_len)).bool()


def check_mask_rule():
    """Their mask == 'query at absolute position q sees key at absolute position k iff
    0 <= q - k <= mem_len - 1' (positions counted over [memory, segment])."""
    n = 0
    for mem_len in range(1, 17):
        for qlen in range(1, 9):
            for mlen in range(0, mem_len + 1):
                m = mask_formula(qlen, mlen, mem_len)
                q = torch.arange(qlen)[:, None] + mlen
                k = torch.arange(mlen + qlen)[None, :]
                rule = ~((q - k >= 0) & (q - k <= mem_len - 1))
                assert torch.equal(m, rule), (mem_len, qlen, mlen)
                n += 1
    return n


def run_windows(model, inputs, zero_before):
    """train.py's per-step memory handling (train.py:118, 136-146), in eval mode."""
    mems = tuple()
    outs, mems_in_all, mems_out_all = [], [], []
    for w, inp in enumerate(inputs):
        if w > 0:
            idx = zero_before.get(w, [])
            # train.py:139-143: m.permute(1,0,2)[mask_idx] = 0 for every entry of mems
            for layer, m in enumerate(mems):
                m = m.permute(1, 0, 2)
                m[idx] = torch.zeros_like(m[0])
                m = m.permute(1, 0, 2)
                mems[layer] = m
        mems_in_all.append([m.clone() for m in mems] if len(mems) else [])
        with torch.no_grad():
            out, mems = model(audio=inp["audio"], text=inp["text"], speaker_id=inp["speaker"],
                              inter_audio=inp["inter_audio"], inter_text=inp["inter_text"],
                              inter_speaker_id=inp["inter_speaker"], mems=mems)
        outs.append(out.clone())
        mems_out_all.append([m.clone() for m in mems])
    return outs, mems_in_all, mems_out_all


def fixture_model(W, mod64, modorig):
    cfg = MODEL_BASE
    B, S = cfg["batch"], cfg["seq_length"]
    summary = {}
    for case, (a_size, t_size, seed) in MODEL_CASES.items():
        torch.manual_seed(0)
        model = build_model(mod64, cfg, a_size, t_size).double().eval()
        randomise(model, seed)
        d = cfg["d_model"]
        model.pos_emb.inv_freq = 1.0 / (10000 ** (torch.arange(0.0, d, 2.0, dtype=torch.float64) / d))  # P2
        # capture the masks the layers receive
        captured = []
        for li, layer in enumerate(list(model.encoder_layers) + list(model.decoder_layers)):
            orig = layer.forward

            def wrapped(*a, _orig=orig, _li=li, **k):
                captured.append((_li, k["dec_attn_mask"].clone()))
                return _orig(*a, **k)
            layer.forward = wrapped
        g = torch.Generator().manual_seed(seed + 1000)
        inputs = []
        for w in range(cfg["n_windows"]):
            def rnd(n):
                return torch.randn(B, S, n, generator=g, dtype=torch.float64)

            def spk():
                base = torch.randint(0, cfg["num_speaker"], (B, 1, 1), generator=g)
                return base.expand(B, S, 1).clone()
            inputs.append(dict(audio=rnd(a_size), text=rnd(t_size), speaker=spk(),
                               inter_audio=rnd(a_size), inter_text=rnd(t_size), inter_speaker=spk()))
        outs, mems_in, mems_out = run_windows(model, inputs, ZERO_BEFORE_WINDOW)
        # masks: the run appended (layer, mask) for every layer call, n_layers per window
        n_layers = cfg["n_encoder_layer"] + cfg["n_decoder_layer"]
        assert len(captured) == n_layers * cfg["n_windows"]
        # unpatched model, same weights
        torch.manual_seed(0)
        m0 = build_model(modorig, cfg, a_size, t_size).double().eval()
        m0.load_state_dict(model.state_dict())
        m0.pos_emb.inv_freq = (1 / (10000 ** (torch.arange(0.0, d, 2.0) / d))).double()  # as constructed, cast
        outs0, _, mems0 = run_windows(m0, inputs, ZERO_BEFORE_WINDOW)
        unpatched = max((a - b).abs().max().item() for a, b in zip(outs, outs0))
        unpatched_mems = max((a - b).abs().max().item() for ma, mb in zip(mems_out, mems0) for a, b in zip(ma, mb))
        # only P1 (inv_freq in float64 in both)
        m1 = build_model(modorig, cfg, a_size, t_size).double().eval()
        m1.load_state_dict(model.state_dict())
        outs1, _, _ = run_windows(m1, inputs, ZERO_BEFORE_WINDOW)
        only_p1 = max((a - b).abs().max().item() for a, b in zip(outs, outs1))

        base = f"model/{case}/"
        # weights
        sd = model.state_dict()
        manifest = {}
        unused_prefixes = ("pose_emb.", "time_mlp.", "seq_pos_enc.")
        for k, v in sd.items():
            if k.endswith(".pe"):
                manifest[k] = {"shape": list(v.shape), "exported": False,
                               "note": "PositionalEncoding buffer (1000 x 1 x feature_size; seq_pos_enc and its alias "
                                       "time_mlp.sequence_pos_encoder), never used in forward: not exported"}
                continue
            W.npy(base + f"weights/{k}.npy", to_np(v), "state_dict entry " + k)
            manifest[k] = {"shape": list(v.shape), "exported": True,
                           "used_in_forward": not k.startswith(unused_prefixes),
                           "kind": "buffer" if k == "pos_emb.inv_freq" else "parameter"}
        W.json(base + "weights.json", manifest, "state_dict keys -> shapes; which are used in forward")
        conf = dict(cfg)
        conf.update(audio_embedding_size=a_size, text_embedding_size=t_size,
                    feature_size=a_size + t_size + cfg["speaker_emb_size"], tgt_len_passed=cfg["seq_length"] + 1,
                    ext_len=0, pre_lnorm=False, same_length=False, attn_type=0, clamp_len=-1, d_embed=cfg["d_model"],
                    dtype="float64", mode="eval (dropout inactive)", param_seed=seed, input_seed=seed + 1000,
                    class_="CrossAttentiveTransformerXL (models/CrossAttentiveTransformerXL.py:600)",
                    feature_embedding_input_order="[speaker_emb (speaker_emb_size), audio, text]",
                    mems_entries=["0: embedded main features h0 = feature_embedding([S,A,T]) (memory of encoder layer 0)",
                                  "1: output of encoder layer 0 (memory of encoder layer 1)",
                                  "2: output of encoder layer 1 = enc_out (memory of cross/decoder layer 0; it is "
                                  "prepended to BOTH the query stream enc_out and the interlocutor key/value stream)",
                                  "3: output of decoder layer 0 (memory of decoder layer 1, prepended to enc_out "
                                  "and to the decoder-0 output stream)",
                                  "4: output of decoder layer 1 (returned and zeroed like the others, never read)"])
        W.json(base + "config.json", conf, "model config and conventions")
        for key in ("audio", "text", "speaker", "inter_audio", "inter_text", "inter_speaker"):
            arr = torch.stack([inp[key] for inp in inputs]).numpy()
            W.npy(base + f"inputs_{key}.npy", arr,
                  f"(n_windows, B, W, {'1' if 'speaker' in key else 'F'}) input '{key}' per window")
        W.npy(base + "outputs.npy", torch.stack(outs).numpy(), "(n_windows, B, W, pose_size) model output per window")
        winfo = []
        for w in range(cfg["n_windows"]):
            mlen = mems_in[w][0].shape[0] if mems_in[w] else 0
            masks = [m for (li, m) in captured[w * n_layers:(w + 1) * n_layers]]
            mask = masks[0][:, :, 0]
            assert all(torch.equal(m, masks[0]) for m in masks)
            assert torch.equal(mask, mask_formula(S, mlen, cfg["mem_len"]))
            W.npy(base + f"w{w}_mask.npy", mask.numpy().astype(np.bool_),
                  f"(qlen, klen) dec_attn_mask of window {w}, True = masked (key not seen)")
            if mems_in[w]:
                W.npy(base + f"w{w}_mems_in.npy", torch.stack(mems_in[w]).numpy(),
                      f"(n_enc+n_dec+1, mlen, B, d_model) memory passed into window {w} (after zeroing)")
            W.npy(base + f"w{w}_mems_out.npy", torch.stack(mems_out[w]).numpy(),
                  f"(n_enc+n_dec+1, mlen', B, d_model) memory returned by window {w}")
            seen = []
            for i in range(S):
                allowed = (~mask[i]).nonzero().flatten().tolist()
                seen.append({"query": i, "first_key": allowed[0], "last_key": allowed[-1], "n_keys": len(allowed),
                             "contiguous": allowed == list(range(allowed[0], allowed[-1] + 1))})
            winfo.append({"window": w, "mlen": mlen, "qlen": S, "klen": mlen + S,
                          "zeroed_streams_before_call": ZERO_BEFORE_WINDOW.get(w, []),
                          "mems_out_len": mems_out[w][0].shape[0], "keys_seen": seen})
        W.json(base + "windows.json", {"case": case, "windows": winfo,
                                       "unpatched_max_abs_diff_outputs": unpatched,
                                       "unpatched_max_abs_diff_mems": unpatched_mems,
                                       "only_P1_unpatched_max_abs_diff_outputs": only_p1},
               "per window: memory length, which streams were zeroed, keys each query sees")
        summary[case] = {"unpatched_max_abs_diff_outputs": unpatched, "only_P1": only_p1,
                         "out_abs_max": max(o.abs().max().item() for o in outs)}
    return summary


# ----------------------------------------------------------------------------------------------
# 2. Cross fusion (paper formula; their code has no cross variant)
# ----------------------------------------------------------------------------------------------
def fixture_cross(W):
    B, T, A, X, S, d = 2, 6, 5, 4, 3, 8
    g = torch.Generator().manual_seed(201)
    r = lambda *s: torch.randn(*s, generator=g, dtype=torch.float64)  # noqa: E731
    audio, text, spk = r(B, T, A), r(B, T, X), r(B, T, S)
    W_a, b_a = r(d, A + S) / math.sqrt(A + S), 0.3 * r(d)
    W_t, b_t = r(d, X + S) / math.sqrt(X + S), 0.3 * r(d)
    Xa = torch.cat([audio, spk], -1) @ W_a.T + b_a
    Xt = torch.cat([text, spk], -1) @ W_t.T + b_t
    scores = Xa @ Xt.transpose(1, 2) / math.sqrt(d)           # (B, T, T): [b, i (audio frame), j (text frame)]
    out_a = torch.softmax(scores, -1) @ Xt
    causal = torch.triu(torch.ones(T, T, dtype=torch.bool), 1)
    out_b = torch.softmax(scores.masked_fill(causal, float("-inf")), -1) @ Xt
    fs = Xa[..., :, None] * Xt[..., None, :] / math.sqrt(d)   # (B, T, d, d): [b, i, k, l]
    out_c = (torch.softmax(fs, -1) * Xt[..., None, :]).sum(-1)
    base = "cross/"
    meaning = dict(audio="(B, W, 5) audio features A", text="(B, W, 4) text features T",
                   speaker_emb="(B, W, 3) speaker embedding vectors S", W_a="(8, 5+3) audio projection, [A,S] order",
                   b_a="(8,)", W_t="(8, 4+3) text projection, [T,S] order", b_t="(8,)",
                   X_a="(B, W, 8) [A,S] W_a^T + b_a", X_t="(B, W, 8) [T,S] W_t^T + b_t",
                   out_frames="(B, W, 8) attention over frames, no mask",
                   out_frames_causal="(B, W, 8) attention over frames j <= i",
                   out_feature_dim="(B, W, 8) per-frame attention over the 8 feature scalars")
    for k, v in dict(audio=audio, text=text, speaker_emb=spk, W_a=W_a, b_a=b_a, W_t=W_t, b_t=b_t,
                     X_a=Xa, X_t=Xt, out_frames=out_a, out_frames_causal=out_b, out_feature_dim=out_c).items():
        W.npy(base + f"{k}.npy", v.numpy(), meaning[k])
    W.json(base + "cross.json", {
        "shapes": {"audio": [B, T, A], "text": [B, T, X], "speaker_emb": [B, T, S], "W_a": [d, A + S], "b_a": [d],
                   "W_t": [d, X + S], "b_t": [d], "outputs": [B, T, d]},
        "X_a": "cat([audio, speaker_emb], -1) @ W_a^T + b_a   (speaker LAST, as the paper writes [A,S])",
        "X_t": "cat([text, speaker_emb], -1) @ W_t^T + b_t",
        "out_frames": "out[b,i] = sum_j softmax_j(X_a[b,i] . X_t[b,j] / sqrt(d)) X_t[b,j], j over all T frames",
        "out_frames_causal": "the same with j <= i only",
        "out_feature_dim": "out[b,i,k] = sum_l softmax_l(X_a[b,i,k] * X_t[b,i,l] / sqrt(d)) X_t[b,i,l], k,l in 0..d-1",
        "d": d, "seed": 201}, "cross-variant fusion reference")


# ----------------------------------------------------------------------------------------------
# 3. Loss (+ layout / FK checks)
# ----------------------------------------------------------------------------------------------
def fixture_loss(W, src, assets):
    import yaml
    from utils.PoseUtils import PoseUtils
    from losses.GeometricKinetic import GeometricKinetic
    gp = load_module("genea_parser", os.path.join(src, "pre-processing", "genea_parser.py"))
    b2j = sys.modules["bvh2json"]
    offsets = pickle.load(open("utils/ds_files/genea23_offsets.pkl", "rb"))
    scaler = pickle.load(open("utils/ds_files/genea23_scaler.pkl", "rb"))
    config = yaml.load(open("configs/genea.yaml"), Loader=yaml.FullLoader)
    header_path = os.path.join(assets, "genea2023", "skeleton_header.bvh")
    bvh_path = os.path.join(assets, "genea2023", "fgd_reference", "real", "v0.bvh")
    pymo_path = os.path.join(assets, "genea2023", "fgd_reference", "real", "v0.positions.npy")
    fgd_input = json.load(open(os.path.join(assets, "genea2023", "fgd_input.json")))
    nodes, frames = parse_bvh_header(bvh_path)
    hnodes, _ = parse_bvh_header(header_path)
    header_offsets = np.array([n["offset"] for n in hnodes])
    names = [n["name"] for n in hnodes]
    assert [n["name"] for n in nodes] == names
    # their pre-processing on the real BVH: genea_parser.load_bvh_data (offsets of speaker '01')
    tmpd = tempfile.mkdtemp()
    os.makedirs(os.path.join(tmpd, "bvh"))
    shutil.copy(bvh_path, os.path.join(tmpd, "bvh", "v0.bvh"))
    m_theirs, p_theirs = gp.load_bvh_data(tmpd, {"fname": "v0", "id": "01"}, offsets=offsets)
    # bvh2json FK with the BVH's own header offsets
    _, p_header, motion = b2j.parse_bvh(os.path.join(tmpd, "bvh", "v0.bvh"), remove_mean=False, offsets=None)
    shutil.rmtree(tmpd)
    m_llanim = llanim_pose_from_frames(nodes, frames)
    layout_diff = float(np.abs(m_theirs - m_llanim).max())
    # pymo positions of the 56 FGD joints
    pymo = np.load(pymo_path).reshape(frames.shape[0], -1, 3)
    # v0.positions.npy holds 56 joints: fgd_input.json "joints_as_listed_in_source" (body_world first)
    sel = [names.index(j) for j in fgd_input["joints_as_listed_in_source"]]
    assert len(sel) == pymo.shape[1]
    # their PoseUtils FK, root_zero False, with the header's offsets (float64)
    data_stub = types.SimpleNamespace(offsets=offsets, mmscaler=scaler)
    with quiet():
        putils = PoseUtils(data=data_stub, device="cpu", ds="genea")
    offsets01_f32 = putils.offsets.clone()
    putils.offsets = torch.from_numpy(header_offsets)
    pos_pu_header = to_np(putils.seq_to_pos(torch.from_numpy(m_theirs)[None], root_zero=False))[0]
    putils.offsets = torch.from_numpy(offsets["01"].astype(np.float64))
    pos_pu_01 = to_np(putils.seq_to_pos(torch.from_numpy(m_theirs)[None], root_zero=False))[0]
    # their inference path back to BVH channels (utils/PoseUtils.py test_seq_to_pos: YXZ Euler of the
    # row-vector matrix, flipped, negated, degrees) on the same 300 frames
    _, bvh_combined = putils.test_seq_to_pos(torch.from_numpy(m_theirs))
    euler_rt = float(np.abs(bvh_combined - frames).max())
    fk = {
        "inference_test_seq_to_pos_channels_vs_bvh_rows_max_abs": euler_rt,
        "poseutils_header_offsets_vs_pymo": float(np.abs(pos_pu_header[:, sel] - pymo).max()),
        "bvh2json_header_offsets_vs_pymo": float(np.abs(p_header.reshape(-1, 110, 3)[:, sel] - pymo).max()),
        "poseutils_offsets01_vs_pymo": float(np.abs(pos_pu_01[:, sel] - pymo).max()),
        "bvh2json_offsets01_vs_poseutils_offsets01": float(np.abs(p_theirs.reshape(-1, 110, 3) - pos_pu_01).max()),
        "their_501_vs_llanim_layout": layout_diff,
        "n_frames": int(frames.shape[0]),
    }
    diff_nodes = [{"node": names[i], "offsets01": offsets["01"][i].tolist(), "header": header_offsets[i].tolist()}
                  for i in range(110) if np.abs(offsets["01"][i] - header_offsets[i]).max() > 1e-9]
    # --- loss, exactly as train.py:145-153
    B, T = 2, 8
    starts = [0, 150]
    gt_pose = np.stack([m_theirs[s:s + T] for s in starts])            # (B, T, 501) float64, cm / 6D
    gt_norm = scaler.transform(gt_pose.reshape(-1, 501)).reshape(B, T, 501)
    g = np.random.default_rng(301)
    pred_norm = gt_norm + 0.05 * g.standard_normal(gt_norm.shape)
    main_motion = torch.from_numpy(gt_norm)
    predicted_poses = torch.from_numpy(pred_norm)
    pose_size = 501
    BATCH_SIZE = B

    def run(offs):
        putils.offsets = offs
        poses_pos = putils.inverse_transform_pose(main_motion.detach().clone().reshape(-1, pose_size),
                                                  scale_rots=True).reshape(BATCH_SIZE, main_motion.shape[-2], pose_size)
        gt_root = poses_pos[..., :3]
        gt_full = poses_pos
        poses_pos = putils.seq_to_pos(poses_pos, root_zero=True).to("cpu")[..., 1:, :]
        pred_pos = putils.inverse_transform_pose(predicted_poses.detach().clone().reshape(-1, pose_size),
                                                 scale_rots=True).reshape(BATCH_SIZE, main_motion.shape[-2], pose_size)
        pred_root = pred_pos[..., :3]
        pred_full = pred_pos
        pred_pos = putils.seq_to_pos(pred_pos, root_zero=True).to("cpu")[..., 1:, :]
        loss_fn = GeometricKinetic(prepend="train", device="cpu", rotation=True, position=True, velocity=True, **config)
        res = loss_fn(gt_rot=main_motion, pred_rot=predicted_poses, gt_pos=poses_pos, pred_pos=pred_pos,
                      gt_root=gt_root, pred_root=pred_root)
        keys = ["total", "rotation", "position", "velocity", "acceleration", "root_velocity", "root_pos", "kinetic",
                "unweighted"]
        terms = {k: float(v) for k, v in zip(keys, res)}
        return terms, dict(gt_pos=poses_pos, pred_pos=pred_pos, gt_root=gt_root, pred_root=pred_root,
                           gt_denorm=gt_full, pred_denorm=pred_full)

    terms, arrs = run(torch.from_numpy(offsets["01"].astype(np.float64)))
    terms_f32, _ = run(offsets01_f32)
    terms_hdr, arrs_hdr = run(torch.from_numpy(header_offsets))
    w = {k: config[k] for k in ("rotation_weight", "position_weight", "velocity_weight", "acceleration_weight",
                                "kinetic_weight")}
    recomputed = (w["rotation_weight"] * terms["rotation"] + w["position_weight"] * (terms["position"] + terms["root_pos"])
                  + w["velocity_weight"] * (terms["velocity"] + terms["root_velocity"])
                  + w["kinetic_weight"] * terms["kinetic"] + w["acceleration_weight"] * terms["acceleration"])
    base = "loss/"
    W.npy(base + "gt_norm.npy", gt_norm, "(2, 8, 501) target, normalised with genea23_scaler.pkl (their layout)")
    W.npy(base + "pred_norm.npy", pred_norm, "(2, 8, 501) prediction = gt_norm + 0.05 N(0,1)")
    W.npy(base + "gt_pose.npy", to_np(arrs["gt_denorm"]), "(2, 8, 501) de-normalised target (= llanim layout)")
    W.npy(base + "pred_pose.npy", to_np(arrs["pred_denorm"]), "(2, 8, 501) de-normalised prediction (= llanim layout)")
    W.npy(base + "gt_root.npy", to_np(arrs["gt_root"]), "(2, 8, 3) de-normalised target root xyz")
    W.npy(base + "pred_root.npy", to_np(arrs["pred_root"]), "(2, 8, 3)")
    W.npy(base + "gt_pos.npy", to_np(arrs["gt_pos"]), "(2, 8, 109, 3) FK, root_zero, offsets['01'], node 0 dropped")
    W.npy(base + "pred_pos.npy", to_np(arrs["pred_pos"]), "(2, 8, 109, 3)")
    W.npy(base + "gt_pos_header_offsets.npy", to_np(arrs_hdr["gt_pos"]), "(2, 8, 109, 3) same with the BVH header offsets")
    W.npy(base + "pred_pos_header_offsets.npy", to_np(arrs_hdr["pred_pos"]), "(2, 8, 109, 3)")
    W.npy(base + "offsets01.npy", offsets["01"].astype(np.float64), "(110, 3) genea23_offsets.pkl['01'], DFS node order incl. end sites")
    W.npy(base + "header_offsets.npy", header_offsets, "(110, 3) OFFSETs of skeleton_header.bvh, same order")
    W.npy(base + "scaler_scale_.npy", scaler.scale_, "(501,) genea23_scaler.pkl scale_")
    W.npy(base + "scaler_min_.npy", scaler.min_, "(501,) genea23_scaler.pkl min_")
    smin, sscale = scaler.min_.astype(np.float64), scaler.scale_.astype(np.float64)   # stored as float32
    center, scl = -smin / sscale, 1.0 / sscale
    W.npy(base + "normalizer_center.npy", center, "(501,) = -min_/scale_ (float64): x = x_norm * scale + center")
    W.npy(base + "normalizer_scale.npy", scl, "(501,) = 1/scale_ (float64)")
    llanim_denorm_diff = float(np.abs(pred_norm * scl + center - to_np(arrs["pred_denorm"])).max())
    W.npy(base + "source_frames.npy", frames[np.r_[0:8, 150:158]], "(16, 252) the v0.bvh channel rows used (frames 0-7, 150-157)")
    W.json(base + "terms.json", {
        "terms_offsets01_float64": terms, "terms_header_offsets": terms_hdr, "train_py_float32_offsets": terms_f32,
        "weights": w, "total_recomputed_from_terms": recomputed,
        "denorm_center_scale_vs_sklearn_max_abs_diff": llanim_denorm_diff,
        "formula": "total = rot_w*rotation + pos_w*(position + root_pos) + vel_w*(velocity + root_velocity) "
                   "+ kin_w*kinetic + acc_w*acceleration; every term is torch.nn.L1Loss (mean absolute error)",
        "term_inputs": {
            "rotation": "L1(gt_norm, pred_norm): all 501 normalised dims, root xyz included",
            "position": "L1(gt_pos, pred_pos) over (B, T, 109, 3)",
            "root_pos": "L1(gt_root, pred_root), de-normalised root xyz, cm",
            "velocity": "L1(diff_t gt_pos, diff_t pred_pos)",
            "root_velocity": "L1(diff_t gt_root, diff_t pred_root)",
            "acceleration": "L1(diff_t^2 gt_pos, diff_t^2 pred_pos)",
            "kinetic": "L1((diff_t gt_pos)^2, (diff_t pred_pos)^2)",
            "unweighted": "rotation + position + velocity + acceleration"},
        "source": {"bvh": "shared/assets/genea2023/fgd_reference/real/v0.bvh", "frames": [[0, 8], [150, 158]],
                   "to_501": "pre-processing/genea_parser.py load_bvh_data (id '01'), float64 (no float32 slicing)",
                   "noise_seed": 301, "noise_std_normalised": 0.05},
        "nodes": names}, "loss terms and provenance")
    W.json(base + "fk_checks.json", {"max_abs_diff_cm": fk, "offsets01_vs_header": diff_nodes,
                                     "fgd_joint_indices_into_110": sel},
           "FK / layout cross-checks against pymo positions and llanim's layout")
    return fk, terms, terms_f32, terms_hdr, diff_nodes, llanim_denorm_diff


# ----------------------------------------------------------------------------------------------
# 4. Data iterator
# ----------------------------------------------------------------------------------------------
CLIPS = [  # (prefix, frames, main id, main fingers, inter id, inter fingers)
    ("trn_2023_v0_000", 150, "01", "finger_incl", "02", "finger_excl"),
    ("trn_2023_v0_001", 250, "03", "finger_excl", "04", "finger_incl"),
    ("trn_2023_v0_002", 500, "05", "finger_incl", "06", "finger_incl"),
    ("trn_2023_v0_003", 700, "07", "finger_excl", "08", "finger_excl"),
    ("trn_2023_v0_004", 333, "12", "finger_incl", "13", "finger_excl"),
    ("trn_2023_v0_139", 400, "09", "finger_incl", "10", "finger_incl"),
]


def fixture_data(W, src, bsz=2, bptt=90):
    from datasets.genea23 import GENEAFlat, GENEAOrderedIterator
    scaler = pickle.load(open("utils/ds_files/genea23_scaler.pkl", "rb"))
    root = tempfile.mkdtemp()
    code = {}
    for ci, (prefix, F, mid, mf, iid, inf) in enumerate(CLIPS):
        code[prefix] = ci + 1
        for role, sid, fing, rc in (("main-agent", mid, mf, 0), ("interloctr", iid, inf, 1)):
            name = f"{prefix}_{role}_{fing}_{sid}.dat"   # genea_parser.py:66-69 F_FORMAT
            fr = np.arange(F, dtype=np.float64)
            ident = (ci + 1) * 10 + rc

            def put(sub, dtype, width, fill_motion=False):
                a = np.zeros((F, width), dtype=dtype)
                a[:, 0] = ident
                a[:, 1] = fr
                if fill_motion:   # a valid-ish pose for the scaler: copy data_min_, mark cols 0,1
                    a[:] = scaler.data_min_.astype(dtype)
                    a[:, 0] = ident
                    a[:, 1] = fr
                d = os.path.join(root, role, sub)
                os.makedirs(d, exist_ok=True)
                a.tofile(os.path.join(d, name))
            put("audio", np.float32, 534)
            put("pase_features", np.float64, 768)
            put("dof6", np.float32, 501, fill_motion=True)
            put("pos", np.float32, 330)
            put("fasttext", np.float64, 300)
    with quiet():
        data = GENEAFlat(root, representation="6dof", num_frames=bptt, overlap=0, scalar_type="standard",
                         scale=True, scalar=scaler)
        oi = GENEAOrderedIterator(data.get_data(), bsz, bptt, device="cpu", overlap=0)
    inv = {v: k for k, v in code.items()}
    steps = []
    prev_names = None
    for step, (batch, seq_len) in enumerate(oi):
        audio, motion, spk, fing, text, names = batch[0], batch[1], batch[2], batch[3], batch[4], batch[5]
        iaudio, ispk, ifing, itext = batch[6], batch[8], batch[9], batch[10]
        motion_denorm = scaler.inverse_transform(motion.reshape(-1, 501).numpy()).reshape(motion.shape)
        zeroed = []
        if prev_names is not None:
            mem_mask = (names[:, 0, :] == prev_names[:, 0, :]).astype(int)   # train.py:128
            zeroed = np.where(mem_mask == 0)[0].tolist()                    # train.py:129
        prev_names = names
        streams = []
        for b in range(bsz):
            def runs(a, role_code):
                ids = a[b, :, 0].numpy().round().astype(int)
                fr = a[b, :, 1].numpy().round().astype(int)
                out = []
                for t in range(len(ids)):
                    assert ids[t] % 10 == role_code
                    clip = inv[ids[t] // 10]
                    if out and out[-1][0] == clip and out[-1][2] == fr[t]:
                        out[-1][2] += 1
                    else:
                        out.append([clip, int(fr[t]), int(fr[t]) + 1])
                return out
            r_main = runs(audio, 0)
            assert runs(text, 0) == r_main
            assert np.abs(motion_denorm[b, :, 0] - audio[b, :, 0].numpy()).max() < 1e-3
            assert np.abs(motion_denorm[b, :, 1] - audio[b, :, 1].numpy()).max() < 1e-2
            r_inter = runs(iaudio, 1)
            assert runs(itext, 1) == r_inter
            # names array agrees with the runs
            nm = [str(x) for x in names[b, :, 0]]
            streams.append({
                "stream": b, "main_runs": r_main, "inter_runs": r_inter,
                "main_seq_name_first": nm[0], "main_seq_name_last": nm[-1],
                "main_speaker": sorted(set(int(x) for x in spk[b, :, 0])),
                "inter_speaker": sorted(set(int(x) for x in ispk[b, :, 0])),
                "main_fingers": sorted(set(bool(x) for x in fing[b, :, 0])),
                "inter_fingers": sorted(set(bool(x) for x in ifing[b, :, 0]))})
        steps.append({"step": step, "seq_len": int(seq_len), "streams": streams,
                      "train_py_zeroed_streams_before_step": zeroed})
    kept = {}
    for prefix, F, *_ in CLIPS:
        sr = int(F / bptt) * bptt
        kept[prefix] = {"frames_in_file": F, "kept": [180, sr] if sr > 180 else None,
                        "excluded_by_name": prefix in ("trn_2023_v0_139", "trn_2023_v0_181")}
    total = int(data.all_motion.shape[0])
    obj = {
        "batch": bsz, "bptt": bptt, "overlap": 0,
        "corpus": [{"prefix": c[0], "frames": c[1], "main_file": f"{c[0]}_main-agent_{c[3]}_{c[2]}.dat",
                    "inter_file": f"{c[0]}_interloctr_{c[5]}_{c[4]}.dat"} for c in CLIPS],
        "frame_encoding": "every stream file: column 0 = clip_no*10 + role (0 main, 1 interloctr), "
                          "column 1 = frame index in the file; dof6 other columns = scaler.data_min_",
        "files_per_clip_and_role": {"audio": "float32 (F, 534)", "pase_features": "float64 (F, 768)",
                                    "dof6": "float32 (F, 501)", "pos": "float32 (F, 330)",
                                    "fasttext": "float64 (F, 300)"},
        "kept_frames": kept, "concatenated_frames": total, "n_step_per_stream": total // bsz,
        "steps": steps,
        "run_format": "[clip prefix, first frame, last frame + 1], frame = index in the clip's file",
        "speaker_values": "int(id) - 1 from the file name's last '_' field",
        "finger_values": "file name's second-to-last '_' field == 'incl'"}
    W.json("data/iterator.json", obj, "GENEAFlat + GENEAOrderedIterator on a fabricated corpus")
    shutil.rmtree(root)
    return obj


# ----------------------------------------------------------------------------------------------
# 5. Normaliser
# ----------------------------------------------------------------------------------------------
def fixture_normalizer(W, assets):
    from sklearn.preprocessing import MinMaxScaler, StandardScaler
    nodes, frames = parse_bvh_header(os.path.join(assets, "genea2023", "fgd_reference", "real", "v0.bvh"))
    x = llanim_pose_from_frames(nodes, frames)[:64].copy()
    x[:, 5] = 0.0
    x[:, 100] = 0.25
    x[:, 300] = -1.5
    x[:, 301] = x[:, 301] * 1e-9 + 3.0          # nearly constant, tiny spread
    mm = MinMaxScaler((-1, 1)).fit(x)
    st = StandardScaler().fit(x)
    probe = x[[0, 17, 40, 63]]
    base = "normalizer/"
    W.npy(base + "x.npy", x, "(64, 501) fitting data (v0.bvh frames 0-63 in the 501 layout, cols 5,100,300 constant, 301 near-constant)")
    W.npy(base + "probe.npy", probe, "(4, 501) rows 0, 17, 40, 63 of x")
    for k in ("data_min_", "data_max_", "data_range_", "scale_", "min_"):
        W.npy(base + f"minmax_{k}.npy", getattr(mm, k), f"(501,) MinMaxScaler((-1,1)).{k}")
    W.npy(base + "minmax_transform.npy", mm.transform(probe), "(4, 501)")
    for k in ("mean_", "var_", "scale_"):
        W.npy(base + f"standard_{k}.npy", getattr(st, k), f"(501,) StandardScaler().{k}")
    W.npy(base + "standard_transform.npy", st.transform(probe), "(4, 501)")
    sc = pickle.load(open("utils/ds_files/genea23_scaler.pkl", "rb"))
    for k in ("data_min_", "data_max_", "data_range_", "scale_", "min_"):
        W.npy(base + f"shipped_{k}.npy", getattr(sc, k), f"(501,) genea23_scaler.pkl {k}")
    sp = llanim_pose_from_frames(nodes, frames)[[0, 100, 299]]
    W.npy(base + "shipped_probe.npy", sp, "(3, 501) v0.bvh frames 0, 100, 299 in the 501 layout")
    W.npy(base + "shipped_transform.npy", sc.transform(sp), "(3, 501) genea23_scaler.pkl .transform(shipped_probe)")
    W.npy(base + "shipped_inverse_of_transform.npy", sc.inverse_transform(sc.transform(sp)), "(3, 501)")
    eps10 = 10 * np.finfo(np.float64).eps
    eps10s = 10 * np.finfo(sc.data_range_.dtype).eps
    W.json(base + "normalizer.json", {
        "fitted_on": "x.npy (64 x 501)",
        "minmax": {"feature_range": [-1, 1], "n_samples_seen_": int(mm.n_samples_seen_),
                   "transform": "X*scale_ + min_ with scale_ = 2/range, min_ = -1 - data_min_*scale_",
                   "constant_rule": "range < 10*eps(float64) (=%.3g) is replaced by 1 (sklearn _handle_zeros_in_scale): "
                                    "scale_ = 2, so a constant column x == data_min maps to -1 (not 0)" % eps10,
                   "constant_columns_here": [int(i) for i in np.where(mm.data_range_ < eps10)[0]]},
        "standard": {"n_samples_seen_": int(st.n_samples_seen_), "var": "population (ddof 0)",
                     "transform": "(X - mean_) / scale_, scale_ = sqrt(var_)",
                     "constant_rule": "var_ <= n*eps*var_ + (n*mean_*eps)^2 (sklearn _is_constant_feature) -> scale_ 1",
                     "constant_columns_here": [int(i) for i in np.where(st.scale_ == 1.0)[0]]},
        "shipped": {"class": type(sc).__name__, "feature_range": list(sc.feature_range), "clip": bool(sc.clip),
                    "n_samples_seen_": int(sc.n_samples_seen_), "n_features_in_": int(sc.n_features_in_),
                    "zero_range_columns": [int(i) for i in np.where(sc.data_range_ == 0)[0]],
                    "attribute_dtype": str(sc.scale_.dtype),
                    "near_constant_rule": "fitted on float32 data, so its attributes are float32 and the sklearn "
                                          "threshold is range < 10*eps(float32) = %.4g" % eps10s,
                    "near_constant_columns": [int(i) for i in np.where(sc.data_range_ < eps10s)[0]],
                    "scale_of_near_constant": sorted(set(float(v) for v in sc.scale_[sc.data_range_ < eps10s])),
                    "smallest_range_not_treated_as_constant": float(sc.data_range_[sc.data_range_ >= eps10s].min())},
        "llanim_equivalent_minmax": "center = data_min_ + r/2, scale = r/2 with r = data_range_ (r := 1 where "
                                    "data_range_ < 10 eps); x_norm = (x - center)/scale"}, "normaliser facts")


# ----------------------------------------------------------------------------------------------
# 6. Text
# ----------------------------------------------------------------------------------------------
TSV_LINES = [
    "0.0\t0.4\tHello, world!",
    "0.4\t0.41\tuh",
    "0.41\t0.42\tum",
    "0.42\t1.0\tI'm going to the U.S. next",
    "1.0\t1.3\tso ... right",
    "1.5\t2.1\t### ###",
    "2.1\t2.5\tWell? Okay.",
    "2.5\t2.9\tstate-of-the-art AI",
    "3.0\t3.1\tYES",
    "3.2\t3.7\t\"quoted\" words, here",
]


def fixture_text(W, src):
    root = tempfile.mkdtemp()
    tsv_dir = os.path.join(root, "tsv")
    dest = os.path.join(root, "tsv_fasttext") + "/"   # their code concatenates dest_dir + name
    tens = os.path.join(root, "main-agent")
    for d in (tsv_dir, dest, os.path.join(tens, "audio"), os.path.join(tens, "fasttext")):
        os.makedirs(d, exist_ok=True)
    with open(os.path.join(tsv_dir, "trn_2023_v0_000_main-agent.tsv"), "w") as f:
        f.write("\n".join(TSV_LINES) + "\n")
    n_frames = 135
    np.zeros((n_frames, 534), np.float32).tofile(os.path.join(tens, "audio", "trn_2023_v0_000_main-agent_finger_incl_01.dat"))
    import fasttext
    fasttext.CALLS.clear()
    argv = sys.argv
    sys.argv = ["generate_fasttext.py", "--tsv_dir", tsv_dir, "--dest_dir", dest, "--tensor_dir", tens]
    import runpy
    with quiet() as out:
        runpy.run_path(os.path.join(src, "pre-processing", "generate_fasttext.py"), run_name="__main__")
    sys.argv = argv
    feats = np.load(os.path.join(dest, "trn_2023_v0_000_main-agent.npy"))
    table = np.fromfile(os.path.join(tens, "fasttext", "trn_2023_v0_000_main-agent_finger_incl_01.dat"),
                        dtype=np.float64).reshape(-1, 300)
    words = [{"k": int(r[2]), "word": fasttext.CALLS[int(r[2]) - 1], "start": float(r[0]), "end": float(r[1])}
             for r in feats]
    frame_word = table[:, 0].round().astype(int)       # 0 = no word
    # per word: frames that got it
    spans = {}
    for i, k in enumerate(frame_word):
        if k:
            spans.setdefault(int(k), []).append(i)
    for w in words:
        fr = spans.get(w["k"], [])
        w["frames"] = [fr[0], fr[-1] + 1] if fr else None
        w["frames_contiguous"] = bool(fr) and fr == list(range(fr[0], fr[-1] + 1))
        # the plain half-open rule, for comparison
        naive = [i for i in range(n_frames) if w["start"] <= i / 30 < w["end"]]
        w["naive_start_le_t_lt_end_frames"] = [naive[0], naive[-1] + 1] if naive else None
    # csv parse of each line, as their reader sees it
    parsed = [list(r) for r in csv.reader(io.StringIO("\n".join(TSV_LINES) + "\n"), delimiter="\t")]
    shutil.rmtree(root)
    W.npy("text/frame_word.npy", frame_word.astype(np.int64), f"({n_frames},) 1-based word index k per frame, 0 = zero vector")
    W.json("text/text.json", {"tsv_lines": TSV_LINES, "csv_fields": parsed, "words": words, "n_frames": n_frames,
                              "stdout_of_their_script_tail": out.getvalue().replace(root, "<tmp>").strip().split("\n")[-3:]},
           "word list, times and frame spans from generate_fasttext.py")
    return words, frame_word


# ----------------------------------------------------------------------------------------------
README_HEAD = """# UEA GENEA 2023 parity fixtures

Numbers produced by running the authors' released code (JonathanPWindle/UEA-DH-GENEA23, commit
`{commit}`) on small inputs, for llanim's parity tests. Regenerate with

    git --git-dir=/work/.mirror/JonathanPWindle+UEA-DH-GENEA23/repo archive HEAD | tar -x -C CHECKOUT
    /usr/bin/python3 scripts/reference_parity.py --uea CHECKOUT --out tests/fixtures/uea_parity

(Debian 12's python3 with python3-torch {torch}, numpy {numpy}, scikit-learn {sklearn}; a few
seconds). No code of theirs is in this repository: the script copies their checkout to a temporary
directory, patches that copy as listed below, imports their modules from it and writes numbers
only. Every array is a NumPy `.npy` (float64 unless stated; ids int64, masks bool). The
conventions behind each fixture are stated below, with file:line references into their code.

## Patches to their code (applied to the scratch copy only)
{patches}

## Files
"""


def write_readme(W, out, commit, extra):
    """README with one table row per file, except model/*/weights/* (one row per case)."""
    patches = "\n".join(f"- **{k}** {v}" for k, v in PATCHES.items())
    txt = README_HEAD.format(commit=commit, torch=torch.__version__, numpy=np.__version__,
                             sklearn=__import__("sklearn").__version__, patches=patches)
    txt += extra
    txt += "\n## Every file (shape, dtype)\n\n| file | shape | dtype | meaning |\n|---|---|---|---|\n"
    done = set()
    for rel in sorted(W.files):
        f = W.files[rel]
        if "/weights/" in rel:
            d = rel.split("/weights/")[0]
            if d in done:
                continue
            done.add(d)
            n = sum(1 for r in W.files if r.startswith(d + "/weights/"))
            txt += f"| `{d}/weights/*.npy` | see weights.json | float64 | {n} state_dict entries |\n"
            continue
        shape = "" if f["shape"] is None else "(" + ", ".join(str(x) for x in f["shape"]) + ")"
        txt += f"| `{rel}` | {shape} | {f['dtype']} | {f['meaning']} |\n"
    with open(os.path.join(out, "README.md"), "w") as f:
        f.write(txt)


PATCHES = {
    "S1": "pytorch3d stand-in (`rotation_6d_to_matrix`: Gram-Schmidt, result stacked as ROWS b1,b2,b3; "
          "`matrix_to_rotation_6d`: first two ROWS; `euler_angles_to_matrix(e, 'ABC') = R_A R_B R_C` with "
          "column-vector axis matrices; `matrix_to_euler_angles` its inverse) - pytorch3d's conventions, "
          "round trip checked for all 12 orders.",
    "S2": "fasttext stand-in: `get_word_vector(token)` = [k, len(token), 0...], k = 1-based call count.",
    "S3": "empty `pandas` and `librosa` modules so that `pre-processing/genea_parser.py` imports "
          "(only its `load_bvh_data` is called).",
    "S4": "chdir into the scratch copy (their relative `utils/ds_files/...` paths); sys.path = copy root, "
          "copy's `pre-processing/`, the stand-ins.",
    "P1": "`attn_score.float().masked_fill(` -> `attn_score.masked_fill(` (4 places, "
          "models/CrossAttentiveTransformerXL.py:370, 373, 451, 454) in a second copy of the file: "
          "their cast to float32 is a no-op in float32 training but rounds float64 scores. "
          "The unpatched file is run too: `model/*/windows.json` `unpatched_max_abs_diff_outputs`.",
    "P2": "`pos_emb.inv_freq` recomputed in float64 after `.double()` (theirs is float32 at construction, "
          "models/CrossAttentiveTransformerXL.py:47).",
    "P3": "loss: `putils.offsets` = genea23_offsets.pkl['01'] in float64 (train.py's PoseUtils holds it as "
          "float32 torch.Tensor, utils/PoseUtils.py:55); the float32 terms are in `loss/terms.json` too.",
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--uea", required=True, help="a checkout (work tree) of JonathanPWindle/UEA-DH-GENEA23")
    ap.add_argument("--out", required=True)
    ap.add_argument("--assets", default=None, help="shared assets dir (default: ../shared/assets beside the repo)")
    ap.add_argument("--commit", default=None, help="commit of the checkout (default: read from the mirror if present)")
    args = ap.parse_args()
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    uea = os.path.abspath(args.uea)
    out = os.path.abspath(args.out)
    assets = os.path.abspath(args.assets or os.environ.get("LLANIM_ASSETS") or os.path.join(repo, "..", "shared", "assets"))
    commit = args.commit
    if commit is None:
        mirror = "/work/.mirror/JonathanPWindle+UEA-DH-GENEA23/repo"
        try:
            commit = subprocess.check_output(["git", "--git-dir", mirror, "rev-parse", "HEAD"], text=True).strip()
        except Exception:
            commit = "unknown"
    if os.path.isdir(out):
        for name in os.listdir(out):
            p = os.path.join(out, name)
            shutil.rmtree(p) if os.path.isdir(p) else os.remove(p)
    os.makedirs(out, exist_ok=True)
    W = Writer(out)
    tmp = tempfile.mkdtemp(prefix="uea_parity_")
    cwd = os.getcwd()
    try:
        src = setup_scratch(uea, tmp)
        stub_rt = check_pytorch3d_stub()
        n_mask = check_mask_rule()
        log("mask rule holds on", n_mask, "(qlen, mlen, mem_len) combinations")
        log("pytorch3d stand-in round trip", stub_rt)
        mod64 = load_module("uea_model_f64", os.path.join(src, "models", "CrossAttentiveTransformerXL_f64.py"))
        modorig = load_module("uea_model_orig", os.path.join(src, MODEL_FILE))
        msum = fixture_model(W, mod64, modorig)
        log("model", msum)
        fixture_cross(W)
        fk, terms, terms_f32, terms_hdr, diff_nodes, denorm_diff = fixture_loss(W, src, assets)
        R = dict(model=msum, fk=fk, terms=terms, denorm_diff=denorm_diff)
        log("fk", fk)
        log("loss", terms)
        dat = fixture_data(W, src)
        log("data steps", len(dat["steps"]))
        fixture_normalizer(W, assets)
        words, fw = fixture_text(W, src)
        log("text words", len(words))
        src_hash = {}
        for rel in ("train.py", MODEL_FILE, "losses/GeometricKinetic.py", "datasets/genea23.py", "utils/PoseUtils.py",
                    "pre-processing/genea_parser.py", "pre-processing/bvh2json.py", "pre-processing/generate_fasttext.py",
                    "utils/ds_files/genea23_scaler.pkl", "utils/ds_files/genea23_offsets.pkl", "configs/genea.yaml"):
            src_hash[rel] = hashlib.sha256(open(os.path.join(src, rel), "rb").read()).hexdigest()
        W.json("manifest.json", {"uea_commit": commit, "patches": PATCHES, "source_sha256": src_hash,
                                 "torch": torch.__version__, "numpy": np.__version__,
                                 "pytorch3d_standin_roundtrip_max": stub_rt,
                                 "mask_rule": "masked iff not 0 <= q - k <= mem_len - 1 (absolute positions over "
                                              "[memory, segment]); checked for every mem_len 1..16, qlen 1..8, "
                                              "mlen 0..mem_len (%d cases)" % n_mask,
                                 "model_summary": msum, "fk_checks": fk,
                                 "files": {k: v for k, v in sorted(W.files.items())}},
               "provenance, patches, every file")
    finally:
        os.chdir(cwd)
        shutil.rmtree(tmp, ignore_errors=True)
    for _ in range(2):   # the second pass states the final size
        total = sum(os.path.getsize(os.path.join(dp, f)) for dp, _, fs in os.walk(out) for f in fs)
        R.update(total_kib=total / 1024, n_files=len(W.files) + 1)
        write_readme(W, out, commit, readme_body(R))
    total = sum(os.path.getsize(os.path.join(dp, f)) for dp, _, fs in os.walk(out) for f in fs)
    log(f"wrote {len(W.files)} files, {total / 1024:.0f} KiB to {out}")


def readme_body(R):
    m = R["model"]
    fk = R["fk"]
    t = R["terms"]
    return f"""
Layout: `model/<case>/` (case = `concat`, `audio`, `text`), `cross/`, `loss/`, `data/`,
`normalizer/`, `text/`, and `manifest.json` (commit, patches, SHA-256 of the source files used,
every file with shape, dtype and meaning). Sizes: {R['total_kib']:.0f} KiB in {R['n_files']} files.

### model/&lt;case&gt;/ - their CrossAttentiveTransformerXL, float64, eval mode
- `config.json`: n_encoder_layer 2, n_decoder_layer 2, n_head 2, d_head 4, d_model 8 (= d_embed),
  d_inner 16, seq_length W 6, mem_len 12, batch B 3, pose_size 7, num_speaker 5,
  speaker_emb_size 3, embed_size 4 (their unused `pose_emb`); `tgt_len` passed = W + 1 as
  train.py:90 does (only used for an unused `max_klen`), ext_len 0, pre_lnorm False,
  same_length False, clamp_len -1, attn_type 0. Cases: concat (audio 5, text 4), audio (audio 5,
  text 0: `inputs_text` is (n_windows, B, W, 0)), text (audio 0, **text 5**: their unused
  `PositionalEncoding(audio + text + speaker_emb)` fails when that sum is odd, so 4 + 3 cannot be
  built).
- `weights/<state_dict key>.npy`, listed in `weights.json` with shapes and `used_in_forward`.
  Every parameter is random (seeded), including LayerNorm weights/biases and `r_w_bias`,
  `r_r_bias`. `pos_emb.inv_freq` is the float64 buffer used (P2). Not used in forward (exported
  anyway): `pose_emb.*`, `time_mlp.*`; the `*.pe` buffers are not exported.
- `inputs_<name>.npy`, (n_windows=5, B, W, F): audio, text, inter_audio, inter_text (float64),
  speaker, inter_speaker (int64, their (B, W, 1) form, constant over a window's frames).
- `outputs.npy` (5, B, W, 7): the model output per window.
- `w<k>_mask.npy` (W, mlen + W) bool, True = masked: the `dec_attn_mask` every layer received in
  window k (captured, and equal to their formula). `windows.json` lists per window mlen, klen,
  `zeroed_streams_before_call` and, per query, the first/last key index it sees.
- `w<k>_mems_out.npy` (5, mlen', B, 8): the memory list returned by window k, stacked.
  `w<k>_mems_in.npy` (5, mlen, B, 8): what was passed into window k (k >= 1) after train.py's
  zeroing, so a single window can be tested in isolation.

How the windows were run (train.py:118, 136-146 re-expressed): `mems = tuple()` for window 0;
afterwards the returned list is passed back. Before window 3, stream 1's memory is zeroed in
every entry of the list (`m.permute(1,0,2)[[1]] = 0`), as train.py does when the first frame's
clip name of a stream differs from the previous window's. Zeroed memory is not masked: it stays
in the keys/values with zero hidden states.

Conventions a reimplementation must match:
- Input projection: `h = feature_embedding(cat([speaker_emb, audio, text], -1))` (speaker FIRST,
  models/CrossAttentiveTransformerXL.py:738-742); the same Linear for the interlocutor's
  `[inter_speaker_emb, inter_audio, inter_text]` (744-748). `speaker_emb = speaker_embedding(id)`
  squeezed from (B, W, 1, E).
- Mask (755-764): `triu(ones(W, klen), 1 + mlen) + tril(ones(W, klen), -s)` with
  `s = W - (klen - mem_len)` if `klen > mem_len` else `W`. Equivalent, checked for every mem_len
  1..16, W 1..8, mlen 0..mem_len: **a query at absolute position q sees key k iff
  0 <= q - k <= mem_len - 1** (a sliding window of mem_len keys including itself; NOT the
  Transformer-XL "every memory frame" mask). Here: window 0 (mlen 0): causal, query i sees 1..6
  keys (0..i); window 1 (mlen 6, klen 12 = mem_len): query i sees keys 0..i+6 (7..12 keys,
  all memory); windows 2-4 (mlen 12, klen 18): query i sees keys i+1..i+12, exactly 12. With
  the paper's W 90 / mem_len 180: window 0 causal, window 1 all 90 memory frames + causal,
  from window 2 on exactly 180 keys per query.
- Memory (`_update_mems`, 701-722, called at 801 as `_update_mems(hids, mems, mlen, qlen)`,
  i.e. with qlen and mlen swapped relative to its signature `(hids, mems, qlen, mlen)`; with
  ext_len 0 the result is the same): entry i of the new list = last mem_len frames of
  `cat([mems[i], hids[i]])`. The list has n_enc + n_dec + 1 = 5 entries: 0 = h (the projected
  main features, memory of encoder layer 0); 1 = encoder layer 0 output (memory of encoder
  layer 1); 2 = encoder layer 1 output = enc_out (memory of decoder layer 0); 3 = decoder
  layer 0 output (memory of decoder layer 1); 4 = decoder layer 1 output (never read).
- Self layer (406-477): `qkv_net` (3 n_head d_head x d_model, no bias) on `cat([mem, h])`, chunks
  q, k, v in that order, heads `view(..., n_head, d_head)`; q = last W rows. score =
  ((q + r_w_bias).k + rel_shift((q + r_r_bias).r_net(R))) / sqrt(d_head), R = positional
  embedding of `pos_seq = klen-1, ..., 0`: `cat([sin(pos * inv_freq), cos(pos * inv_freq)])`
  (halves, not interleaved), inv_freq = 1/10000^(arange(0, d_model, 2)/d_model). Masked to
  -inf, softmax over keys, `o_net` (no bias), `LayerNorm(h + attn)`, then
  `LayerNorm(x + W2 relu(W1 x + b1) + b2)`. LayerNorm eps 1e-5 (PyTorch default).
- Cross layer (315-396, called at 793 as `layer(enc_out, core_out, ...)`): q from
  `q_net(cat([mem, enc_out]))[-W:]`, k and v from `kv_net(cat([mem, cross]))` (k first half),
  where cross = the interlocutor's projected features for decoder layer 0 and the previous
  decoder layer's output for layer 1, and mem = that layer's memory entry (2 or 3 above, i.e.
  for layer 0 the previous windows' enc_out of the MAIN agent). Residual and LayerNorm on
  **enc_out** for every decoder layer: `LayerNorm(enc_out + attn)`, then the feed-forward.
  Output = `decoder(last decoder layer's output)` (Linear d_model -> pose_size).
- float64: their file casts scores to float32 before masking (P1) and builds inv_freq in float32
  (P2); unpatched, the outputs differ from these fixtures by at most
  {max(v['unpatched_max_abs_diff_outputs'] for v in m.values()):.2g} (per case in windows.json).
  With P1 and P2 the fixtures are float64 throughout; agreement to ~1e-12 is expected.

### cross/ - the paper's cross-attention fusion (their code has none)
B 2, W 6, audio 5, text 4, speaker 3 (`speaker_emb.npy`, the embedding vectors, given), d 8.
`X_a = cat([audio, speaker_emb]) @ W_a^T + b_a`, `X_t = cat([text, speaker_emb]) @ W_t^T + b_t`
(speaker LAST, as the paper writes [A,S]); `out_frames[b,i] = sum_j softmax_j(X_a[b,i].X_t[b,j]
/ sqrt(8)) X_t[b,j]` over all 6 frames; `out_frames_causal` the same with j <= i;
`out_feature_dim[b,i,k] = sum_l softmax_l(X_a[b,i,k] X_t[b,i,l] / sqrt(8)) X_t[b,i,l]` (per frame,
the 8 scalars of X_a as queries, of X_t as keys and values). `X_a.npy`, `X_t.npy` are given too.

### loss/ - their GeometricKinetic, called as train.py:152-159
- Poses: frames 0-7 and 150-157 of `shared/assets/genea2023/fgd_reference/real/v0.bvh` (the real
  GENEA 2023 skeleton) through their `pre-processing/genea_parser.py:load_bvh_data`, in float64.
  `gt_pose.npy` (2, 8, 501) de-normalised; `gt_norm.npy` = `genea23_scaler.pkl.transform`;
  `pred_norm.npy` = gt_norm + 0.05 N(0, 1) (seed 301); `pred_pose.npy` its inverse transform.
- The 501-vector: [root Xposition, Yposition, Zposition] then, per joint with rotation channels in
  file (DFS) order (83, body_world first), the 6D of R = R_Z R_X R_Y (column vectors, angles of
  the CHANNELS order Zrotation Xrotation Yrotation, degrees): their `rot2M` builds the row-vector
  matrix R^T and `matrix_to_rotation_6d` takes its first two ROWS = the first two COLUMNS of R:
  `[R00, R10, R20, R01, R11, R21]`. This IS llanim's layout: their vector and llanim's
  documented layout computed independently from the same BVH rows differ by
  {fk['their_501_vs_llanim_layout']:.2g}. So `gt_pose.npy`/`pred_pose.npy` are already llanim
  poses (no conversion). `normalizer_center.npy`/`normalizer_scale.npy` (x = x_norm * scale +
  center) reproduce their inverse transform to {R['denorm_diff']:.2g}.
- Positions (`utils/PoseUtils.py` `seq_to_pos(..., root_zero=True)`): 6D -> matrix by
  Gram-Schmidt (rows), row-vector FK over all 110 nodes (83 joints + 27 end sites, DFS order,
  end sites with identity rotation), node offsets = `genea23_offsets.pkl['01']` (the same table
  for every speaker), root translation replaced by 0 (the root's rotation is kept), then node 0
  (body_world, always at the origin) dropped: `gt_pos.npy` (2, 8, 109, 3) in cm.
  `offsets01.npy` equals the BVH header's offsets except b_root (0, 91.5, 0) vs (0, 91.593, 0) and
  b_l_leg; `*_header_offsets.npy` and `terms.json` `terms_header_offsets` are the same loss
  with the header's offsets, so a test can use `skeleton_header.bvh` directly.
- FK cross-check (300 frames of v0.bvh, world positions, root_zero False): their PoseUtils FK
  with the header offsets vs pymo (`real/v0.positions.npy`, 56 joints): max
  {fk['poseutils_header_offsets_vs_pymo']:.2g} cm; their pre-processing FK (`bvh2json`) vs pymo
  {fk['bvh2json_header_offsets_vs_pymo']:.2g} cm; with offsets['01'] instead:
  {fk['poseutils_offsets01_vs_pymo']:.3g} cm (`fk_checks.json`).
- Terms (`terms.json`), all `torch.nn.L1Loss` means: rotation = L1(gt_norm, pred_norm) over all
  501 normalised dims (root included); position over (B, 8, 109, 3); root_pos over de-normalised
  root xyz; velocity, acceleration = first, second differences over time of positions;
  root_velocity; kinetic = L1 of squared velocities. total = 1 rot + 0.01 (pos + root_pos) +
  0.5 (vel + root_vel) + 0.2 kinetic + 0.5 acc = {t['total']:.12g} here (rotation
  {t['rotation']:.6g}, position {t['position']:.6g}, velocity {t['velocity']:.6g},
  acceleration {t['acceleration']:.6g}, root_pos {t['root_pos']:.6g}, root_velocity
  {t['root_velocity']:.6g}, kinetic {t['kinetic']:.6g}). In train.py the positions come from
  `.detach().clone()` predictions through numpy (sklearn), so only the rotation term has a
  gradient there.

### data/iterator.json - GENEAFlat + GENEAOrderedIterator (batch 2, bptt 90)
Fabricated corpus of 6 clips in their preprocessed layout (`<root>/<role>/<feature>/<name>.dat`,
raw little-endian arrays: audio float32 (F, 534), pase_features float64 (F, 768), dof6 float32
(F, 501), pos float32 (F, 330), fasttext float64 (F, 300); name
`<prefix>_<role>_finger_<incl|excl>_<id>.dat`), frames tagged (column 0 = clip*10 + role, column 1
= frame index). Per step and stream: runs `[clip, first frame, last frame + 1]` (frame index in
the clip's file) of the main agent and interlocutor, speaker indices (id - 1) and finger flags,
and the streams whose memory train.py zeroes before that step. Rules: clips
`trn_2023_v0_139`/`_181` skipped by name; each clip keeps frames [180, floor(F/90)*90) (so clips
under 270 frames contribute nothing); clips concatenated in sorted file-name order; the
concatenation (N frames) is cut to n_step = N // B frames per stream, stream b = frames
[b n_step, (b+1) n_step); steps start at i = 0, 90, ... < n_step - 90 (`range(0, n_step - bptt,
bptt)`), i.e. ceil(n_step / 90) - 1 windows of exactly 90 frames, and the last 1..90 frames of
every stream are never used (a whole window when n_step is a multiple of 90; here n_step 405:
4 windows, frames 360-404 dropped); a stream's memory is zeroed when the clip name of its
window's FIRST frame differs from the previous window's first frame (so a window that starts in
one clip and ends in the next keeps its memory; here step 3, stream 1).

### normalizer/ - sklearn scalers and the shipped genea23_scaler.pkl
`x.npy` (64, 501) (v0.bvh frames, columns 5, 100, 300 constant, 301 nearly constant);
`minmax_*` = MinMaxScaler((-1, 1)).fit(x) attributes and `minmax_transform.npy` of `probe.npy`;
`standard_*` = StandardScaler().fit(x). sklearn replaces a range below 10 eps of the attribute
dtype by 1 (so MinMax maps a constant column to -1, scale_ 2) and a variance flagged constant by
`_is_constant_feature` by scale 1. `shipped_*`: the release's scaler, a **MinMaxScaler(-1, 1)**
(config says "standard") with float32 attributes, fitted on 65970 frames; `shipped_transform.npy`
of `shipped_probe.npy`. `normalizer.json` lists the constant columns.

### text/ - pre-processing/generate_fasttext.py on 10 TSV lines
`text.json`: the lines, the fields their `csv.reader(delimiter='\\t')` returns (default quoting:
a field starting with `"` loses its quotes), every word kept with its start/end time and the
frames `[first, last + 1)` that got its vector, plus the plain `start <= t/30 < end` frames for
comparison; `frame_word.npy` (135,) = per frame the 1-based word index (0 = zero vector).
Rules: `line[2].split()` on whitespace; each token `re.sub('[,.!?]', '', token.strip())`
(anywhere in the token; no lowercasing; `'`, `-`, `#` kept); tokens that become empty are dropped
but still take their share of the entry's time (the entry's span split evenly over all tokens);
frame idx has time `i = np.arange(0, F/30, 1/30)[idx]` (= idx * (1/30) in float64, so frame 111
is 3.6999999999999997 < 3.7); one pointer over the words advances by at most one word per
frame when the current word's end <= i; a frame gets the current word's vector iff
start <= i < end; after the last word ends, every later frame is zero.
"""

if __name__ == "__main__":
    main()
