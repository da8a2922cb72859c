// The Localizer's contract beyond its accuracy: Refine never throws for what
// a matcher does, concurrent calls on one Localizer equal sequential ones,
// options the localizer sets itself are refused rather than overridden, the
// renderer pool keeps its cap and gets its renderers back, and OpenCV's
// loops run inside the caller's thread limit once routed there.
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

#include "renderer_pool.h"
#include "small_scene.h"
#include "ugs/localize/opencv_threads.h"
#include "ugs/localize/particles.h"

namespace ugs {
namespace {

using namespace test;

#if defined(__SANITIZE_THREAD__)
// ThreadSanitizer cannot see the synchronisation inside Debian's
// uninstrumented libtbb (a parallel loop's join happens in the library), so
// it reports every TBB-parallel loop's results as racing with their reader.
// Under TSan the whole process runs TBB without worker threads: the
// concurrency under test is then this file's own std::threads on one
// Localizer, whose every hand-over (pthread mutexes, thread start and join)
// TSan sees. Leaked on purpose: it must outlive every TBB call.
[[maybe_unused]] const tbb::global_control* const kNoTbbWorkers =
    new tbb::global_control(tbb::global_control::max_allowed_parallelism, 1);
#endif

LocalizeOptions Quick() {
  LocalizeOptions o = NamedLocalizeConfig("default");
  o.num_particles = 4;
  return o;
}

// A matcher whose Prepare throws (Match is never reached).
class FailingPrepare : public Matcher {
 public:
  std::string name() const override { return "failing-prepare"; }
  std::unique_ptr<MatcherQuery> Prepare(const Image&) const override {
    throw std::runtime_error("no model weights loaded");
  }
  std::vector<Match2D> Match(const MatcherQuery&, const Image&) const override { return {}; }
};

TEST(LocalizerContract, AMatcherThatThrowsGivesAFailedResultWithThePrior) {
  const SmallScene& f = GetSmallScene();
  const Rigid3d truth = f.scene.query_views.images[1].cam_from_world;
  const Rigid3d prior = PerturbPose(truth, 0.05, 1.5, PerturbationFrame::kCameraCentre, 11);
  UncertaintyMap map;
  map.model = f.localizer->model();

  const Localizer throwing(map, MakeCallbackMatcher("flaky-net", [](const Image&, const Image&) -> std::vector<Match2D> {
                             throw std::runtime_error("CUDA out of memory");
                           }));
  LocalizeResult r = throwing.Refine(Photo(f, truth), f.camera, {prior}, Quick());
  EXPECT_EQ(r.status, QueryStatus::kFailed);
  EXPECT_EQ(r.pose_source, PoseSource::kPrior);
  EXPECT_EQ(r.cam_from_world.translation, prior.translation);
  EXPECT_NE(r.reason.find("flaky-net threw in Match: CUDA out of memory"), std::string::npos) << r.reason;
  EXPECT_TRUE(r.particles.empty()) << "what the refinement did before the failure is void";
  ASSERT_FALSE(r.stage_times.empty());
  EXPECT_EQ(r.stage_times.back().stage, "total");

  // A matcher breaking its own contract (a confidence outside [0, 1]) is
  // the callback matcher's std::runtime_error: the same outcome.
  const Localizer lying(map, MakeCallbackMatcher("lying-net", [](const Image&, const Image&) {
                          Match2D m;
                          m.confidence = 7;
                          return std::vector<Match2D>{m};
                        }));
  r = lying.Refine(Photo(f, truth), f.camera, {prior}, Quick());
  EXPECT_EQ(r.status, QueryStatus::kFailed);
  EXPECT_NE(r.reason.find("lying-net threw in Match"), std::string::npos) << r.reason;

  const Localizer unprepared(map, std::make_shared<FailingPrepare>());
  r = unprepared.Refine(Photo(f, truth), f.camera, {prior}, Quick());
  EXPECT_EQ(r.status, QueryStatus::kFailed);
  EXPECT_NE(r.reason.find("failing-prepare threw in Prepare: no model weights loaded"), std::string::npos) << r.reason;
}

void ExpectSameResult(const LocalizeResult& a, const LocalizeResult& b, const std::string& what) {
  EXPECT_EQ(a.status, b.status) << what;
  EXPECT_EQ(a.reason, b.reason) << what;
  EXPECT_EQ(a.cam_from_world.translation, b.cam_from_world.translation) << what;
  EXPECT_EQ(a.cam_from_world.rotation.coeffs(), b.cam_from_world.rotation.coeffs()) << what;
  EXPECT_EQ(a.num_inliers, b.num_inliers) << what;
  EXPECT_EQ(a.score, b.score) << what;
  ASSERT_EQ(a.particles.size(), b.particles.size()) << what;
  for (std::size_t i = 0; i < a.particles.size(); ++i) {
    EXPECT_EQ(a.particles[i].score, b.particles[i].score) << what << " particle trace " << i;
    EXPECT_EQ(a.particles[i].refined_cam_from_world.translation, b.particles[i].refined_cam_from_world.translation)
        << what << " particle trace " << i;
  }
}

// The promise of localizer.h: one Localizer, several threads at once, the
// results of sequential calls. The queries differ (views, priors, seeds,
// thread counts, one that fails), so a shared buffer would show.
TEST(LocalizerContract, ConcurrentRefinesEqualSequentialOnes) {
  const SmallScene& f = GetSmallScene();
  struct Query {
    Image photo;
    Rigid3d prior;
    LocalizeOptions options;
  };
  std::vector<Query> queries;
  for (int i = 0; i < 6; ++i) {
    const Rigid3d truth = f.scene.query_views.images[i % f.scene.query_views.images.size()].cam_from_world;
    Query q{Photo(f, truth), PerturbPose(truth, 0.04, 1.0, PerturbationFrame::kCameraCentre, 20 + i), Quick()};
    q.options.seed = i;
    q.options.num_threads = 1 + i % 2;
    queries.push_back(std::move(q));
  }
  std::fill(queries[5].photo.data.begin(), queries[5].photo.data.end(), 0.5f);  // fails: nothing to match
  std::vector<LocalizeResult> sequential;
  for (const Query& q : queries) sequential.push_back(f.localizer->Refine(q.photo, f.camera, {q.prior}, q.options));

  std::vector<LocalizeResult> concurrent(queries.size());
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < queries.size(); ++i)
    threads.emplace_back([&, i] {
      const Query& q = queries[i];
      concurrent[i] = f.localizer->Refine(q.photo, f.camera, {q.prior}, q.options);
    });
  for (std::thread& t : threads) t.join();
  for (std::size_t i = 0; i < queries.size(); ++i)
    ExpectSameResult(sequential[i], concurrent[i], "query " + std::to_string(i));
  EXPECT_EQ(sequential[0].status, QueryStatus::kOk) << sequential[0].reason;
  EXPECT_NE(sequential[5].status, QueryStatus::kOk);
}

TEST(LocalizerContract, OptionsTheLocalizerSetsAreRefusedNotOverridden) {
  const auto error = [](void (*change)(LocalizeOptions&)) {
    LocalizeOptions o = Quick();
    change(o);
    return o.Validate();
  };
  EXPECT_NE(error([](LocalizeOptions& o) { o.upnp.max_reprojection_error = 3; }).find(
                "upnp.max_reprojection_error is 3 but the localizer uses max_reprojection_error (1)"),
            std::string::npos);
  EXPECT_NE(error([](LocalizeOptions& o) { o.opencv.max_reprojection_error = 4; }).find("opencv.max_reprojection_error"),
            std::string::npos);
  EXPECT_NE(error([](LocalizeOptions& o) { o.upnp.seed = 5; }).find("upnp.seed is 5"), std::string::npos);
  EXPECT_NE(error([](LocalizeOptions& o) { o.render.num_threads = 2; }).find("render.num_threads is 2"),
            std::string::npos);
  EXPECT_NE(error([](LocalizeOptions& o) { o.photometric.render.near_plane = 0.5; }).find("photometric.render"),
            std::string::npos);
  // The value the localizer would set is not an override.
  EXPECT_EQ(error([](LocalizeOptions& o) {
              o.max_reprojection_error = 2;
              o.upnp.max_reprojection_error = 2;
            }),
            "");
  const SmallScene& f = GetSmallScene();
  LocalizeOptions o = Quick();
  o.upnp.seed = 5;
  EXPECT_THROW(f.localizer->Refine(Photo(f, f.scene.query_views.images[0].cam_from_world), f.camera,
                                   {f.scene.query_views.images[0].cam_from_world}, o),
               std::invalid_argument);
}

TEST(RendererPool, KeepsAtMostItsCapAndGetsLeasesBackOnExceptions) {
  localize_internal::RendererPool pool(2);
  {
    std::vector<localize_internal::RendererPool::Lease> leases;
    for (int i = 0; i < 5; ++i) leases.push_back(pool.Borrow());
    EXPECT_EQ(pool.num_idle(), 0);
  }
  EXPECT_EQ(pool.num_idle(), 2) << "five returned, two kept";
  const MapRenderer* kept = nullptr;
  try {
    localize_internal::RendererPool::Lease lease = pool.Borrow();
    kept = &*lease;
    EXPECT_EQ(pool.num_idle(), 1);
    throw std::runtime_error("a render failed");
  } catch (const std::runtime_error&) {
  }
  EXPECT_EQ(pool.num_idle(), 2) << "the lease came back through the exception";
  EXPECT_EQ(&*pool.Borrow(), kept) << "and is lent again";
  EXPECT_THROW(localize_internal::RendererPool(0), std::invalid_argument);
}

int DistinctOpenCvThreads(int arena_threads) {
  std::set<std::thread::id> ids;
  std::mutex mutex;
  tbb::task_arena arena(arena_threads);
  arena.execute([&] {
    cv::parallel_for_(cv::Range(0, 256), [&](const cv::Range&) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
      std::lock_guard<std::mutex> lock(mutex);
      ids.insert(std::this_thread::get_id());
    });
  });
  return int(ids.size());
}

TEST(OpenCvThreads, RoutedLoopsStayInsideTheCallersArena) {
  RouteOpenCvThreadsToCallerArena();
  RouteOpenCvThreadsToCallerArena();  // idempotent
  // Unrouted, OpenCV's own arena takes every core whatever the caller's.
  EXPECT_EQ(DistinctOpenCvThreads(1), 1);
}

}  // namespace
}  // namespace ugs
