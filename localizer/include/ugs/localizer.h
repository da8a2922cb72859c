// The UGS-Loc runtime API: refine a coarse camera pose against a Gaussian map.
//
//   ugs::Localizer localizer = ugs::Localizer::FromFile("map.vdb");
//   ugs::LocalizeResult result = localizer.Refine(image, camera, {prior},
//                                                 ugs::NamedLocalizeConfig("default"));
//   if (result.status == ugs::QueryStatus::kOk) use(result.cam_from_world);
//
// A Localizer is built once per map and is safe to call from several threads
// at once: Refine is const (the map and matcher never change; its renderers
// come from an internal, synchronised pool that keeps at most one idle
// renderer per hardware thread).
#pragma once

#include <Eigen/Core>
#include <experimental/propagate_const>
#include <memory>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/splat_model.h"
#include "ugs/formats/image.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/pose.h"
#include "ugs/formats/queries.h"
#include "ugs/formats/results.h"
#include "ugs/localize/localize_options.h"
#include "ugs/match/matcher.h"

namespace ugs {
namespace localize_internal {
class Refinement;
}

// What one particle did in one iteration (for diagnostics and the benches).
struct ParticleTrace {
  int iteration = 0;
  int particle = 0;
  int prior_index = 0;
  Rigid3d start_cam_from_world;    // after perturbation
  Rigid3d refined_cam_from_world;  // the PnP result (= start where it failed)
  bool solved = false;
  std::string failure;  // why the PnP gave no pose
  int num_matches = 0;
  int num_lifted = 0;
  int num_inliers = 0;
  double score = 0;   // before normalisation
  double weight = 0;  // normalised over the iteration's particles
};

// One 2D-3D correspondence of the final particle's PnP
// (LocalizeOptions::keep_correspondences).
struct ResultCorrespondence {
  // In the undistorted query camera at the query's own size (the iteration
  // matched at its working width; the point is scaled back).
  Eigen::Vector2d point2D = Eigen::Vector2d::Zero();
  Eigen::Vector3d point3D_in_world = Eigen::Vector3d::Zero();
  double uncertainty = 0;  // U at its render pixel (0 without a map's uncertainty)
  bool inlier = false;
};

struct LocalizeResult {
  QueryStatus status = QueryStatus::kFailed;
  std::string reason;  // why the status is not ok (empty when ok)
  Rigid3d cam_from_world;
  PoseSource pose_source = PoseSource::kPrior;  // what cam_from_world is
  int prior_index = -1;  // prior the final particle descends from (-1: a retrieved view)
  // The retrieval index's view (into the map's RetrievalIndex::views) whose
  // pose was the final particle's prior; -1 when the caller's prior was.
  int retrieved_view = -1;
  std::string retrieved_view_name;  // its name (empty: -1)
  int num_inliers = 0;
  double score = 0;
  // Of the final pose (rotation [rad] as a left perturbation in the camera
  // frame, camera centre [m] in the world frame): ugs/pnp/absolute_pose.h.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  bool covariance_valid = false;
  // How well the map renders the photo at the PnP pose: the ZNCC of their
  // greys over the covered pixels at the last iteration's width (1: the
  // render is the photo up to gain and offset). It scales the covariance
  // (LocalizeOptions::covariance_inflation_zncc_slope); -2 where there is no
  // PnP pose.
  double render_zncc = -2;
  // Per stage: CPU milliseconds summed over particles (render, match, lift,
  // pnp, score) and wall milliseconds (prepare, iteration_N, total).
  std::vector<StageTime> stage_times;
  std::vector<ParticleTrace> particles;
  // The correspondences of the particle the PnP pose comes from; empty
  // unless LocalizeOptions::keep_correspondences (or no PnP pose).
  std::vector<ResultCorrespondence> correspondences;
  // The appearance-embedding row the renders used (-1: the mean, or a map
  // without an embedding): LocalizeOptions::appearance_embedding.
  int appearance_row = -1;
};

// The R.json entry of a result (formats/results.h), under the query's name.
QueryResult ToQueryResult(const std::string& name, const LocalizeResult& result);

class Localizer {
 public:
  // map.uncertainty (one value per element: Gaussian, or Scaffold-GS neural
  // Gaussian) may be empty: the map is then flat (every pixel equally
  // certain) and the UPnP reduces to LO-RANSAC. matcher defaults to
  // MakeFeatureMatcher with its default options (RootSIFT). Throws
  // std::invalid_argument for an inconsistent map.
  explicit Localizer(UncertaintyMap map, std::shared_ptr<const Matcher> matcher = nullptr);
  ~Localizer();
  Localizer(Localizer&&) noexcept;
  Localizer& operator=(Localizer&&) noexcept;

  // A map file (ugs-map bake / import), any splat file or a Scaffold-GS
  // output folder (ugs/formats/map_source.h; without baked uncertainty the
  // map is flat). Throws FormatError for unreadable input.
  static Localizer FromFile(const std::string& path, std::shared_ptr<const Matcher> matcher = nullptr);

  // Refines priors (cam_from_world) of one query photo taken by camera
  // (distortion allowed: the photo is undistorted first). Never throws for
  // bad data in image, camera or priors, nor for a matcher that throws: the
  // result says `failed` and why, and carries the first valid prior (or
  // identity). Throws std::invalid_argument for invalid options only
  // (LocalizeOptions::Validate, or a render.appearance_index the map does
  // not have). All of its work, the photo's undistortion, resizing and
  // features included, runs in a TBB arena of options.num_threads threads.
  LocalizeResult Refine(const Image& image, const PinholeCamera& camera, const std::vector<Rigid3d>& priors,
                        const LocalizeOptions& options) const;

  // The map's Gaussians: an explicit cloud, or a Scaffold-GS model whose
  // anchors every render decodes for its own pose.
  const SplatModel& model() const;
  bool has_uncertainty() const;
  const Matcher& matcher() const;

 private:
  struct Impl;
  friend class localize_internal::Refinement;  // one Refine call's steps (src/localize/refinement.h)
  // propagate_const: a const Localizer sees a const Impl.
  std::experimental::propagate_const<std::unique_ptr<Impl>> impl_;
};

// One query of a Q.json (ugs/formats/queries.h): reads its photo and refines
// its priors (none: from the map's retrieval index). A photo that cannot be
// read fails the query, with the reader's message as the reason and the first
// prior as the pose, rather than throwing: a loop over a query file goes on.
// ugs-loc and the Python module's Localizer.localize both run this, so that
// they give the same results. Throws like Refine for invalid options.
LocalizeResult LocalizeQuery(const Localizer& localizer, const Query& query, const LocalizeOptions& options);

}  // namespace ugs
