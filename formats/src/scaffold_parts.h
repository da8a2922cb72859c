// The two halves of a Scaffold-GS iteration folder, read into a
// ScaffoldGsModel whose config is already set (scaffold_checkpoint.cc holds the
// folder logic). Internal to ugs_formats_scaffold.
#pragma once

#include <string>
#include <vector>

#include "ugs/formats/scaffold_gs.h"

namespace ugs::scaffold {

// point_cloud.ply: anchors, offsets, features, scalings, rotations and opacity
// logits. Properties are grouped by prefix and ordered by numeric suffix, as
// the reference's load_ply_sparse_gaussian does; the group sizes must match
// model->config.
void ReadAnchorPly(const std::string& path, ScaffoldGsModel* model);

// The TorchScript MLP files of mode 'split' in folder. Appends each file read
// to files.
void ReadSplitMlps(const std::string& folder, ScaffoldGsModel* model, std::vector<std::string>* files);

// checkpoints.pth of mode 'unite'.
void ReadUniteMlps(const std::string& path, ScaffoldGsModel* model);

}  // namespace ugs::scaffold
