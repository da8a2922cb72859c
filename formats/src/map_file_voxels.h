// Voxel edges of the map file's two grids, chosen from the spacing of the
// points they hold (Gaussian means, or a Scaffold-GS map's anchors and
// neural-Gaussian centres). Internal to ugs_formats_map.
#pragma once

#include <string>
#include <vector>

namespace ugs::map_internal {

// Index coordinates stay well inside int32 (OpenVDB's Coord).
inline constexpr double kMaxIndexCoordinate = 1 << 30;

double MaxAbsCoordinate(const std::vector<float>& points);

struct VoxelSizes {
  double field;   // the uncertainty field's voxel edge
  double points;  // the point grid's: a power of two (exact index <-> world scaling)
};

// The field's voxel: requested_field when positive, else twice the typical
// spacing of field_points. The point grid's: a power of two near eight times
// the typical spacing of grid_points, at most 1 where the coordinates allow
// (scaling up never loses bits; scaling down could, for subnormal
// coordinates). Throws FormatError(label, "voxel_size", ...) for a requested
// size that would overflow the indices.
VoxelSizes ChooseVoxelSizes(const std::string& label, const std::vector<float>& grid_points,
                            const std::vector<float>& field_points, double requested_field);

}  // namespace ugs::map_internal
