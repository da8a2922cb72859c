// The Gaussians of a map in either of the two representations the toolchain
// reads: an explicit cloud (3DGS PLY, compressed PLY, .spz) or a Scaffold-GS
// model whose neural Gaussians are decoded per view. Consumers that only
// render take the per-view Gaussians through ugs/render/view_gaussians.h and
// never branch on the kind; those whose work differs by kind (the Fisher
// parameters, inspect, export) use std::get_if.
#pragma once

#include <cstddef>
#include <string>
#include <variant>

#include "ugs/formats/gaussians.h"
#include "ugs/formats/scaffold_gs.h"

namespace ugs {

using SplatModel = std::variant<GaussianCloud, ScaffoldGsModel>;

enum class SplatModelKind { kGaussians, kScaffoldGs };

SplatModelKind KindOf(const SplatModel& model);
// Stable ids, part of the map file and inspect contracts: "gaussians", "scaffold-gs".
const char* SplatModelKindName(SplatModelKind kind);

// What per-element arrays (baked uncertainty, information) are indexed by:
// the Gaussians, or the neural Gaussians a * k + j of a Scaffold-GS model.
std::size_t NumElements(const SplatModel& model);

// The model's own Validate(): empty when consistent.
std::string ValidateSplatModel(const SplatModel& model);
std::size_t ByteSize(const SplatModel& model);

// A few words for people: "213000 Gaussians (SH degree 0)" or "12345
// Scaffold-GS anchors x 10 offsets".
std::string DescribeSplatModel(const SplatModel& model);

}  // namespace ugs
