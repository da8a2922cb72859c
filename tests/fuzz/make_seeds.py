#!/usr/bin/env python3
"""Writes the seed corpora that make_seeds.cc cannot: COLMAP binary, .spz,
compressed PLY (their layouts as formats/src/*.cc and the tests build them)
and the Scaffold-GS inputs, cut from the committed test fixtures
(tests/fixtures/scaffold_gs, made by tools/make_scaffold_fixtures.py).

    python3 tests/fuzz/make_seeds.py tests/fuzz/corpus
"""
import gzip
import os
import shutil
import struct
import subprocess
import sys
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FIXTURES = os.path.join(ROOT, "tests", "fixtures", "scaffold_gs")


def write(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data)


def colmap_binary(out):
    # cameras: count, then camera_id u32, model_id i32 (1 PINHOLE), width u64, height u64, params f64[4].
    cameras = struct.pack("<Q", 1) + struct.pack("<IiQQ4d", 1, 1, 8, 6, 7.0, 7.0, 4.0, 3.0)
    # images: image_id, qvec, tvec, camera_id, name NUL, num_points2D, (x, y, point3D_id)[].
    images = struct.pack("<Q", 2)
    for i in range(2):
        images += struct.pack("<I4d3dI", i + 1, 1, 0, 0, 0, 0.1 * i, 0, 1, 1) + b"frame_%d.png\0" % i
        images += struct.pack("<Q", 1) + struct.pack("<ddq", 1.5, 2.5, 1)
    # points3D: point3D_id u64, xyz f64[3], rgb u8[3], error f64, track_length, (image_id, point2D_idx)[].
    points = struct.pack("<Q", 1) + struct.pack("<Q3d3Bd", 1, 0, 0, 2, 255, 128, 0, 0.5)
    points += struct.pack("<Q", 2) + struct.pack("<IIII", 1, 0, 2, 0)
    sep = b"|COLMAP|"
    write(os.path.join(out, "colmap_binary", "model.bin"), cameras + sep + images + sep + points)
    write(os.path.join(out, "colmap_binary", "no_points.bin"), cameras + sep + images)


def spz_arrays(n, sh_degree, version):
    positions = b"".join(struct.pack("<i", (i * 300) & 0xFFFFFF)[:3] * 3 for i in range(n))
    alphas = bytes(100 + 40 * i for i in range(n))
    colors = bytes((10 * i + c) % 256 for i in range(n) for c in range(3))
    scales = bytes(80 + c for i in range(n) for c in range(3))
    if version == 2:
        rotations = bytes([127, 127, 127]) * n
    else:
        rotations = struct.pack("<I", 3 << 30) * n  # largest component w, the rest 0
    k = (sh_degree + 1) ** 2 - 1
    sh = bytes(128 for _ in range(n * k * 3))
    return [positions, alphas, colors, scales, rotations, sh]


def spz_header(version, n, sh_degree):
    return struct.pack("<IIIBBBB", 0x5053474E, version, n, sh_degree, 12, 0, 0)


def spz(out):
    for version, degree in [(2, 0), (3, 1)]:
        arrays = spz_arrays(3, degree, version)
        data = spz_header(version, 3, degree) + b"".join(arrays)
        write(os.path.join(out, "spz", "v%d_sh%d.spz" % (version, degree)), gzip.compress(data, mtime=0))
    # Version 4: 32-byte header, table of contents, one zstd frame per non-empty array.
    if shutil.which("zstd"):
        arrays = [a for a in spz_arrays(3, 1, 4) if a]
        frames = [subprocess.run(["zstd", "-q", "-c"], input=a, check=True, capture_output=True).stdout
                  for a in arrays]
        header = spz_header(4, 3, 1)[:15] + bytes([len(frames)]) + struct.pack("<I", 32) + bytes(12)
        toc = b"".join(struct.pack("<QQ", len(f), len(a)) for f, a in zip(frames, arrays))
        write(os.path.join(out, "spz", "v4_sh1.spz"), header + toc + b"".join(frames))


def compressed_ply(out):
    names = ["min_x", "min_y", "min_z", "max_x", "max_y", "max_z", "min_scale_x", "min_scale_y",
             "min_scale_z", "max_scale_x", "max_scale_y", "max_scale_z", "min_r", "min_g", "min_b",
             "max_r", "max_g", "max_b"]
    for colours, sh in [(False, False), (True, True)]:
        chunk_names = names if colours else names[:12]
        n = 3
        header = "ply\nformat binary_little_endian 1.0\nelement chunk 1\n"
        header += "".join("property float %s\n" % name for name in chunk_names)
        header += "element vertex %d\n" % n
        header += "".join("property uint %s\n" % name for name in
                          ["packed_position", "packed_rotation", "packed_scale", "packed_color"])
        if sh:
            header += "element sh %d\n" % n + "".join("property uchar f_rest_%d\n" % i for i in range(9))
        header += "end_header\n"
        bounds = [-1, -1, -1, 1, 1, 1, -5, -5, -5, -1, -1, -1, 0, 0, 0, 1, 1, 1][:len(chunk_names)]
        body = struct.pack("<%df" % len(bounds), *bounds)
        for i in range(n):
            body += struct.pack("<IIII", 0x12345678 * (i + 1) & 0xFFFFFFFF, 0x40000000, 0x00100401 * (i + 1),
                                0x80808080 + i)
        if sh:
            body += bytes(128 + i for i in range(9)) * n
        write(os.path.join(out, "ply_compressed", "chunk%d.compressed.ply" % len(chunk_names)),
              header.encode() + body)


def scaffold(out):
    default = os.path.join(FIXTURES, "default")
    it7000 = os.path.join(default, "point_cloud", "iteration_7000")
    for case in ["default", "full", "unite"]:
        shutil.copy(os.path.join(FIXTURES, case, "cfg_args"), os.path.join(out, "cfg_args", case))
    shutil.copy(os.path.join(it7000, "point_cloud.ply"), os.path.join(out, "scaffold_ply", "point_cloud.ply"))
    for name in ["opacity_mlp.pt", "cov_mlp.pt"]:
        with zipfile.ZipFile(os.path.join(it7000, name)) as z:
            entry = [e for e in z.namelist() if e.endswith("/data.pkl")][0]
            write(os.path.join(out, "pickle", name.replace(".pt", ".pkl")), z.read(entry))
    unite = os.path.join(FIXTURES, "unite", "point_cloud", "iteration_7000", "checkpoints.pth")
    shutil.copy(unite, os.path.join(out, "torch_unite", "checkpoints.pth"))
    with zipfile.ZipFile(unite) as z:
        entry = [e for e in z.namelist() if e.endswith("/data.pkl")][0]
        write(os.path.join(out, "pickle", "checkpoints.pkl"), z.read(entry))


def main():
    out = sys.argv[1]
    for target in ["cfg_args", "scaffold_ply", "pickle", "torch_unite"]:
        os.makedirs(os.path.join(out, target), exist_ok=True)
    colmap_binary(out)
    spz(out)
    compressed_ply(out)
    scaffold(out)


if __name__ == "__main__":
    main()
