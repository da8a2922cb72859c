// Readers and writers of Gaussian-splat files. Every reader validates what it
// reads and throws ugs::FormatError naming file, element/field and value; no
// allocation is sized by a count before the count has been checked against
// the file size.
#pragma once

#include <string>

#include "ugs/formats/gaussians.h"

namespace ugs {

enum class SplatFormat {
  kInriaPly,       // vanilla 3DGS PLY (INRIA and gsplat variants)
  kCompressedPly,  // PlayCanvas / SuperSplat compressed PLY
  kSpz,            // Niantic .spz (versions 2-3: gzip; 4: zstd streams)
};

// Stable machine-readable ids ("3dgs-ply", "compressed-ply", "spz"): part of
// the `ugs-map inspect` JSON contract.
const char* SplatFormatName(SplatFormat format);

// Sniffs the format from the file's first bytes (PLY header element names,
// gzip magic), not from its extension. Throws FormatError if unknown.
SplatFormat DetectSplatFormat(const std::string& path);

// Reads any supported splat file into raw (pre-activation) parameters.
// format_out, if given, receives the detected format.
GaussianCloud ReadSplatFile(const std::string& path, SplatFormat* format_out = nullptr);

// Vanilla 3DGS PLY: binary little-endian or big-endian (ASCII too), any
// property order, with or without normals, SH degree 0..3 (f_rest_* count
// 0, 9, 24, 45).
GaussianCloud ReadInriaPly(const std::string& path);
// Writes binary little-endian INRIA layout: x y z nx ny nz f_dc_0..2 f_rest_*
// opacity scale_0..2 rot_0..3 (normals zero), as the INRIA code does.
void WriteInriaPly(const std::string& path, const GaussianCloud& cloud);

GaussianCloud ReadCompressedPly(const std::string& path);
GaussianCloud ReadSpz(const std::string& path);

}  // namespace ugs
