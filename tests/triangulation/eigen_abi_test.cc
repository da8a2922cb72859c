// Every binary must hold one Eigen configuration: the linker keeps a single
// out-of-line copy of each of Eigen's inline functions for the whole binary.
// Debian's static libceres.a (baseline x86-64: plain malloc, 16-byte
// alignment) once supplied Ceres' aligned_malloc to code whose inline
// aligned_free is the hand-made 64-byte one (-march=native), and `ugs-map
// train` corrupted its heap; CMakeLists.txt links the shared libceres, whose
// Eigen stays inside it.
#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <link.h>

#include <cstring>

namespace {

// Ceres must come as the shared library: a static one merges its Eigen
// inline functions with this binary's.
TEST(EigenAbi, CeresIsLoadedAsASharedLibrary) {
  ceres::Problem problem;  // keeps the library referenced
  bool shared = false;
  dl_iterate_phdr(
      [](dl_phdr_info* info, std::size_t, void* found) {
        if (std::strstr(info->dlpi_name, "/libceres.so")) *static_cast<bool*>(found) = true;
        return 0;
      },
      &shared);
  EXPECT_TRUE(shared) << "no libceres.so among the loaded objects: Ceres was linked statically";
}

struct Offsets {
  template <class T>
  bool operator()(const T* x, T* residual) const {
    residual[0] = x[0] - T(3.0);
    residual[1] = T(2.0) * (x[1] + T(1.0));
    return true;
  }
};

// A Ceres solve allocates and frees Eigen matrices inside the library and in
// this binary's template instances.
TEST(EigenAbi, CeresSolvesBesideThisBinarysEigen) {
  double x[2] = {0.0, 0.0};
  ceres::Problem problem;
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Offsets, 2, 2>(new Offsets), nullptr, x);
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  EXPECT_NEAR(x[0], 3.0, 1e-6);
  EXPECT_NEAR(x[1], -1.0, 1e-6);
}

}  // namespace
