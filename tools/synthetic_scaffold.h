// A synthetic Scaffold-GS model of realistic size for the benches: anchors on
// a voxel grid over an explicit cloud's means (the reference's
// voxelize_sample), each anchor's k offsets reproducing the spread of its
// cell's Gaussians, MLPs with PyTorch's default initialisation, and the
// opacity biases set for a chosen kept fraction.
#pragma once

#include <cstdint>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/scaffold_gs.h"

namespace ugs::tools {

// Anchors at the occupied cells of a voxel grid over the cloud's means
// (F = 32, k = 10 defaults), offsets in units of the voxel from each cell's
// Gaussians (cycled, jittered where reused), base size twice the cell's mean
// Gaussian scale.
ScaffoldGsModel VoxelisedScaffoldModel(const GaussianCloud& cloud, double voxel, uint64_t seed);

// Moves each offset's opacity bias so that about `fraction` of the neural
// Gaussians of the views' visible anchors are kept.
void CalibrateKeptFraction(ScaffoldGsModel* model, const std::vector<PosedImage>& views, double fraction);

}  // namespace ugs::tools
