#include "render_support/scaffold_models.h"

#include <cmath>

namespace ugs::test {

void RandomLinearLayer(std::mt19937_64& rng, int in, int out, LinearLayer* layer) {
  const double bound = 1.0 / std::sqrt(double(in));
  std::uniform_real_distribution<double> u(-bound, bound);
  layer->in = in;
  layer->out = out;
  layer->weight.resize(std::size_t(in) * out);
  layer->bias.resize(out);
  for (float& w : layer->weight) w = static_cast<float>(u(rng));
  for (float& b : layer->bias) b = static_cast<float>(u(rng));
}

void RandomTwoLayerMlp(std::mt19937_64& rng, int in, int hidden, int out, TwoLayerMlp* mlp) {
  RandomLinearLayer(rng, in, hidden, &mlp->hidden);
  RandomLinearLayer(rng, hidden, out, &mlp->output);
}

ScaffoldGsModel SizedScaffoldModel(const ScaffoldGsConfig& config, std::size_t n) {
  ScaffoldGsModel model;
  model.config = config;
  const std::size_t k = config.n_offsets, f = config.feat_dim;
  model.anchors.assign(3 * n, 0.0f);
  model.offsets.assign(3 * n * k, 0.0f);
  model.features.assign(n * f, 0.0f);
  model.scalings.assign(6 * n, 0.0f);
  model.rotations.assign(4 * n, 0.0f);
  model.opacity_logits.assign(n, -2.197f);
  return model;
}

}  // namespace ugs::test
