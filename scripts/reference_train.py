#!/usr/bin/env python3
"""Reference implementation of fxr's `full` network and training loop in
Python on Debian's python3-torch, for speed comparison only (scripts/bench.sh
train). It reads the same dataset and the run's model.json (regions, sizes,
alignment template) that `fxr train` wrote, and does the same work per epoch:
shuffle, Gaussian landmark noise, re-alignment (vectorised Umeyama), batches
of 16, Adam, the paper's loss. Prints samples/s."""
import argparse
import json
import sys
import time

import h5py
import numpy as np
import torch
import yaml


def regions_from(meta):
    doc = yaml.safe_load(meta["regions_yaml"])
    regions = list(doc["regions"].items())
    groups = list((doc.get("groups") or {}).items())
    index = {name: i for i, (name, _) in enumerate(regions)}
    for j, (name, _) in enumerate(groups):
        index[name] = len(regions) + j
    group_members = [[index[r] for r in members] for _, members in groups]
    target_source = [index[doc["targets"][t]] for t in meta["blendshape_names"]]
    return [pts for _, pts in regions], group_members, target_source


class Full(torch.nn.Module):
    """The batched `full` network: grouped conv over padded regions, group
    MLPs and per-target heads as einsums (the same layout as train/network.cpp)."""

    def __init__(self, regions, groups, target_source, sizes, align_size):
        super().__init__()
        c1, c2, kw, h, hh = sizes["conv1"], sizes["conv2"], sizes["kernel"], sizes["hidden"], sizes["head_hidden"]
        self.r, self.l, self.c1, self.c2, self.h, self.pad = len(regions), max(map(len, regions)), c1, c2, h, kw // 2
        self.g, self.gr = len(groups), max(map(len, groups))
        self.half = align_size / 2.0
        idx, mask = [], []
        for pts in regions:
            idx += pts + [0] * (self.l - len(pts))
            mask += [1.0] * len(pts) + [0.0] * (self.l - len(pts))
        self.register_buffer("point_index", torch.tensor(idx))
        self.register_buffer("mask", torch.tensor(mask).view(1, self.r, 1, self.l))
        gidx, gmask = [], []
        for m in groups:
            gidx += m + [0] * (self.gr - len(m))
            gmask += [1.0] * len(m) + [0.0] * (self.gr - len(m))
        self.register_buffer("group_index", torch.tensor(gidx))
        self.register_buffer("group_mask", torch.tensor(gmask).view(1, self.g, self.gr, 1))
        self.register_buffer("target_index", torch.tensor(target_source))
        k = len(target_source)
        p = torch.nn.Parameter
        self.conv1_w, self.conv1_b = p(torch.empty(self.r * c1, 2, kw)), p(torch.zeros(self.r * c1))
        self.conv2_w, self.conv2_b = p(torch.empty(self.r * c2, c1, kw)), p(torch.zeros(self.r * c2))
        self.region_w, self.region_b = p(torch.zeros(self.r, c2 * self.l, h)), p(torch.zeros(self.r, h))
        self.group_w, self.group_b = p(torch.zeros(self.g, self.gr * h, h)), p(torch.zeros(self.g, h))
        self.head1_w, self.head1_b = p(torch.empty(k, h, hh)), p(torch.zeros(k, hh))
        self.head2_w, self.head2_b = p(torch.empty(k, hh)), p(torch.zeros(k))
        with torch.no_grad():
            for w in (self.conv1_w, self.conv2_w, self.head1_w, self.head2_w):
                torch.nn.init.xavier_uniform_(w)
            for r, pts in enumerate(regions):
                block = self.region_w[r].view(c2, self.l, h)[:, : len(pts)]
                a = (6.0 / (c2 * len(pts) + h)) ** 0.5
                block.uniform_(-a, a)
            for g, m in enumerate(groups):
                a = (6.0 / (len(m) * h + h)) ** 0.5
                self.group_w[g, : len(m) * h].uniform_(-a, a)

    def forward(self, x):
        n = x.shape[0]
        lr = lambda t: torch.nn.functional.leaky_relu(t, 0.01)
        x = (x - self.half) / self.half
        t = x.index_select(1, self.point_index).view(n, self.r, self.l, 2).permute(0, 1, 3, 2) * self.mask
        t = t.reshape(n, self.r * 2, self.l)
        t = lr(torch.nn.functional.conv1d(t, self.conv1_w, self.conv1_b, padding=self.pad, groups=self.r))
        t = (t.view(n, self.r, self.c1, self.l) * self.mask).view(n, self.r * self.c1, self.l)
        t = lr(torch.nn.functional.conv1d(t, self.conv2_w, self.conv2_b, padding=self.pad, groups=self.r))
        t = (t.view(n, self.r, self.c2, self.l) * self.mask).reshape(n, self.r, self.c2 * self.l)
        rv = lr(torch.einsum("nrf,rfh->nrh", t, self.region_w) + self.region_b)
        gv = rv.index_select(1, self.group_index).view(n, self.g, self.gr, self.h) * self.group_mask
        gv = lr(torch.einsum("ngf,gfh->ngh", gv.reshape(n, self.g, self.gr * self.h), self.group_w) + self.group_b)
        src = torch.cat([rv, gv], 1).index_select(1, self.target_index)
        hid = lr(torch.einsum("nkh,khj->nkj", src, self.head1_w) + self.head1_b)
        return torch.sigmoid((hid * self.head2_w).sum(2) + self.head2_b)


def align_batch(points, template, fit):
    """Umeyama similarity of each [68,2] set onto the template (fit points), applied to all points."""
    src, dst = points[:, fit], template[fit][None]
    ms, md = src.mean(1, keepdims=True), dst.mean(1, keepdims=True)
    a, b = src - ms, dst - md
    cov = np.einsum("npi,npj->nij", b, a) / len(fit)
    u, s, vt = np.linalg.svd(cov)
    d = np.ones((len(points), 2))
    d[np.linalg.det(u) * np.linalg.det(vt) < 0, 1] = -1
    rot = np.einsum("nij,nj,njk->nik", u, d, vt)
    var = (a ** 2).sum((1, 2)) / len(fit)
    scale = (s * d).sum(1) / var
    out = scale[:, None, None] * np.einsum("nij,npj->npi", rot, points - ms) + md
    return out.astype(np.float32)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--data", required=True)
    ap.add_argument("--run", required=True, help="run directory of fxr train (model.json, split.json)")
    ap.add_argument("--epochs", type=int, default=1)
    ap.add_argument("--limit", type=int, default=0, help="train on at most this many samples")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(1)
    meta = json.load(open(f"{args.run}/model.json"))
    split = json.load(open(f"{args.run}/split.json"))
    cfg = yaml.safe_load(meta["config_yaml"]) if meta["config_yaml"] else {}
    with h5py.File(args.data, "r") as f:
        lm = f["landmarks"][()].astype(np.float32)
        w = f["weights"][()].astype(np.float32)
    train = np.array(split["train"])
    if args.limit:
        train = train[: args.limit]
    regions, groups, target_source = regions_from(meta)
    al = meta["alignment"]
    template = np.array(al["points"], dtype=np.float64)
    fit = np.array(al["fit_indices"])
    net = Full(regions, groups, target_source, meta["network"], al["size"])
    adam = torch.optim.Adam(net.parameters(), lr=cfg.get("lr", 5e-5), betas=(0.5, 0.999), eps=1e-10, weight_decay=1e-7)
    noise_iod = cfg.get("noise_iod", 0.03)
    rng = np.random.default_rng(1)
    rates = []
    for epoch in range(args.epochs):
        t0 = time.perf_counter()
        order = rng.permutation(train)
        x = lm[order].astype(np.float64)
        iod = np.linalg.norm(x[:, 45] - x[:, 36], axis=1)
        x = align_batch(x + rng.normal(size=x.shape) * (noise_iod * iod)[:, None, None], template, fit)
        y = w[order]
        xt, yt = torch.from_numpy(x), torch.from_numpy(y)
        for b in range(0, len(order), 16):
            p = net(xt[b : b + 16])
            t = yt[b : b + 16]
            sq = (p - t) ** 2
            mask = (t > 0).float()
            loss = sq.mean() + 0.1 * (sq * mask).sum() / mask.sum().clamp(min=1)
            adam.zero_grad()
            loss.backward()
            adam.step()
        seconds = time.perf_counter() - t0
        rates.append(len(order) / seconds)
        print(f"reference full epoch {epoch + 1}: loss {loss.item():.5f}, {rates[-1]:.0f} samples/s", file=sys.stderr)
    print(f"{rates[-1]:.1f}")  # the last epoch: warmed up, like the C++ figure


if __name__ == "__main__":
    main()
