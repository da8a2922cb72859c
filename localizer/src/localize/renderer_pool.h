// Renderers for the Localizer's concurrent queries and particles. A renderer
// keeps its working memory (the rasterizer's and, for Scaffold-GS maps, the
// decoder's) between frames, so reusing one saves its allocations; the pool
// keeps at most max_idle of them between uses, so a burst of concurrent
// queries does not pin its peak memory for the Localizer's lifetime.
#pragma once

#include <memory>
#include <mutex>
#include <vector>

#include "ugs/render/view_gaussians.h"

namespace ugs::localize_internal {

class RendererPool {
 public:
  // A borrowed renderer, handed back to the pool when the lease ends (an
  // exception included).
  class Lease {
   public:
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    Lease(Lease&& other) noexcept;
    Lease& operator=(Lease&&) = delete;
    ~Lease();
    MapRenderer& operator*() const { return *renderer_; }
    MapRenderer* operator->() const { return renderer_.get(); }

   private:
    friend class RendererPool;
    Lease(const RendererPool* pool, std::unique_ptr<MapRenderer> renderer);
    const RendererPool* pool_;
    std::unique_ptr<MapRenderer> renderer_;
  };

  // max_idle >= 1: renderers kept between uses; beyond it a returned one is
  // freed.
  explicit RendererPool(int max_idle);

  // Thread-safe. An idle renderer if there is one, else a new one.
  Lease Borrow() const;

  int num_idle() const;
  int max_idle() const { return max_idle_; }

 private:
  void Return(std::unique_ptr<MapRenderer> renderer) const noexcept;

  const int max_idle_;
  // Mutable: lending is the pool's job, a const Localizer lends too (the
  // mutex makes it safe).
  mutable std::mutex mutex_;
  mutable std::vector<std::unique_ptr<MapRenderer>> idle_;
};

// The idle cap the Localizer uses: the machine's hardware threads (every one
// can run a particle at once), at least 1.
int DefaultMaxIdleRenderers();

}  // namespace ugs::localize_internal
