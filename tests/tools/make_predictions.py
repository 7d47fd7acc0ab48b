#!/usr/bin/env python3
"""Oracle predictions for the `gth-sfm import` tests, written by NumPy itself.

A synthetic scene with known geometry (cameras on a ring looking at a textured ball inside a
larger sphere, so that every ray hits a surface) is rendered at the network resolution the
official loaders would give, exactly as the networks' outputs would describe it, and saved in
the official code's array names. The truth (the cameras in ORIGINAL image pixels, COLMAP's
convention, and cam_from_world) goes to truth.json. The preprocessing geometry here is written
from the loaders' definitions (vggt/utils/load_fn.py, pi3/utils/basic.py as the specs state
them), independently of the C++ code under test.

  make_predictions.py OUT_DIR CASE [VARIANT]

CASE: vggt_raw_crop, vggt_demo_pad, vggt_demo_mixed, pi3_resize, vggt_safetensors; vggt_ring_N
(N frames of 640x480, raw outputs, crop mode: for timing an import).
VARIANT (bad input): frames, images, size, missing, dtype, nan, inf, swapped.
"""
import json
import math
import os
import struct
import sys

import numpy as np

PATCH = 14


def py_round(x):
    return int(round(x))  # Python's round: halves to even, as the official loaders


def vggt_layout(sizes, mode, target=518):
    """Per image: original px per network px (sx, sy), the map x = (u - left) sx,
    y = (v - top) sy between network and original pixels (continuous, pixel centres at +0.5), and
    the content box (left, top, width, height) in the network input; and the tensor size."""
    out = []
    for w, h in sizes:
        if mode == "crop":
            nw = target
            nh = py_round(h * (nw / w) / PATCH) * PATCH
            crop_top = (nh - target) // 2 if nh > target else 0
            g = dict(nw=nw, nh=nh, crop=crop_top, cl=0, ct=0, cw=nw, ch=min(nh, target), tw=nw, th=min(nh, target))
        else:
            if w >= h:
                nw = target
                nh = py_round(h * (nw / w) / PATCH) * PATCH
            else:
                nh = target
                nw = py_round(w * (nh / h) / PATCH) * PATCH
            g = dict(nw=nw, nh=nh, crop=0, cl=(target - nw) // 2, ct=(target - nh) // 2, cw=nw, ch=nh, tw=target, th=target)
        g.update(sx=w / nw, sy=h / nh)
        out.append(g)
    tw = max(g["tw"] for g in out)
    th = max(g["th"] for g in out)
    for g in out:  # a batch of several shapes: each padded, centred, to the largest
        g["cl"] += (tw - g["tw"]) // 2
        g["ct"] += (th - g["th"]) // 2
        g.update(left=g["cl"], top=g["ct"] - g["crop"], content=(g["cl"], g["ct"], g["cw"], g["ch"]))
    return out, tw, th


def pi3_layout(sizes):
    w0, h0 = sizes[0]
    limit = 255000
    s = math.sqrt(limit / (w0 * h0))
    k = py_round(w0 * s / PATCH)
    m = py_round(h0 * s / PATCH)
    while (PATCH * k) * (PATCH * m) > limit:
        if k / m > w0 / h0:
            k -= 1
        else:
            m -= 1
    W, H = PATCH * max(1, k), PATCH * max(1, m)
    out = [dict(sx=w / W, sy=h / H, left=0, top=0, content=(0, 0, W, H)) for w, h in sizes]
    return out, W, H


def look_at(centre, target, up):
    z = target - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, up)  # OpenCV axes: x right, y down, z forward
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z])  # rows: camera axes in world coordinates
    return r, -r @ centre


def ray_sphere(origin, dirs, radius):
    """Smallest positive t with |origin + t d| = radius (inf where none)."""
    b = dirs @ origin
    a = np.einsum("ij,ij->i", dirs, dirs)
    c = origin @ origin - radius * radius
    disc = b * b - a * c
    t = np.full(len(dirs), np.inf)
    ok = disc >= 0
    sq = np.sqrt(np.where(ok, disc, 0))
    t1 = (-b - sq) / a
    t2 = (-b + sq) / a
    t = np.where(ok & (t1 > 1e-9), t1, np.where(ok & (t2 > 1e-9), t2, np.inf))
    return t


BALL, SKY = 1.0, 8.0


def render(r, t, fx, fy, cx, cy, W, H):
    """Depth (z) and camera / world points of every network pixel (integer indices u, v: the
    pixel-index convention of the networks' intrinsics)."""
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    d_cam = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], -1).reshape(-1, 3)
    centre = -r.T @ t
    d_world = d_cam @ r  # R^T d for each row
    t_hit = np.minimum(ray_sphere(centre, d_world, BALL), ray_sphere(centre, d_world, SKY))
    local = d_cam * t_hit[:, None]
    world = centre + d_world * t_hit[:, None]
    return t_hit.reshape(H, W), local.reshape(H, W, 3), world.reshape(H, W, 3)


def quaternion_xyzw(r):
    """Unit quaternion (x, y, z, w) of a rotation matrix, from its largest diagonal term."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        w = math.sqrt(1 + tr) / 2
        return [(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w), w]
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    qi = math.sqrt(1 + r[i, i] - r[j, j] - r[k, k]) / 2
    q = [0.0, 0.0, 0.0, (r[k, j] - r[j, k]) / (4 * qi)]
    q[i] = qi
    q[j] = (r[j, i] + r[i, j]) / (4 * qi)
    q[k] = (r[k, i] + r[i, k]) / (4 * qi)
    return q


def write_bmp(path, img):
    """24-bit uncompressed BMP (img: H x W x 3 uint8, RGB)."""
    h, w, _ = img.shape
    row = (w * 3 + 3) // 4 * 4
    data = bytearray()
    for y in range(h - 1, -1, -1):
        line = img[y, :, ::-1].tobytes()
        data += line + b"\0" * (row - len(line))
    header = b"BM" + struct.pack("<IHHI", 54 + len(data), 0, 0, 54)
    info = struct.pack("<IiiHHIIiiII", 40, w, h, 1, 24, 0, len(data), 2835, 2835, 0, 0)
    with open(path, "wb") as f:
        f.write(header + info + data)


def write_safetensors(path, arrays):
    """The safetensors container by its definition: u64 header length, JSON header, data."""
    names = {np.dtype("float32"): "F32", np.dtype("float16"): "F16", np.dtype("float64"): "F64",
             np.dtype("int32"): "I32"}
    header, blobs, offset = {}, [], 0
    for k, a in arrays.items():
        b = np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<")).tobytes()
        header[k] = {"dtype": names[a.dtype], "shape": list(a.shape), "data_offsets": [offset, offset + len(b)]}
        blobs.append(b)
        offset += len(b)
    text = json.dumps(header).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)) + text + b"".join(blobs))


CASES = {
    # network, array form, loader mode, original sizes, container
    "vggt_raw_crop": ("vggt", "raw", "crop", [(640, 480), (500, 500), (800, 600), (640, 480)], "savez"),
    "vggt_demo_pad": ("vggt", "demo", "pad", [(640, 480), (800, 600), (700, 420)], "savez_compressed"),
    "vggt_demo_mixed": ("vggt", "demo", "pad", [(480, 640), (640, 480), (600, 600)], "savez"),
    "pi3_resize": ("pi3", "pi3", "resize", [(640, 480), (640, 480), (800, 600), (640, 480)], "savez_compressed"),
    "vggt_safetensors": ("vggt", "raw_batch", "crop", [(640, 480), (1024, 768), (640, 480)], "safetensors"),
}


def main():
    out, case = sys.argv[1], sys.argv[2]
    variant = sys.argv[3] if len(sys.argv) > 3 else ""
    if case.startswith("vggt_ring_"):
        network, form, mode, sizes, container = "vggt", "raw", "crop", [(640, 480)] * int(case[10:]), "savez"
    else:
        network, form, mode, sizes, container = CASES[case]
    rng = np.random.default_rng(7)
    layout, W, H = pi3_layout(sizes) if mode == "resize" else vggt_layout(sizes, mode)
    os.makedirs(os.path.join(out, "images"), exist_ok=True)
    s = len(sizes)
    maps = {k: [] for k in ["depth", "conf", "local", "world", "input"]}
    cams, truth = [], []
    for i, ((w, h), g) in enumerate(zip(sizes, layout)):
        ang = 2 * math.pi * i / s + 0.3
        centre = np.array([3.0 * math.cos(ang), 0.4 * math.sin(3 * ang), 3.0 * math.sin(ang)])
        r, t = look_at(centre, np.array([0.1, -0.05, 0.0]) + 0.2 * rng.standard_normal(3), np.array([0.0, -1.0, 0.0]))
        sx, sy, left, top = g["sx"], g["sy"], g["left"], g["top"]
        if form in ("raw", "raw_batch"):
            # VGGT's pose encoding: principal point at the network image's centre (W/2, H/2).
            fov_w, fov_h = 1.0 + 0.1 * (i % 5), 0.8 + 0.05 * (i % 5)
            fx_n, fy_n = (W / 2) / math.tan(fov_w / 2), (H / 2) / math.tan(fov_h / 2)
            cx_n, cy_n = W / 2, H / 2
            cams.append((r, t, fov_h, fov_w))
        elif form == "pi3":
            # Pi3's intrinsics are fitted with the principal point at the centre of the pixel grid.
            fx_n = fy_n = 0.9 * W + 10 * i
            cx_n, cy_n = (W - 1) / 2, (H - 1) / 2
            cams.append((r, t))
        else:
            # The demo's intrinsic matrix may hold any pinhole: the truth is chosen in original
            # pixels (off-centre), the network's camera follows from the loader's geometry.
            fx_o, fy_o = 1.1 * w + 20 * i, 1.1 * w + 20 * i + 3
            cx_o, cy_o = w / 2 + 7.25, h / 2 - 4.5
            fx_n, fy_n = fx_o / sx, fy_o / sy
            cx_n, cy_n = cx_o / sx + left - 0.5, cy_o / sy + top - 0.5
            cams.append((r, t, fx_n, fy_n, cx_n, cy_n))
        # The same camera in ORIGINAL pixels (COLMAP convention: pixel centres at +0.5).
        truth.append({"name": "frame_%02d.bmp" % i, "width": w, "height": h,
                      "fx": fx_n * sx, "fy": fy_n * sy,
                      "cx": (cx_n + 0.5 - left) * sx, "cy": (cy_n + 0.5 - top) * sy,
                      "R": r.tolist(), "t": t.tolist()})
        depth, local, world = render(r, t, fx_n, fy_n, cx_n, cy_n, W, H)
        # Padding (white in the network input): finite values the networks would put there.
        cl, ct, cw, ch = g["content"]
        pad = np.ones((H, W), bool)
        pad[ct:ct + ch, cl:cl + cw] = False
        conf = np.where(pad, 1.0, 2.0 + rng.random((H, W)))
        depth[pad] = 1.0
        local[pad] = [0.0, 0.0, 1.0]
        world[pad] = centre
        for k, v in zip(["depth", "conf", "local", "world"], [depth, conf, local, world]):
            maps[k].append(v)
        # A grey texture (the viewer test tells cameras from points by colour), fine detail on a
        # shading that differs from frame to frame (the check of the order sees 8 x 8 blocks).
        yy, xx = np.mgrid[0:h, 0:w]
        shade = 45 * np.sin(2 * math.pi * (xx / w + yy / (2 * h)) + 1.7 * i)
        grey = np.clip(128 + shade + 35 * np.sin(xx / 7.0 + i) * np.cos(yy / 5.0), 0, 255).astype(np.uint8)
        write_bmp(os.path.join(out, "images", truth[-1]["name"]), np.stack([grey] * 3, -1))
        # The network input VGGT's outputs carry: the original sampled at each content pixel's
        # centre (nearest pixel), white padding.
        u, v = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
        xs = np.clip(((u - left) * sx).astype(int), 0, w - 1)
        ys = np.clip(((v - top) * sy).astype(int), 0, h - 1)
        net = np.where(pad, 1.0, grey[ys, xs] / 255.0)
        maps.setdefault("input", []).append(np.stack([net] * 3))
    st = {k: np.stack(v).astype(np.float32) for k, v in maps.items()}
    if variant == "size":  # maps of a size no preprocessing of these images gives
        st = {k: np.ascontiguousarray(v[:, :, :-14]) for k, v in st.items()}
    if network == "pi3":
        poses = []
        for r, t in cams:
            m = np.eye(4)
            m[:3, :3] = r.T
            m[:3, 3] = -r.T @ t
            poses.append(m)
        conf_logit = np.where(st["conf"] > 1.5, 4.0, -4.0).astype(np.float32)
        arrays = {"points": st["world"], "local_points": st["local"], "conf": conf_logit[..., None],
                  "camera_poses": np.stack(poses).astype(np.float32)}
    else:
        arrays = {"depth": st["depth"][..., None], "depth_conf": st["conf"], "world_points": st["world"],
                  "world_points_conf": st["conf"]}
        if form in ("raw", "raw_batch"):
            enc = []
            for r, t, fov_h, fov_w in cams:
                enc.append(list(t) + quaternion_xyzw(r) + [fov_h, fov_w])
            arrays["pose_enc"] = np.array(enc, np.float32)
        else:
            ext = np.stack([np.hstack([r, t[:, None]]) for r, t, *_ in cams]).astype(np.float32)
            ks = np.stack([np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]]) for _, _, fx, fy, cx, cy in cams])
            arrays["extrinsic"] = ext
            arrays["intrinsic"] = ks.astype(np.float32)
            arrays["images"] = st["input"]  # the outputs carry the network input too
    first = "points" if network == "pi3" else "depth"
    conf_key = "conf" if network == "pi3" else "depth_conf"
    if variant == "frames":
        arrays[conf_key] = np.ascontiguousarray(arrays[conf_key][:-1])
    elif variant == "images":
        os.remove(os.path.join(out, "images", truth[-1]["name"]))
    elif variant == "swapped":  # two files swapped: the folder's order is not the predictions'
        a, b = [os.path.join(out, "images", truth[k]["name"]) for k in (0, 1)]
        os.rename(a, a + ".tmp")
        os.rename(b, a)
        os.rename(a + ".tmp", b)
    elif variant == "missing":
        del arrays[conf_key]
    elif variant == "dtype":
        arrays[first] = arrays[first].astype(np.int32)
    elif variant == "nan":
        arrays[first].reshape(-1)[1000] = np.nan
    elif variant == "inf":
        key = "camera_poses" if network == "pi3" else ("pose_enc" if "pose_enc" in arrays else "extrinsic")
        arrays[key].reshape(-1)[2] = np.inf
    if network == "pi3" or form == "raw_batch":  # as the model returns them: a batch axis of 1
        arrays = {k: v[None] for k, v in arrays.items()}
    if container == "safetensors":
        write_safetensors(os.path.join(out, "predictions.safetensors"), arrays)
    else:
        getattr(np, container)(os.path.join(out, "predictions.npz"), **arrays)
    with open(os.path.join(out, "truth.json"), "w") as f:
        json.dump({"case": case, "network_size": [W, H], "ball": BALL, "sky": SKY, "cameras": truth}, f)


if __name__ == "__main__":
    main()
