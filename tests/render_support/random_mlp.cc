#include "render_support/random_mlp.h"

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

}  // namespace ugs::test
