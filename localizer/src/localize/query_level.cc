#include "query_level.h"

namespace ugs::localize_internal {
namespace {

std::string Described(const std::exception_ptr& error) {
  try {
    std::rethrow_exception(error);
  } catch (const std::exception& e) {
    return e.what();
  } catch (...) {
    return "an exception not derived from std::exception";
  }
}

}  // namespace

std::unique_ptr<MatcherQuery> PrepareMatcherQuery(const Matcher& matcher, const Image& image) {
  try {
    return matcher.Prepare(image);
  } catch (...) {
    throw MatcherFailure("the matcher " + matcher.name() + " threw in Prepare: " +
                         Described(std::current_exception()));
  }
}

std::vector<Match2D> MatchRender(const Matcher& matcher, const MatcherQuery& query, const Image& render) {
  try {
    return matcher.Match(query, render);
  } catch (...) {
    throw MatcherFailure("the matcher " + matcher.name() + " threw in Match: " + Described(std::current_exception()));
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
