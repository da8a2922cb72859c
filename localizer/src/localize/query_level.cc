#include "query_level.h"

#include "exception_message.h"

namespace ugs::localize_internal {

std::unique_ptr<MatcherQuery> PrepareMatcherQuery(const Matcher& matcher, const Image& image) {
  try {
    return matcher.Prepare(image);
  } catch (...) {
    throw MatcherFailure("the matcher " + matcher.name() + " threw in Prepare: " +
                         ExceptionMessage(std::current_exception()));
  }
}

std::vector<Match2D> MatchRender(const Matcher& matcher, const MatcherQuery& query, const Image& render) {
  try {
    return matcher.Match(query, render);
  } catch (...) {
    throw MatcherFailure("the matcher " + matcher.name() + " threw in Match: " +
                         ExceptionMessage(std::current_exception()));
  }
}

QueryLevels::QueryLevels(const Image& image, const PinholeCamera& camera, const Matcher& matcher)
    : camera_(camera),
      matcher_(matcher),
      pinhole_(camera.WithoutDistortion()),
      undistorted_(camera.distortion.IsZero() ? image : UndistortImage(image, camera)) {}

const QueryLevel& QueryLevels::At(int width) {
  auto it = levels_.find(width);
  if (it != levels_.end()) return it->second;
  QueryLevel level;
  level.width = width;
  level.camera = width == camera_.width ? pinhole_ : pinhole_.Scaled(width);
  level.query_camera = pinhole_;
  level.image = width == camera_.width ? undistorted_ : ResizeImage(undistorted_, width, level.camera.height);
  level.matcher_query = PrepareMatcherQuery(matcher_, level.image);
  return levels_.emplace(width, std::move(level)).first->second;
}

}  // namespace ugs::localize_internal
