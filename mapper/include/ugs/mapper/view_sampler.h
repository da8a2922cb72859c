// The training views in Scaffold-GS's (and INRIA 3DGS's) order rule: when
// the stack is empty, refill it with every view; pop a random one. The draw
// is counter-based (seeded, platform-independent), not Python's random, so
// the order differs from the reference's but has the same law.
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "ugs/mapper/counter_random.h"

namespace ugs {

class ViewSampler {
 public:
  ViewSampler(std::size_t num_views, std::uint64_t seed) : num_views_(num_views), random_(CounterRandom(seed).Key({7})) {}
  int Next() {
    if (stack_.empty()) {
      for (std::size_t v = 0; v < num_views_; ++v) stack_.push_back(static_cast<int>(v));
      ++epoch_;
    }
    const std::size_t pick = random_.Key({epoch_}).Bits(stack_.size()) % stack_.size();
    const int view = stack_[pick];
    stack_.erase(stack_.begin() + static_cast<std::ptrdiff_t>(pick));
    return view;
  }

  // The sampler's state, to resume a run where it stopped.
  const std::vector<int>& stack() const { return stack_; }
  int64_t epoch() const { return epoch_; }
  void Restore(std::vector<int> stack, int64_t epoch) {
    stack_ = std::move(stack);
    epoch_ = epoch;
  }

 private:
  std::size_t num_views_;
  CounterRandom random_;
  std::vector<int> stack_;
  int64_t epoch_ = 0;
};

}  // namespace ugs
