#include "ugs/localize/opencv_threads.h"

#include <opencv2/core/parallel/parallel_backend.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <memory>
#include <mutex>

namespace ugs {
namespace {

// OpenCV's TBB backend (opencv2/core/parallel/backend/parallel_for.tbb.hpp)
// without its private arena.
class CallerArenaBackend final : public cv::parallel::ParallelForAPI {
 public:
  void parallel_for(int tasks, FN_parallel_for_body_cb_t body, void* data) override {
    tbb::parallel_for(tbb::blocked_range<int>(0, tasks),
                      [&](const tbb::blocked_range<int>& r) { body(r.begin(), r.end(), data); });
  }
  int getThreadNum() const override { return tbb::this_task_arena::current_thread_index(); }
  int getNumThreads() const override { return tbb::this_task_arena::max_concurrency(); }
  int setNumThreads(int) override { return getNumThreads(); }  // the caller's arena decides
  const char* getName() const override { return "ugs-caller-arena-tbb"; }
};

}  // namespace

void RouteOpenCvThreadsToCallerArena() {
  static std::once_flag once;
  // propagateNumThreads false: the arena, not OpenCV's setting, decides.
  std::call_once(once, [] { cv::parallel::setParallelForBackend(std::make_shared<CallerArenaBackend>(), false); });
}

}  // namespace ugs
