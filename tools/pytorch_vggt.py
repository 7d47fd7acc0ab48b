"""VGGT's inference forward pass in PyTorch, written for this project from its architecture notes
(the same function as src/models/vggt*.cc): the PyTorch baseline of tools/bench-pytorch-vggt.py
where no checkout of the official repository is at hand. `check` runs it on the tiny parity
fixture and compares with the official code's outputs, so that a timing of it is a timing of
what the official model computes, in PyTorch's kernels.

Weights are a flat {checkpoint name: float32 tensor} dict; the configuration is the fixtures'
JSON layout (tests/data/fixtures/vggt_*.json)."""
import json
import math
import struct

import numpy as np
import torch
import torch.nn.functional as F

MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)
DPT_LAYERS = (4, 11, 17, 23)


def read_safetensors(path):
    """{name: float32 tensor} of a safetensors file (F32, BF16, F16 and U8 tensors)."""
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        data = f.read()
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        begin, end = info["data_offsets"]
        raw = data[begin:end]
        kind = info["dtype"]
        if kind == "F32":
            a = np.frombuffer(raw, dtype="<f4")
        elif kind == "F16":
            a = np.frombuffer(raw, dtype="<f2").astype(np.float32)
        elif kind == "BF16":
            a = (np.frombuffer(raw, dtype="<u2").astype(np.uint32) << 16).view(np.float32)
        elif kind == "U8":
            a = np.frombuffer(raw, dtype=np.uint8).astype(np.float32)
        else:
            continue
        out[name] = torch.from_numpy(a.copy()).reshape(info["shape"])
    return out


def vggt_1b_config():
    dino = {"embed_dim": 1024, "depth": 24, "num_heads": 16, "mlp_ratio": 4, "num_register_tokens": 4,
            "layernorm_eps": 1e-6}
    agg = dict(dino, layernorm_eps=1e-5, rope_freq=100, qk_norm=True)
    return {"patch_size": 14, "img_size": 518, "dino": dino, "aggregator": agg,
            "camera_head": {"dim_in": 2048, "trunk_depth": 4, "num_heads": 16, "mlp_ratio": 4, "iterations": 4},
            "dpt_head": {"features": 256, "out_channels": [256, 512, 1024, 1024]},
            "depth_head": {"output_dim": 2}, "point_head": {"output_dim": 4}}


def random_weights(cfg, seed=0):
    """Weights of every tensor VGGT's inference reads, drawn small (the cost does not depend on
    the values); norms and layer scales at 1."""
    g = torch.Generator().manual_seed(seed)
    w = {}

    def put(name, *shape, one=False):
        w[name] = torch.ones(shape) if one else torch.randn(shape, generator=g) * 0.02

    p, dino, agg = cfg["patch_size"], cfg["dino"], cfg["aggregator"]
    c = dino["embed_dim"]
    grid = cfg["img_size"] // p

    def block(prefix, dim, mlp, qk=0):
        for n in ("norm1", "norm2"):
            put(prefix + n + ".weight", dim, one=True)
            put(prefix + n + ".bias", dim)
        put(prefix + "attn.qkv.weight", 3 * dim, dim)
        put(prefix + "attn.qkv.bias", 3 * dim)
        put(prefix + "attn.proj.weight", dim, dim)
        put(prefix + "attn.proj.bias", dim)
        for n in ("ls1.gamma", "ls2.gamma"):
            put(prefix + n, dim, one=True)
        put(prefix + "mlp.fc1.weight", mlp * dim, dim)
        put(prefix + "mlp.fc1.bias", mlp * dim)
        put(prefix + "mlp.fc2.weight", dim, mlp * dim)
        put(prefix + "mlp.fc2.bias", dim)
        if qk:
            for n in ("q_norm", "k_norm"):
                put(prefix + "attn." + n + ".weight", qk, one=True)
                put(prefix + "attn." + n + ".bias", qk)

    e = "aggregator.patch_embed."
    put(e + "patch_embed.proj.weight", c, 3, p, p)
    put(e + "patch_embed.proj.bias", c)
    put(e + "cls_token", 1, 1, c)
    put(e + "pos_embed", 1, 1 + grid * grid, c)
    put(e + "register_tokens", 1, dino["num_register_tokens"], c)
    put(e + "norm.weight", c, one=True)
    put(e + "norm.bias", c)
    for i in range(dino["depth"]):
        block(f"{e}blocks.{i}.", c, dino["mlp_ratio"])
    put("aggregator.camera_token", 1, 2, 1, c)
    put("aggregator.register_token", 1, 2, agg["num_register_tokens"], c)
    for kind in ("frame_blocks", "global_blocks"):
        for i in range(agg["depth"]):
            block(f"aggregator.{kind}.{i}.", c, agg["mlp_ratio"], c // agg["num_heads"])
    ch = cfg["camera_head"]
    d2 = ch["dim_in"]
    for i in range(ch["trunk_depth"]):
        block(f"camera_head.trunk.{i}.", d2, ch["mlp_ratio"])
    for n in ("token_norm", "trunk_norm"):
        put(f"camera_head.{n}.weight", d2, one=True)
        put(f"camera_head.{n}.bias", d2)
    put("camera_head.empty_pose_tokens", 1, 1, 9)
    put("camera_head.embed_pose.weight", d2, 9)
    put("camera_head.embed_pose.bias", d2)
    put("camera_head.poseLN_modulation.1.weight", 3 * d2, d2)
    put("camera_head.poseLN_modulation.1.bias", 3 * d2)
    put("camera_head.pose_branch.fc1.weight", d2 // 2, d2)
    put("camera_head.pose_branch.fc1.bias", d2 // 2)
    put("camera_head.pose_branch.fc2.weight", 9, d2 // 2)
    put("camera_head.pose_branch.fc2.bias", 9)
    f, oc = cfg["dpt_head"]["features"], cfg["dpt_head"]["out_channels"]
    for head in ("depth_head", "point_head"):
        h = head + "."
        put(h + "norm.weight", d2, one=True)
        put(h + "norm.bias", d2)
        for i, o in enumerate(oc):
            put(f"{h}projects.{i}.weight", o, d2, 1, 1)
            put(f"{h}projects.{i}.bias", o)
            put(f"{h}scratch.layer{i + 1}_rn.weight", f, o, 3, 3)
        put(h + "resize_layers.0.weight", oc[0], oc[0], 4, 4)
        put(h + "resize_layers.0.bias", oc[0])
        put(h + "resize_layers.1.weight", oc[1], oc[1], 2, 2)
        put(h + "resize_layers.1.bias", oc[1])
        put(h + "resize_layers.3.weight", oc[3], oc[3], 3, 3)
        put(h + "resize_layers.3.bias", oc[3])
        for r in (1, 2, 3, 4):
            s = f"{h}scratch.refinenet{r}."
            put(s + "out_conv.weight", f, f, 1, 1)
            put(s + "out_conv.bias", f)
            for u in ((2,) if r == 4 else (1, 2)):
                for k in (1, 2):
                    put(f"{s}resConfUnit{u}.conv{k}.weight", f, f, 3, 3)
                    put(f"{s}resConfUnit{u}.conv{k}.bias", f)
        put(h + "scratch.output_conv1.weight", f // 2, f, 3, 3)
        put(h + "scratch.output_conv1.bias", f // 2)
        put(h + "scratch.output_conv2.0.weight", 32, f // 2, 3, 3)
        put(h + "scratch.output_conv2.0.bias", 32)
        k = cfg[head]["output_dim"]
        put(h + "scratch.output_conv2.2.weight", k, 32, 1, 1)
        put(h + "scratch.output_conv2.2.bias", k)
    return w


def rope_2d(t, pos, base):
    """Rotary embedding of t [B, heads, N, d]: its first half turned by the rows of pos [N, 2]
    (y, x), its second half by the columns; pairs (j, j + d/4) within each half."""
    d = t.shape[-1] // 2
    freq = 1.0 / (base ** (torch.arange(0, d, 2, dtype=torch.float32) / d))
    out = []
    for axis, part in enumerate((t[..., :d], t[..., d:])):
        angle = pos[:, axis].to(torch.float32)[:, None] * freq[None, :]
        angle = torch.cat((angle, angle), dim=-1)
        half = torch.cat((-part[..., d // 2:], part[..., :d // 2]), dim=-1)
        out.append(part * angle.cos() + half * angle.sin())
    return torch.cat(out, dim=-1)


def block(x, w, p, heads, eps, qk_norm=False, pos=None, rope_base=100.0):
    """Pre-norm transformer block on x [B, N, C]: attention (optionally q/k-normed and rotated),
    then the MLP, each behind its layer scale."""
    b, n, c = x.shape
    d = c // heads
    h = F.layer_norm(x, (c,), w[p + "norm1.weight"], w[p + "norm1.bias"], eps)
    qkv = F.linear(h, w[p + "attn.qkv.weight"], w[p + "attn.qkv.bias"])
    q, k, v = qkv.view(b, n, 3, heads, d).permute(2, 0, 3, 1, 4)
    if qk_norm:
        q = F.layer_norm(q, (d,), w[p + "attn.q_norm.weight"], w[p + "attn.q_norm.bias"], eps)
        k = F.layer_norm(k, (d,), w[p + "attn.k_norm.weight"], w[p + "attn.k_norm.bias"], eps)
    if pos is not None:
        q, k = rope_2d(q, pos, rope_base), rope_2d(k, pos, rope_base)
    attn = torch.softmax((q * d ** -0.5) @ k.transpose(-2, -1), dim=-1)
    o = (attn @ v).transpose(1, 2).reshape(b, n, c)
    x = x + w[p + "ls1.gamma"] * F.linear(o, w[p + "attn.proj.weight"], w[p + "attn.proj.bias"])
    h = F.layer_norm(x, (c,), w[p + "norm2.weight"], w[p + "norm2.bias"], eps)
    h = F.linear(F.gelu(F.linear(h, w[p + "mlp.fc1.weight"], w[p + "mlp.fc1.bias"])), w[p + "mlp.fc2.weight"],
                 w[p + "mlp.fc2.bias"])
    return x + w[p + "ls2.gamma"] * h


def dino_patch_tokens(w, cfg, images):
    """DINOv2 with registers on normalised images [S, 3, H, W] -> normed patch tokens [S, Np, C]."""
    dino, p = cfg["dino"], cfg["patch_size"]
    e = "aggregator.patch_embed."
    s, _, hh, ww = images.shape
    hp, wp = hh // p, ww // p
    x = F.conv2d(images, w[e + "patch_embed.proj.weight"], w[e + "patch_embed.proj.bias"], stride=p)
    x = x.flatten(2).transpose(1, 2)
    c = x.shape[-1]
    pe = w[e + "pos_embed"]
    grid = int(round(math.sqrt(pe.shape[1] - 1)))
    patch_pe = pe[:, 1:]
    if not (hp * wp == grid * grid and hh == ww):
        g = patch_pe.reshape(1, grid, grid, c).permute(0, 3, 1, 2)
        g = F.interpolate(g, size=(hp, wp), mode="bicubic", antialias=True, align_corners=False)
        patch_pe = g.permute(0, 2, 3, 1).reshape(1, hp * wp, c)
    x = torch.cat((w[e + "cls_token"].expand(s, -1, -1) + pe[:, :1], x + patch_pe), dim=1)
    x = torch.cat((x[:, :1], w[e + "register_tokens"].expand(s, -1, -1), x[:, 1:]), dim=1)
    for i in range(dino["depth"]):
        x = block(x, w, f"{e}blocks.{i}.", dino["num_heads"], dino["layernorm_eps"])
    x = F.layer_norm(x, (c,), w[e + "norm.weight"], w[e + "norm.bias"], dino["layernorm_eps"])
    return x[:, 1 + dino["num_register_tokens"]:]


def aggregator(w, cfg, images):
    """images [S, 3, H, W] in [0, 1] -> {layer: [S, P, 2C]} for the layers the heads read."""
    agg, p = cfg["aggregator"], cfg["patch_size"]
    s, _, hh, ww = images.shape
    hp, wp = hh // p, ww // p
    mean = torch.tensor(MEAN).view(1, 3, 1, 1)
    std = torch.tensor(STD).view(1, 3, 1, 1)
    patches = dino_patch_tokens(w, cfg, (images - mean) / std)
    c = patches.shape[-1]

    def special(name):  # frame 0 takes entry 0, every other frame entry 1
        t = w["aggregator." + name]
        return torch.cat((t[:, 0], t[:, 1].expand(s - 1, -1, -1)), dim=0)

    x = torch.cat((special("camera_token"), special("register_token"), patches), dim=1)
    n_special = 1 + agg["num_register_tokens"]
    rows = torch.arange(hp).repeat_interleave(wp) + 1
    cols = torch.arange(wp).repeat(hp) + 1
    pos = torch.cat((torch.zeros(n_special, 2, dtype=torch.long), torch.stack((rows, cols), dim=1)), dim=0)
    tokens = x.shape[1]
    heads, eps, base = agg["num_heads"], agg["layernorm_eps"], float(agg["rope_freq"])
    out = {}
    for i in range(agg["depth"]):
        x = block(x, w, f"aggregator.frame_blocks.{i}.", heads, eps, True, pos, base)
        f = x
        x = block(x.reshape(1, s * tokens, c), w, f"aggregator.global_blocks.{i}.", heads, eps, True,
                  pos.repeat(s, 1), base).reshape(s, tokens, c)
        out[i] = torch.cat((f, x), dim=-1)
    return out


def camera_head(w, cfg, last):
    """last [S, P, 2C] -> pose encodings [S, 9] of each refinement iteration."""
    ch = cfg["camera_head"]
    d2 = last.shape[-1]
    h = "camera_head."
    c = F.layer_norm(last[:, 0], (d2,), w[h + "token_norm.weight"], w[h + "token_norm.bias"], 1e-5)
    enc, results = None, []
    for it in range(ch["iterations"]):
        src = w[h + "empty_pose_tokens"].reshape(1, 9).expand(c.shape[0], 9) if enc is None else enc
        u = F.linear(src, w[h + "embed_pose.weight"], w[h + "embed_pose.bias"])
        shift, scale, gate = F.linear(F.silu(u), w[h + "poseLN_modulation.1.weight"],
                                      w[h + "poseLN_modulation.1.bias"]).chunk(3, dim=-1)
        x = gate * (F.layer_norm(c, (d2,), None, None, 1e-6) * (1 + scale) + shift) + c
        x = x[None]
        for i in range(ch["trunk_depth"]):
            x = block(x, w, f"{h}trunk.{i}.", ch["num_heads"], 1e-5)
        x = F.layer_norm(x[0], (d2,), w[h + "trunk_norm.weight"], w[h + "trunk_norm.bias"], 1e-5)
        x = F.gelu(F.linear(x, w[h + "pose_branch.fc1.weight"], w[h + "pose_branch.fc1.bias"]))
        delta = F.linear(x, w[h + "pose_branch.fc2.weight"], w[h + "pose_branch.fc2.bias"])
        enc = delta if enc is None else enc + delta
        results.append(torch.cat((enc[:, :7], F.relu(enc[:, 7:])), dim=-1))
    return results


def dpt_position_embedding(x, aspect):
    """x [S, C, h, w] + 0.1 x the sin-cos embedding of its grid (the grid in float32, the rest in
    float64)."""
    _, c, h, w = x.shape
    diag = math.sqrt(aspect * aspect + 1)
    sx, sy = aspect / diag, 1 / diag

    def axis(n, s):
        span = s * (n - 1) / n
        return torch.linspace(-span, span, n, dtype=torch.float32).to(torch.float64)

    q = c // 4
    omega = 1.0 / 100.0 ** (torch.arange(q, dtype=torch.float64) / q)
    px = axis(w, sx)[:, None] * omega[None]  # [w, q]
    py = axis(h, sy)[:, None] * omega[None]  # [h, q]
    emb = torch.cat((px.sin()[None].expand(h, w, q), px.cos()[None].expand(h, w, q),
                     py.sin()[:, None].expand(h, w, q), py.cos()[:, None].expand(h, w, q)), dim=-1)
    return x + 0.1 * emb.to(torch.float32).permute(2, 0, 1)[None]


def dpt_head(w, h, out, image_h, image_w, patch):
    """DPT head `h` ("depth_head." or "point_head.") -> raw output [S, K, H, W]."""
    s = out[DPT_LAYERS[0]].shape[0]
    hp, wp = image_h // patch, image_w // patch
    aspect = image_w / image_h
    conv = lambda x, name, **kw: F.conv2d(x, w[h + name + ".weight"], w.get(h + name + ".bias"), **kw)

    def rcu(x, name):  # the checkpoint's in-place ReLU: the skip adds relu(x)
        x = F.relu(x)
        return x + conv(F.relu(conv(x, name + ".conv1", padding=1)), name + ".conv2", padding=1)

    def fuse(r, a, b=None, size=None):
        x = a if b is None else a + rcu(b, f"scratch.refinenet{r}.resConfUnit1")
        x = rcu(x, f"scratch.refinenet{r}.resConfUnit2")
        if size is None:
            x = F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=True)
        else:
            x = F.interpolate(x, size=size, mode="bilinear", align_corners=True)
        return conv(x, f"scratch.refinenet{r}.out_conv")

    feats = []
    for level, layer in enumerate(DPT_LAYERS):
        z = out[layer][:, -hp * wp:]
        z = F.layer_norm(z, (z.shape[-1],), w[h + "norm.weight"], w[h + "norm.bias"], 1e-5)
        z = z.transpose(1, 2).reshape(s, -1, hp, wp)
        x = dpt_position_embedding(conv(z, f"projects.{level}"), aspect)
        if level < 2:
            k = 4 if level == 0 else 2
            x = F.conv_transpose2d(x, w[f"{h}resize_layers.{level}.weight"], w[f"{h}resize_layers.{level}.bias"],
                                   stride=k)
        elif level == 3:
            x = conv(x, "resize_layers.3", stride=2, padding=1)
        feats.append(conv(x, f"scratch.layer{level + 1}_rn", padding=1))
    o = fuse(4, feats[3], size=feats[2].shape[2:])
    o = fuse(3, o, feats[2], size=feats[1].shape[2:])
    o = fuse(2, o, feats[1], size=feats[0].shape[2:])
    o = fuse(1, o, feats[0])
    o = conv(o, "scratch.output_conv1", padding=1)
    o = F.interpolate(o, size=(image_h, image_w), mode="bilinear", align_corners=True)
    o = dpt_position_embedding(o, aspect)
    o = F.relu(conv(o, "scratch.output_conv2.0", padding=1))
    return conv(o, "scratch.output_conv2.2")


def forward(w, cfg, images):
    """images [S, 3, H, W] in [0, 1] -> the official model's outputs (no track head), batch dim
    dropped: pose_enc_iter*, pose_enc, depth, depth_conf, world_points, world_points_conf."""
    s, _, image_h, image_w = images.shape
    out = aggregator(w, cfg, images)
    result = {}
    poses = camera_head(w, cfg, out[cfg["aggregator"]["depth"] - 1])
    for i, p in enumerate(poses):
        result[f"pose_enc_iter{i}"] = p
    result["pose_enc"] = poses[-1]
    depth = dpt_head(w, "depth_head.", out, image_h, image_w, cfg["patch_size"]).permute(0, 2, 3, 1)
    result["depth"] = depth[..., :1].exp()
    result["depth_conf"] = 1 + depth[..., 1].exp()
    points = dpt_head(w, "point_head.", out, image_h, image_w, cfg["patch_size"]).permute(0, 2, 3, 1)
    v = points[..., :3]
    result["world_points"] = v.sign() * torch.expm1(v.abs())
    result["world_points_conf"] = 1 + points[..., 3].exp()
    result["agg"] = out
    return result


def check(fixture_dir, name="vggt_tiny", tolerance=1e-4):
    """Runs the port on a parity fixture's dense run; returns [(key, max|ours - ref| / max|ref|)],
    every one of which should be at most `tolerance` (the fixtures' float32 bound)."""
    with open(f"{fixture_dir}/{name}.json") as f:
        cfg = json.load(f)
    w = read_safetensors(f"{fixture_dir}/{name}.safetensors")
    ref = read_safetensors(f"{fixture_dir}/{name}_expected.safetensors")
    with torch.no_grad():
        got = forward(w, cfg, ref["inputs/images"][0])
    rows = []
    for key in ("pose_enc_iter0", "pose_enc", "depth", "depth_conf", "world_points", "world_points_conf"):
        r = ref["dense/" + key][0]
        rows.append((key, float((got[key] - r).abs().max() / r.abs().max())))
    for layer in (0, 2, 9, 23):
        r = ref[f"dense/agg_{layer:02d}"][0]
        rows.append((f"agg_{layer:02d}", float((got["agg"][layer] - r).abs().max() / r.abs().max())))
    return rows
