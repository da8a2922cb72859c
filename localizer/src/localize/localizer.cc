#include "ugs/localizer.h"

#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "exception_message.h"
#include "localizer_impl.h"
#include "refinement.h"
#include "ugs/formats/map_source.h"

namespace ugs {
namespace {

using localize_internal::Clock;
using localize_internal::IndexedPrior;
using localize_internal::MsSince;

// Checks what Refine is given; empty when usable, else the failure reason.
std::string CheckQuery(const Image& image, const PinholeCamera& camera) {
  if (std::string e = camera.Validate(); !e.empty()) return "camera: " + e;
  if (image.width <= 0 || image.height <= 0 || image.data.empty()) return "the query image is empty";
  if (image.channels != 1 && image.channels != 3)
    return "the query image has " + std::to_string(image.channels) + " channels (1 or 3 expected)";
  if (image.data.size() != std::size_t(image.width) * image.height * image.channels)
    return "the query image's pixel buffer does not match its size";
  if (image.width != camera.width || image.height != camera.height) {
    std::ostringstream s;
    s << "the query image is " << image.width << "x" << image.height << " but its camera is " << camera.width << "x"
      << camera.height << " (intrinsics do not match the image)";
    return s.str();
  }
  return {};
}

// Normalises and validates priors: finite, non-zero quaternions are
// normalised; the rest are dropped (their indices are kept for the result).
std::vector<IndexedPrior> UsablePriors(const std::vector<Rigid3d>& priors, std::string* dropped) {
  std::vector<IndexedPrior> usable;
  for (std::size_t i = 0; i < priors.size(); ++i) {
    const Eigen::Vector4d q = priors[i].rotation.coeffs();
    const double norm = q.norm();
    if (!q.allFinite() || !priors[i].translation.allFinite() || !(norm > 1e-6)) {
      *dropped += (dropped->empty() ? "" : "; ") + std::string("prior ") + std::to_string(i) +
                  " has a non-finite or zero quaternion or translation";
      continue;
    }
    usable.emplace_back(int(i), Rigid3d(priors[i].rotation.normalized(), priors[i].translation));
  }
  return usable;
}

// Options Refine refuses (std::invalid_argument), beyond their Validate: a
// render.appearance_index the map does not have.
void CheckOptionsForMap(const LocalizeOptions& options, const SplatModel& model) {
  if (std::string e = options.Validate(); !e.empty()) throw std::invalid_argument("LocalizeOptions: " + e);
  const auto* scaffold = std::get_if<ScaffoldGsModel>(&model);
  if (scaffold && scaffold->config.appearance_dim > 0 &&
      options.render.appearance_index >= scaffold->num_appearance_embeddings)
    throw std::invalid_argument("LocalizeOptions: render.appearance_index " +
                                std::to_string(options.render.appearance_index) + " is not a row of the map's " +
                                std::to_string(scaffold->num_appearance_embeddings) + " appearance embeddings");
}

// A matcher's failure already names the matcher and the call; anything else
// stopped the refinement itself.
std::string FailureReason(const std::exception_ptr& error) {
  try {
    std::rethrow_exception(error);
  } catch (const localize_internal::MatcherFailure& e) {
    return e.what();
  } catch (...) {
    return "the refinement stopped: " + localize_internal::ExceptionMessage(std::current_exception());
  }
}

// The rank of a status: ok before low_confidence before failed.
int Rank(QueryStatus status) { return static_cast<int>(status); }


}  // namespace

Localizer::Localizer(UncertaintyMap map, std::shared_ptr<const Matcher> matcher) : impl_(std::make_unique<Impl>()) {
  if (std::string e = ValidateSplatModel(map.model); !e.empty()) throw std::invalid_argument("Localizer: " + e);
  if (!map.uncertainty.empty() && map.uncertainty.size() != NumElements(map.model))
    throw std::invalid_argument("Localizer: " + std::to_string(map.uncertainty.size()) + " uncertainty values for " +
                                std::to_string(NumElements(map.model)) + " map elements");
  for (std::size_t i = 0; i < map.uncertainty.size(); ++i)
    if (!std::isfinite(map.uncertainty[i]))
      throw std::invalid_argument("Localizer: uncertainty[" + std::to_string(i) + "] is not finite");
  impl_->map = std::move(map);
  impl_->matcher = matcher ? std::move(matcher) : std::shared_ptr<const Matcher>(MakeFeatureMatcher({}, {}));
}

Localizer::~Localizer() = default;
Localizer::Localizer(Localizer&&) noexcept = default;
Localizer& Localizer::operator=(Localizer&&) noexcept = default;

Localizer Localizer::FromFile(const std::string& path, std::shared_ptr<const Matcher> matcher) {
  return Localizer(ReadMapSource(path), std::move(matcher));
}

const SplatModel& Localizer::model() const { return impl_->map.model; }
bool Localizer::has_uncertainty() const { return impl_->has_uncertainty(); }
const Matcher& Localizer::matcher() const { return *impl_->matcher; }

LocalizeResult Localizer::Refine(const Image& image, const PinholeCamera& camera, const std::vector<Rigid3d>& priors,
                                 const LocalizeOptions& options) const {
  CheckOptionsForMap(options, impl_->map.model);
  const auto total_start = Clock::now();
  LocalizeResult result;
  std::string dropped;
  const std::vector<IndexedPrior> usable = UsablePriors(priors, &dropped);
  if (!usable.empty()) {
    result.cam_from_world = usable.front().second;
    result.prior_index = usable.front().first;
  }
  const auto finish = [&]() -> LocalizeResult {
    if (!dropped.empty()) result.reason += (result.reason.empty() ? "" : "; ") + dropped;
    result.stage_times.push_back({"total", MsSince(total_start)});
    return std::move(result);
  };
  const bool can_retrieve = !impl_->map.retrieval.empty();
  const bool from_retrieval = priors.empty() && can_retrieve && options.retrieve_without_prior;
  std::string unusable;
  if (priors.empty() && !from_retrieval) {
    unusable = can_retrieve ? "no pose prior given (retrieval without a prior is off)"
                            : "no pose prior given, and the map has no retrieval index";
  } else if (from_retrieval) {
    unusable = CheckQuery(image, camera);
    if (unusable.empty() && NumElements(impl_->map.model) == 0) unusable = "the map holds no Gaussians";
  } else if (usable.empty()) {
    unusable = "no usable pose prior: " + dropped;
    dropped.clear();
  } else {
    unusable = CheckQuery(image, camera);
    if (unusable.empty() && NumElements(impl_->map.model) == 0) unusable = "the map holds no Gaussians";
  }
  if (!unusable.empty()) {
    result.reason = unusable;
    return finish();
  }

  // Everything, the photo's preparation included, runs in this arena: its
  // concurrency is options.num_threads (OpenCV's own threads obey it where
  // RouteOpenCvThreadsToCallerArena was called: ugs/localize/opencv_threads.h).
  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  std::exception_ptr error;
  arena.execute([&] {
    try {
      if (from_retrieval) {
        localize_internal::Refinement::RunFromRetrieval(*impl_, image, camera, options, arena, &result);
        return;
      }
      localize_internal::Refinement(*impl_, image, camera, usable, options, arena, &result).Run();
      if (result.status == QueryStatus::kOk || !can_retrieve || !options.retrieve_when_prior_fails) return;
      LocalizeResult retrieved;
      // The prior the result descends from: the retrieved pose must beat its support.
      const auto own = std::find_if(usable.begin(), usable.end(),
                                    [&](const IndexedPrior& p) { return p.first == result.prior_index; });
      const Rigid3d caller_prior = (own != usable.end() ? *own : usable.front()).second;
      localize_internal::Refinement::RunFromRetrieval(*impl_, image, camera, options, arena, &retrieved,
                                                      &caller_prior);
      if (Rank(retrieved.status) < Rank(result.status) && retrieved.status == QueryStatus::kOk) {
        result = std::move(retrieved);
      } else {
        result.reason += (result.reason.empty() ? "" : "; ") + std::string("retrieval found no better pose (") +
                         QueryStatusName(retrieved.status) + (retrieved.reason.empty() ? "" : ": " + retrieved.reason) +
                         ")";
      }
    } catch (...) {
      error = std::current_exception();
    }
  });
  if (error) {
    // What the refinement did is void; the prior is returned, with why.
    LocalizeResult failed;
    if (!usable.empty()) {
      failed.cam_from_world = usable.front().second;
      failed.prior_index = usable.front().first;
    }
    failed.reason = FailureReason(error);
    failed.stage_times = std::move(result.stage_times);
    result = std::move(failed);
  }
  return finish();
}

QueryResult ToQueryResult(const std::string& name, const LocalizeResult& result) {
  QueryResult out;
  out.name = name;
  out.status = result.status;
  out.reason = result.reason;
  out.cam_from_world = result.cam_from_world;
  out.pose_source = result.pose_source;
  out.num_inliers = result.num_inliers;
  if (result.covariance_valid) out.covariance = result.covariance;
  out.stage_times = result.stage_times;
  out.prior_index = result.prior_index;
  out.score = result.score;
  out.retrieved_view = result.retrieved_view_name;
  if (result.render_zncc >= -1) out.render_zncc = result.render_zncc;
  return out;
}

}  // namespace ugs
