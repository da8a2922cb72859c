// Reads a Scaffold-GS checkpoint folder, as the reference implementation's
// train.py writes it, into a ScaffoldGsModel, without libtorch:
//   <folder>/cfg_args                                  Namespace(...) repr: feat_dim, n_offsets, ...
//   <folder>/point_cloud/iteration_<N>/point_cloud.ply one vertex per anchor
//   <folder>/point_cloud/iteration_<N>/opacity_mlp.pt, cov_mlp.pt, color_mlp.pt
//                                      [feature_bank_mlp.pt] [embedding_appearance.pt]
//       (TorchScript archives, save_mlp_checkpoints(mode='split'), the default), or
//   <folder>/point_cloud/iteration_<N>/checkpoints.pth (mode='unite': one torch.save
//       of the state dicts).
// ../shared/docs/scaffold-gs.md section 2.4 describes the layout. Every problem
// is a FormatError naming the file and the field (cfg_args key, PLY property,
// tensor name), with the expected value where one is implied by the config.
#pragma once

#include <string>
#include <vector>

#include "ugs/formats/scaffold_gs.h"

namespace ugs {

struct ScaffoldCheckpointOptions {
  // point_cloud/iteration_<N> to read; -1: the highest N present (what the
  // reference's Scene(load_iteration=-1) loads).
  int iteration = -1;
};

// What ReadScaffoldCheckpoint found and read.
struct ScaffoldCheckpointInfo {
  std::string folder;
  int iteration = 0;            // the one read
  std::vector<int> iterations;  // every point_cloud/iteration_<N> present, ascending
  std::string mlp_layout;       // "split" (*.pt files) or "unite" (checkpoints.pth)
  std::vector<std::string> files;  // the files read, in the order read
};

// True when path is a folder holding cfg_args and at least one
// point_cloud/iteration_<N>/ folder. Never throws.
bool IsScaffoldCheckpoint(const std::string& path);

// The model of one iteration; its Validate() is empty. When both layouts are
// present the split files win (the reference loads mode='split' by default).
ScaffoldGsModel ReadScaffoldCheckpoint(const std::string& folder, const ScaffoldCheckpointOptions& options = {},
                                       ScaffoldCheckpointInfo* info = nullptr);

}  // namespace ugs
