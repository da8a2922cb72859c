#include "ugs/mapper/scaffold_model_init.h"

#include <cmath>

#include "ugs/mapper/counter_random.h"

namespace ugs {
namespace {

void RandomLayer(const CounterRandom& random, int in, int out, LinearLayer* layer) {
  // PyTorch's nn.Linear default: kaiming_uniform(a = sqrt 5) and the bias
  // bound, both U(+-1 / sqrt(in)).
  const double bound = 1.0 / std::sqrt(double(in));
  layer->in = in;
  layer->out = out;
  layer->weight.resize(std::size_t(in) * out);
  layer->bias.resize(out);
  const CounterRandom w = random.Key({0}), b = random.Key({1});
  for (std::size_t e = 0; e < layer->weight.size(); ++e) layer->weight[e] = float(w.Uniform(e, -bound, bound));
  for (std::size_t e = 0; e < layer->bias.size(); ++e) layer->bias[e] = float(b.Uniform(e, -bound, bound));
}

void RandomMlp(const CounterRandom& random, int in, int hidden, int out, TwoLayerMlp* mlp) {
  RandomLayer(random.Key({0}), in, hidden, &mlp->hidden);
  RandomLayer(random.Key({2}), hidden, out, &mlp->output);
}

}  // namespace

void InitialiseScaffoldParameters(int num_views, std::uint64_t seed, double feature_sigma, ScaffoldGsModel* model) {
  const ScaffoldGsConfig& config = model->config;
  const std::size_t n = model->anchors.size() / 3, f = config.feat_dim;
  model->rotations.assign(4 * n, 0.0f);
  for (std::size_t a = 0; a < n; ++a) model->rotations[4 * a] = 1.0f;
  model->opacity_logits.assign(n, -2.1972246f);  // logit(0.1), Scaffold-GS's (unused in decoding)
  const CounterRandom random = CounterRandom(seed).Key({0x5caff01d});
  const CounterRandom features = random.Key({1});
  model->features.resize(n * f);
  for (std::size_t e = 0; e < model->features.size(); ++e)
    model->features[e] = feature_sigma > 0 ? static_cast<float>(feature_sigma * features.Normal(e)) : 0.0f;
  const int fd = config.feat_dim, k = config.n_offsets;
  RandomMlp(random.Key({2}), config.opacity_input_dim(), fd, k, &model->opacity_mlp);
  RandomMlp(random.Key({3}), config.cov_input_dim(), fd, 7 * k, &model->cov_mlp);
  RandomMlp(random.Key({4}), config.color_input_dim(), fd, 3 * k, &model->color_mlp);
  model->feature_bank_mlp = {};
  if (config.use_feat_bank) RandomMlp(random.Key({5}), 4, fd, 3, &model->feature_bank_mlp);
  model->num_appearance_embeddings = 0;
  model->appearance_embedding.clear();
  if (config.appearance_dim > 0) {
    model->num_appearance_embeddings = num_views;
    model->appearance_embedding.resize(std::size_t(num_views) * config.appearance_dim);
    const CounterRandom rows = random.Key({6});
    for (std::size_t e = 0; e < model->appearance_embedding.size(); ++e)
      model->appearance_embedding[e] = static_cast<float>(rows.Normal(e));  // nn.Embedding's N(0, 1)
  }
}

}  // namespace ugs
