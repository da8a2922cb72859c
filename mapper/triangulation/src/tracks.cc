// Consistent union-find: a track may hold one feature per view. Joining the
// most similar matches first lets a wrong match, which usually is the less
// similar of two that conflict, be the one refused.
#include "tracks.h"

#include <algorithm>
#include <numeric>
#include <tuple>

namespace ugs::triangulation_internal {
namespace {

class ConsistentSets {
 public:
  ConsistentSets(std::size_t n, const std::vector<int>& view_of) : parent_(n), views_(n) {
    std::iota(parent_.begin(), parent_.end(), std::size_t{0});
    for (std::size_t g = 0; g < n; ++g) views_[g] = {view_of[g]};
  }
  std::size_t Find(std::size_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];  // path halving
      x = parent_[x];
    }
    return x;
  }
  // False (and nothing joined) when the two sets share a view. The smaller
  // root survives.
  bool Join(std::size_t a, std::size_t b) {
    a = Find(a), b = Find(b);
    if (a == b) return true;
    std::vector<int>& va = views_[a];
    std::vector<int>& vb = views_[b];
    std::vector<int> merged;
    merged.reserve(va.size() + vb.size());
    std::merge(va.begin(), va.end(), vb.begin(), vb.end(), std::back_inserter(merged));
    if (std::adjacent_find(merged.begin(), merged.end()) != merged.end()) return false;
    if (b < a) std::swap(a, b);
    parent_[b] = a;
    views_[a] = std::move(merged);
    std::vector<int>().swap(views_[b]);
    return true;
  }

 private:
  std::vector<std::size_t> parent_;
  std::vector<std::vector<int>> views_;  // sorted, per root
};

}  // namespace

TrackSet BuildTracks(const std::vector<std::size_t>& features_per_view, const std::vector<PairMatchList>& pairs) {
  std::vector<std::size_t> offset(features_per_view.size() + 1, 0);
  for (std::size_t v = 0; v < features_per_view.size(); ++v) offset[v + 1] = offset[v] + features_per_view[v];
  const std::size_t total = offset.back();
  std::vector<int> view_of(total);
  for (std::size_t v = 0; v < features_per_view.size(); ++v) {
    std::fill(view_of.begin() + offset[v], view_of.begin() + offset[v + 1], static_cast<int>(v));
  }
  struct Edge {
    float distance;
    std::size_t ga, gb;
  };
  std::vector<Edge> edges;
  for (const PairMatchList& p : pairs) {
    for (const TrackMatch& m : p.matches) {
      std::size_t ga = offset[p.view_a] + m.i, gb = offset[p.view_b] + m.j;
      if (gb < ga) std::swap(ga, gb);
      edges.push_back({m.distance, ga, gb});
    }
  }
  std::sort(edges.begin(), edges.end(), [](const Edge& x, const Edge& y) {
    return std::tie(x.distance, x.ga, x.gb) < std::tie(y.distance, y.ga, y.gb);
  });
  ConsistentSets sets(total, view_of);
  std::vector<char> matched(total, 0);
  TrackSet result;
  for (const Edge& e : edges) {
    if (!sets.Join(e.ga, e.gb)) {
      ++result.num_conflicting;
      continue;
    }
    matched[e.ga] = matched[e.gb] = 1;
  }
  // Roots are each set's smallest global id, so numbering roots in ascending
  // order lists tracks by their first feature; members arrive sorted by view.
  std::vector<int> track_of_root(total, -1);
  for (std::size_t g = 0; g < total; ++g) {
    if (!matched[g]) continue;
    const std::size_t root = sets.Find(g);
    if (track_of_root[root] < 0) {
      track_of_root[root] = static_cast<int>(result.tracks.size());
      result.tracks.emplace_back();
    }
    const int view = view_of[g];
    result.tracks[track_of_root[root]].push_back({view, static_cast<int>(g - offset[view])});
  }
  return result;
}

}  // namespace ugs::triangulation_internal
