#include "render_support/float_mirror_renderer.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "ugs/render/projection.h"
#include "ugs/render/spherical_harmonics.h"
#include "ugs/render/splat_math.h"

namespace ugs::testing {

RenderResult FloatMirrorRender(const GaussianCloud& cloud, const PinholeCamera& camera,
                             const Rigid3d& cam_from_world, const RenderOptions& options,
                             const ExtraChannels& extra) {
  const ProjectionCamera projection_camera = MakeProjectionCamera(camera, cam_from_world, options.near_plane);
  const int sh_degree = options.sh_degree < 0 ? cloud.sh_degree : std::min(options.sh_degree, cloud.sh_degree);

  struct Visible {
    ProjectedGaussian p;
    float rgb[3];
    std::size_t index;
  };
  std::vector<Visible> visible;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    Visible v;
    if (!ProjectGaussian(cloud, i, projection_camera, options, &v.p)) continue;
    float dir[3];
    for (int k = 0; k < 3; ++k) dir[k] = cloud.means[3 * i + k] - projection_camera.centre[k];
    const float norm = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
    for (float& d : dir) d /= norm;
    EvaluateShColour(&cloud.sh[i * cloud.num_sh_coefficients() * 3], sh_degree, dir, v.rgb);
    v.index = i;
    visible.push_back(v);
  }
  std::sort(visible.begin(), visible.end(), [](const Visible& a, const Visible& b) {
    return std::make_pair(a.p.depth, a.index) < std::make_pair(b.p.depth, b.index);
  });

  RenderResult out;
  out.width = camera.width;
  out.height = camera.height;
  const std::size_t pixels = static_cast<std::size_t>(camera.width) * camera.height;
  out.rgb.assign(3 * pixels, 0.f);
  out.alpha.assign(pixels, 0.f);
  out.depth.assign(pixels, 0.f);
  out.depth_median.assign(pixels, 0.f);
  out.n_contrib.assign(pixels, 0);
  out.num_extra = extra.count;
  out.extra.assign(pixels * extra.count, 0.f);

  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * camera.width + x;
      float t = 1.f, weight_sum = 0.f, depth_sum = 0.f, median = 0.f, colour[3] = {0, 0, 0};
      uint32_t contributors = 0;
      for (const Visible& v : visible) {
        if (x < v.p.x_min || x > v.p.x_max || y < v.p.y_min || y > v.p.y_max) continue;
        const float power = GaussianPower(v.p.conic_a, v.p.conic_b, v.p.conic_c, v.p.mean_x - x, v.p.mean_y - y);
        const float alpha = GaussianAlpha(v.p.opacity, power);
        if (alpha < kMinAlpha) continue;
        const float next_t = t * (1.f - alpha);
        if (next_t < kMinTransmittance) break;
        const float w = alpha * t;
        for (int c = 0; c < 3; ++c) colour[c] += w * v.rgb[c];
        depth_sum += w * v.p.depth;
        weight_sum += w;
        for (int c = 0; c < extra.count; ++c) out.extra[p * extra.count + c] += w * extra.values[v.index * extra.count + c];
        if (t > 0.5f && next_t <= 0.5f) median = v.p.depth;
        ++contributors;
        t = next_t;
      }
      for (int c = 0; c < 3; ++c) out.rgb[3 * p + c] = colour[c] + t * options.background[c];
      out.alpha[p] = 1.f - t;
      out.depth[p] = weight_sum > 0.f ? depth_sum / weight_sum : 0.f;
      out.depth_median[p] = median;
      out.n_contrib[p] = contributors;
    }
  }
  return out;
}

}  // namespace ugs::testing
