#pragma once
/// Groups of collinear segments: the pieces of one broken image edge, joined over gaps larger
/// than the extractor closes, as one line for the triplet search.
///
/// The extractor merges pieces only over small gaps (or where the step goes on through the gap),
/// because its segments are also what the verifier matches edges to: a long false segment made
/// of printed lines would explain edge length that is not there. A faint edge of the part comes
/// out in pieces of 20-40 px of its 100 px, each too short to rank among the longest segments the
/// triplet search takes, and each giving a triplet its own length and midpoint instead of the
/// edge's. The search takes the groups instead: ranked by the length of their pieces, with the
/// span of the group as the line (its length and midpoint are the edge's).
///
/// Two segments join when their bright sides agree, their directions differ by at most
/// `max_angle_deg`, both end points of the shorter lie within `max_offset_px` of the longer's
/// line, and the gap between them along the longer is at most `max_gap_px` and at most
/// `max_gap_ratio` times their summed length. Joins are transitive; a group whose members do not
/// all lie within `max_offset_px` of the line fitted to the whole group falls apart into its
/// members (no drift along a chain of pairwise joins).
///
/// Memory: sized at construction for `capacity` segments; Group() allocates nothing.

#include <cstdint>
#include <span>
#include <vector>

#include "core/lines/segment.hpp"

namespace tribors {

struct CollinearGroupOptions {
  float max_angle_deg = 3.0f;
  float max_offset_px = 1.5f;
  float max_gap_px = 32.0f;
  float max_gap_ratio = 1.0f;
};

struct SegmentGroup {
  float x1 = 0, y1 = 0, x2 = 0, y2 = 0;  ///< [px] span of the group on its fitted line
  float support_px = 0;                  ///< [px] summed length of the members, at most the span
  std::uint32_t first = 0;               ///< index of the longest member in the input
  std::uint32_t members = 0;
};

class CollinearGrouper {
 public:
  CollinearGrouper(std::size_t capacity, const CollinearGroupOptions& options = {});

  /// Groups `segments` (at most capacity; the rest are ignored). One group per input segment
  /// that joins no other, which is that segment unchanged. Order: by the first member's index.
  std::span<const SegmentGroup> Group(std::span<const Segment> segments);

  [[nodiscard]] const CollinearGroupOptions& options() const { return options_; }

 private:
  std::uint32_t Find(std::uint32_t i);
  bool Joins(std::uint32_t i, std::uint32_t j) const;

  CollinearGroupOptions options_;
  float cos_angle_ = 1;
  std::span<const Segment> in_;
  struct Item {
    float ux, uy;  // unit direction x1 -> x2
    float len;
    float angle;  // undirected direction in [0, pi)
  };
  std::vector<Item> items_;
  std::vector<std::uint32_t> by_angle_, parent_, slot_;
  std::vector<double> moments_;  // per root: w, sx, sy, sxx, sxy, syy
  std::vector<SegmentGroup> groups_;
};

}  // namespace tribors
