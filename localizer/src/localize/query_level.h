// The query photo as the particles see it: undistorted once, then one level
// per working width with its matcher state (features are computed once per
// width, not once per particle). Internal to the Localizer.
#pragma once

#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/image.h"
#include "ugs/match/matcher.h"

namespace ugs::localize_internal {

struct QueryLevel {
  int width = 0;
  PinholeCamera camera;        // undistorted, scaled
  PinholeCamera query_camera;  // undistorted, at the query's size
  Image image;
  std::unique_ptr<MatcherQuery> matcher_query;
};

// What a matcher threw, with the matcher's name: Refine turns it into a
// `failed` result.
class MatcherFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// matcher.Prepare / matcher.Match; whatever they throw comes out as a
// MatcherFailure naming the matcher and the call.
std::unique_ptr<MatcherQuery> PrepareMatcherQuery(const Matcher& matcher, const Image& image);
std::vector<Match2D> MatchRender(const Matcher& matcher, const MatcherQuery& query, const Image& render);

class QueryLevels {
 public:
  // Undistorts image (camera's distortion) at once; levels come on demand.
  QueryLevels(const Image& image, const PinholeCamera& camera, const Matcher& matcher);

  // The level at a working width (WorkingWidth of the query's size),
  // prepared on first use. Not thread-safe: called from the refinement's
  // own thread, inside its arena.
  const QueryLevel& At(int width);

  const Image& undistorted() const { return undistorted_; }
  const PinholeCamera& pinhole() const { return pinhole_; }

 private:
  const PinholeCamera& camera_;
  const Matcher& matcher_;
  PinholeCamera pinhole_;
  Image undistorted_;
  std::map<int, QueryLevel> levels_;
};

}  // namespace ugs::localize_internal
