// `ugs-map inspect`: a JSON summary of any map (ugs/formats/map_source.h:
// map file, splat file, Scaffold-GS folder). The keys are a contract
// (docs/cli.md): scripts read them, so add keys, never rename or drop them.
#pragma once

#include <string>
#include <vector>

#include "ugs/formats/gaussians.h"
#include "ugs/formats/scaffold_gs.h"

namespace ugs {

// The percentiles every distribution in the summary reports, in percent.
inline constexpr double kInspectPercentiles[] = {1, 5, 25, 50, 75, 95, 99};

struct InspectOptions {
  int scaffold_iteration = -1;  // Scaffold-GS folders: point_cloud/iteration_N; -1: the highest
  // Scaffold-GS maps: also measure the kept fraction (neural Gaussians with
  // opacity > 0) at these views (transforms.json or COLMAP model).
  std::string cameras_path;
};

// JSON object text (2-space indent, keys in contract order): file, format,
// model, then for explicit Gaussians count, sh_degree, bounds {min, max, p1,
// p99}, opacity, scale_max, scale_min (each {p1 p5 p25 p50 p75 p95 p99} of
// activated values); for Scaffold-GS models anchors, offsets_per_anchor,
// neural_gaussians, config {...}, mlps {name: {input, hidden, output,
// activation}}, bounds (of the anchors), offset_scale, neural_scale (the
// largest of exp(scaling[0:3]) and of exp(scaling[3:6]) per anchor),
// offset_length (|offset * exp(scaling[0:3])| per neural Gaussian),
// appearance_embeddings, kept_fraction {source, mean, min, max} or null;
// then file_size_bytes, memory_bytes. A map file (format "ugs-map") adds
// format_version, uncertainty {p1..p99}, uncertainty_histogram {zeros,
// edges, counts} (decade bins), information {p1..p99}, field {voxel_size,
// active_voxels, background}, provenance {...} and retrieval {recipe,
// source, views, num_words, feature_dim, working_width, bytes}; uncertainty,
// information and retrieval are null when not stored. Throws FormatError if the input is
// unreadable.
std::string InspectMap(const std::string& path, const InspectOptions& options = {});

// The part that depends on the cloud alone: count, sh_degree, bounds,
// opacity, scale_max, scale_min, memory_bytes. Distributions of an empty
// cloud are null.
std::string InspectGaussianCloud(const GaussianCloud& cloud);

// The p-th percentile (p in [0, 100]) with linear interpolation between the
// closest ranks (numpy's default): rank (n - 1) p / 100. values need not be
// sorted. NaN when empty.
double Percentile(std::vector<double> values, double p);

}  // namespace ugs
