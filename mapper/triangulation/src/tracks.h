// Tracks: features linked across photos by their pairwise matches.
#pragma once

#include <cstddef>
#include <vector>

namespace ugs::triangulation_internal {

struct FeatureRef {
  int view = 0, index = 0;
};

struct TrackMatch {
  int i = 0, j = 0;      // feature indices in view_a, view_b
  float distance = 0;    // descriptor distance: lower joins first
};

struct PairMatchList {
  int view_a = 0, view_b = 0;
  std::vector<TrackMatch> matches;
};

struct TrackSet {
  std::vector<std::vector<FeatureRef>> tracks;  // each sorted by view
  // Matches not joined: they would have put two features of one view into a
  // track (at least one of the two matches involved is wrong).
  std::size_t num_conflicting = 0;
};

// Union-find over every feature, joining matches from the most similar
// descriptors up (ties by pair, then feature index) and refusing a join whose
// two tracks share a view, so that every track holds at most one feature per
// view. Features without matches form no track. Tracks come in the order of
// their first feature (by view, then index). The result depends only on the
// matches, not on the order of the pairs' lists or on threading.
TrackSet BuildTracks(const std::vector<std::size_t>& features_per_view, const std::vector<PairMatchList>& pairs);

}  // namespace ugs::triangulation_internal
