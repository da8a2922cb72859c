#include "renderer_pool.h"

#include <stdexcept>
#include <string>
#include <thread>

namespace ugs::localize_internal {

RendererPool::Lease::Lease(const RendererPool* pool, std::unique_ptr<MapRenderer> renderer)
    : pool_(pool), renderer_(std::move(renderer)) {}

RendererPool::Lease::Lease(Lease&& other) noexcept
    : pool_(other.pool_), renderer_(std::move(other.renderer_)) {}

RendererPool::Lease::~Lease() {
  if (renderer_) pool_->Return(std::move(renderer_));
}

RendererPool::RendererPool(int max_idle) : max_idle_(max_idle) {
  if (max_idle < 1) throw std::invalid_argument("RendererPool: max_idle must be >= 1, got " + std::to_string(max_idle));
  idle_.reserve(max_idle);  // so that Return's push_back never allocates (nor throws)
}

RendererPool::Lease RendererPool::Borrow() const {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!idle_.empty()) {
      std::unique_ptr<MapRenderer> r = std::move(idle_.back());
      idle_.pop_back();
      return Lease(this, std::move(r));
    }
  }
  return Lease(this, std::make_unique<MapRenderer>());  // allocated outside the lock
}

void RendererPool::Return(std::unique_ptr<MapRenderer> renderer) const noexcept {
  std::unique_lock<std::mutex> lock(mutex_);
  if (int(idle_.size()) < max_idle_) {
    idle_.push_back(std::move(renderer));
    return;
  }
  lock.unlock();
  renderer.reset();  // over the cap: freed outside the lock
}

int RendererPool::num_idle() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return int(idle_.size());
}

int DefaultMaxIdleRenderers() {
  const unsigned n = std::thread::hardware_concurrency();
  return n > 0 ? int(n) : 1;
}

}  // namespace ugs::localize_internal
