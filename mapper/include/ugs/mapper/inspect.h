// `ugs-map inspect`: a JSON summary of a splat file. The keys are a contract
// (docs/cli.md): scripts read them, so add keys, never rename or drop them.
#pragma once

#include <string>
#include <vector>

#include "ugs/formats/gaussians.h"

namespace ugs {

// The percentiles every distribution in the summary reports, in percent.
inline constexpr double kInspectPercentiles[] = {1, 5, 25, 50, 75, 95, 99};

// JSON object text (2-space indent, keys in contract order): file, format,
// count, sh_degree, bounds {min, max, p1, p99}, opacity, scale_max,
// scale_min (each {p1 p5 p25 p50 p75 p95 p99} of activated values),
// file_size_bytes, memory_bytes. A baked map file (format "ugs-map") adds
// format_version, uncertainty {p1..p99}, uncertainty_histogram {zeros,
// edges, counts} (decade bins), information {p1..p99}, field {voxel_size,
// active_voxels, background} and provenance {...}. Throws FormatError if the
// file is unreadable.
std::string InspectSplatFile(const std::string& path);

// The part that depends on the cloud alone: count, sh_degree, bounds,
// opacity, scale_max, scale_min, memory_bytes. Distributions of an empty
// cloud are null.
std::string InspectGaussianCloud(const GaussianCloud& cloud);

// The p-th percentile (p in [0, 100]) with linear interpolation between the
// closest ranks (numpy's default): rank (n - 1) p / 100. values need not be
// sorted. NaN when empty.
double Percentile(std::vector<double> values, double p);

}  // namespace ugs
