// The trainable parameters of a new Scaffold-GS model, as the reference's
// create_from_pcd and GaussianModel.__init__ set them (scaffold-gs.md
// sections 2.2-2.3), for the anchors a caller has placed: the distiller
// (scaffold_distill.h) and the trainer (ugs/training/scaffold_init.h).
#pragma once

#include <cstdint>

#include "ugs/formats/scaffold_gs.h"

namespace ugs {

// Given model->config, anchors, offsets and scalings: rotations (1, 0, 0, 0),
// opacity logit(0.1), features N(0, feature_sigma) (the reference: 0), the
// MLPs as PyTorch's nn.Linear default (weights and biases U(+-1/sqrt(in))),
// and num_views appearance rows N(0, 1) when appearance_dim > 0. Seeded by
// counter-based draws: the same seed gives the same model.
void InitialiseScaffoldParameters(int num_views, std::uint64_t seed, double feature_sigma, ScaffoldGsModel* model);

}  // namespace ugs
