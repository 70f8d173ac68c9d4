#!/usr/bin/env python3
"""The Python reference for `llanim bench train` (docs/performance.md "Reference figures"): a
PyTorch cross-attentive Transformer-XL of the LLAnimation shape trained with AdamW, written the
way the public Transformer-XL code does it (relative attention with einsum and a padded relative
shift, the memory concatenated to each layer's input, nn.LayerNorm, nn.Linear). Prints training
frames/s and the GEMM roofline measured in the same process, so that the C++ trainer can be
compared with it on the same machine, minutes apart (`llanim bench train --python-reference
/usr/bin/python3` runs it in the same run). `--precision bf16` is PyTorch's mixed precision on the
CPU: the forward pass and the loss under torch.autocast("cpu", dtype=torch.bfloat16), float32
weights and AdamW, the GEMM rate then that of bf16 products. Debian's torch 1.13 leaves layer_norm
out of the CPU autocast lists, so a bf16 residual would reach a float32 LayerNorm and fail
("expected scalar type BFloat16 but found Float"); the norms therefore take their input in float32
(`.float()`, a no-op in float32), which is what later releases' CPU autocast does for layer_norm.

    /usr/bin/python3 scripts/python_reference_train.py [--batch 4] [--steps 5] [--threads 2] [--precision 32|bf16]

Needs Debian's python3-torch (apt-get install python3-torch), hence /usr/bin/python3 rather than
whatever python3 comes first on the PATH; nothing else.
"""
import argparse
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


class RelativeAttention(nn.Module):
    """Transformer-XL relative multi-head attention; cross=True takes keys/values from `source`."""

    def __init__(self, d, h, dh, cross):
        super().__init__()
        self.h, self.dh, self.cross = h, dh, cross
        if cross:
            self.q_net = nn.Linear(d, h * dh, bias=False)
            self.kv_net = nn.Linear(d, 2 * h * dh, bias=False)
        else:
            self.qkv_net = nn.Linear(d, 3 * h * dh, bias=False)
        self.r_net = nn.Linear(d, h * dh, bias=False)
        self.o_net = nn.Linear(h * dh, d, bias=False)
        self.norm = nn.LayerNorm(d)
        self.r_w_bias = nn.Parameter(torch.zeros(h, dh))
        self.r_r_bias = nn.Parameter(torch.zeros(h, dh))

    @staticmethod
    def rel_shift(x):  # x: (B, Q, R, H) -> (B, Q, R - 1, H), row i shifted by Q - 1 - i
        b, q, r, h = x.shape
        pad = torch.zeros(b, q, 1, h, dtype=x.dtype)
        x = torch.cat([pad, x], 2).view(b, r + 1, q, h)[:, 1:].reshape(b, q, r, h)
        return x[:, :, : r - 1]

    def forward(self, x, pos, mem, source, source_mem):
        B, W, _ = x.shape
        if self.cross:
            q = self.q_net(x)
            ctx = torch.cat([source_mem, source], 1) if source_mem is not None else source
            k, v = self.kv_net(ctx).chunk(2, -1)
        else:
            ctx = torch.cat([mem, x], 1) if mem is not None else x
            q, k, v = self.qkv_net(ctx).chunk(3, -1)
            q = q[:, -W:]
        K = k.shape[1]
        q = q.view(B, W, self.h, self.dh)
        k = k.view(B, K, self.h, self.dh)
        v = v.view(B, K, self.h, self.dh)
        r = self.r_net(pos[-(K + 1):]).view(K + 1, self.h, self.dh)
        ac = torch.einsum("bihd,bjhd->bijh", q + self.r_w_bias, k)
        bd = self.rel_shift(torch.einsum("bihd,jhd->bijh", q + self.r_r_bias, r))
        score = (ac + bd) / self.dh ** 0.5
        mask = torch.ones(W, K, dtype=torch.bool).triu(1 + K - W)
        score = score.masked_fill(mask[None, :, :, None], float("-inf"))
        prob = F.dropout(F.softmax(score, 2), 0.1, self.training)
        out = torch.einsum("bijh,bjhd->bihd", prob, v).reshape(B, W, self.h * self.dh)
        return self.norm((x + F.dropout(self.o_net(out), 0.1, self.training)).float())


class FeedForward(nn.Module):
    def __init__(self, d, di):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(d, di), nn.ReLU(), nn.Dropout(0.1), nn.Linear(di, d), nn.Dropout(0.1))
        self.norm = nn.LayerNorm(d)

    def forward(self, x):
        return self.norm((x + self.net(x)).float())


class CrossTransformerXL(nn.Module):
    def __init__(self, text_dim, pose_dim, d=1024, h=32, dh=32, di=4096, n_self=6, n_cross=2, speakers=17, spk_dim=8):
        super().__init__()
        self.d = d
        self.speaker = nn.Embedding(speakers, spk_dim)
        self.embed = nn.Linear(text_dim + spk_dim, d)
        kinds = [False] * n_self + [True] * n_cross
        self.attn = nn.ModuleList([RelativeAttention(d, h, dh, c) for c in kinds])
        self.ff = nn.ModuleList([FeedForward(d, di) for _ in kinds])
        self.head = nn.Linear(d, pose_dim)

    def positions(self, n):
        inv = 1.0 / (10000 ** (torch.arange(0, self.d, 2.0) / self.d))
        t = torch.arange(n - 1, -1, -1.0)
        s = torch.outer(t, inv)
        return torch.cat([s.sin(), s.cos()], -1)

    def forward(self, text, inter_text, spk, inter_spk, mems, inter_mem):
        x = self.embed(torch.cat([text, self.speaker(spk)], -1))
        src = self.embed(torch.cat([inter_text, self.speaker(inter_spk)], -1))
        W = x.shape[1]
        M = mems[0].shape[1] if mems[0] is not None else 0
        pos = self.positions(M + W + 1)
        new_mems = []
        for i, (a, f) in enumerate(zip(self.attn, self.ff)):
            new_mems.append(torch.cat([mems[i], x], 1)[:, -180:].detach() if mems[i] is not None else x.detach())
            x = f(a(x, pos, mems[i], src, inter_mem))
        new_inter = torch.cat([inter_mem, src], 1)[:, -180:].detach() if inter_mem is not None else src.detach()
        return self.head(x), new_mems, new_inter


def gemm_gflops(threads, dtype=torch.float32):
    a, b = torch.randn(720, 1024, dtype=dtype), torch.randn(1024, 4096, dtype=dtype)
    torch.mm(a, b)
    best = 1e9
    for _ in range(5):
        t = time.perf_counter()
        torch.mm(a, b)
        best = min(best, time.perf_counter() - t)
    return 2 * 720 * 1024 * 4096 / best / 1e9


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--pose-dim", type=int, default=498)
    ap.add_argument("--precision", choices=["32", "bf16"], default="32")
    args = ap.parse_args()
    bf16 = args.precision == "bf16"
    gemm_dtype = torch.bfloat16 if bf16 else torch.float32
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    B, W, T = args.batch, 90, 4096
    model = CrossTransformerXL(T, args.pose_dim)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-5)
    text, inter = torch.randn(B, W, T), torch.randn(B, W, T)
    spk, ispk = torch.randint(0, 17, (B, W)), torch.randint(0, 17, (B, W))
    target = torch.randn(B, W, args.pose_dim)
    mems, inter_mem = [None] * 8, None
    times, rates = [], [gemm_gflops(args.threads, gemm_dtype)]
    for s in range(args.warmup + args.steps):
        t = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out, mems, inter_mem = model(text, inter, spk, ispk, mems, inter_mem)
            loss = F.l1_loss(out.float(), target)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if s >= args.warmup:
            times.append(time.perf_counter() - t)
            rates.append(gemm_gflops(args.threads, gemm_dtype))
    times.sort()
    step = times[len(times) // 2]
    fps = B * W / step
    gemm = sum(rates) / len(rates)
    print(f"python reference  batch {B}, {args.threads} threads, torch {torch.__version__}, precision {args.precision}"
          f"{' (torch.autocast cpu bfloat16)' if bf16 else ''}: median step {step:.3f} s, "
          f"{fps:.1f} training frames/s; GEMM {gemm:.1f} GFLOP/s {'bf16' if bf16 else 'float32'} (mean of {len(rates)} samples, "
          f"{min(rates):.1f}-{max(rates):.1f})")


if __name__ == "__main__":
    main()
