// What a caught exception says, as text for a `failed` result's reason:
// Refine promises not to throw, so whatever escapes a matcher or the
// refinement ends up here. Internal to the Localizer.
#pragma once

#include <exception>
#include <string>

namespace ugs::localize_internal {

inline std::string ExceptionMessage(const std::exception_ptr& error) {
  try {
    std::rethrow_exception(error);
  } catch (const std::exception& e) {
    return e.what();
  } catch (...) {
    return "an exception not derived from std::exception";
  }
}

}  // namespace ugs::localize_internal
