// Building blocks of the Scaffold-GS models tests and benches make: random
// two-layer MLPs with PyTorch's nn.Linear default initialisation (weights
// and biases U(+-1/sqrt(fan_in))), and a model of n anchors with every array
// sized for its config.
#pragma once

#include <cstddef>
#include <random>

#include "ugs/formats/scaffold_gs.h"

namespace ugs::test {

void RandomLinearLayer(std::mt19937_64& rng, int in, int out, LinearLayer* layer);
void RandomTwoLayerMlp(std::mt19937_64& rng, int in, int hidden, int out, TwoLayerMlp* mlp);

// A model with config and n anchors: every per-anchor array sized (zeros;
// opacity logits logit(0.1), the reference's initial value), no MLPs.
ScaffoldGsModel SizedScaffoldModel(const ScaffoldGsConfig& config, std::size_t n);

}  // namespace ugs::test
