// Random two-layer MLPs with PyTorch's nn.Linear default initialisation
// (weights and biases U(+-1/sqrt(fan_in))), for tests and benches that build
// Scaffold-GS models.
#pragma once

#include <random>

#include "ugs/formats/scaffold_gs.h"

namespace ugs::test {

void RandomLinearLayer(std::mt19937_64& rng, int in, int out, LinearLayer* layer);
void RandomTwoLayerMlp(std::mt19937_64& rng, int in, int hidden, int out, TwoLayerMlp* mlp);

}  // namespace ugs::test
