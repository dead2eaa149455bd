#pragma once
/// One-to-one matching of projected visible model edges to image segments: the correspondence
/// step of training (renders with known pose) and of verification (hypothesized pose).
///
/// A segment is a candidate for a visible edge piece when its direction is within
/// `max_angle_deg` of the piece's, both its end points lie within `max_distance_px` of the
/// piece's infinite line, and at least `min_overlap` of its length projects onto the piece.
/// Candidates are then assigned greedily by overlap length (longest first): every edge gets at
/// most one segment and every segment at most one edge (further segments on a matched edge are
/// reported as extra_covered_px()). Memory is sized at construction;
/// Index() and Match() allocate nothing.
///
/// Index() sorts the segments by direction once (per frame), so that each piece tests only the
/// segments within its angle window by distance and overlap instead of all of them: the
/// verifier matches the same frame's segments at many poses.

#include <cstdint>
#include <span>
#include <vector>

#include "core/triplet/triplet.hpp"
#include "core/wireframe/visibility.hpp"

namespace tribors {

struct EdgeMatchOptions {
  double max_angle_deg = 4.0;
  double max_distance_px = 2.5;
  double min_overlap = 0.5;     ///< share of the segment's length that must lie on the piece
  double min_piece_px = 10.0;   ///< [px] shorter visible pieces are not matched
  bool skip_flat = true;        ///< coplanar-face edges are invisible in real images
  bool skip_coincident = true;  ///< pieces marked by MarkCoincident() are not matched
  /// After the longest-first assignment, swap the segments of two matches when each lies nearer
  /// the other's edge (EdgeMatcher::Uncross()).
  bool uncross = true;
};

struct EdgeMatch {
  std::uint32_t edge = 0;     ///< model edge id
  std::uint32_t segment = 0;  ///< segment index
  std::uint32_t piece = 0;    ///< index of the visible piece it lies on
  float overlap_px = 0;       ///< [px] length of the segment lying on the piece
  float distance_px = 0;      ///< [px] mean distance of the segment's end points to the edge line
  float angle_rad = 0;        ///< direction difference
};

class EdgeMatcher {
 public:
  EdgeMatcher(int max_edges, int max_segments, int max_candidates = 8192);

  /// Indexes `segments` (the first max_segments of them) by direction for the Match() calls
  /// that follow; EdgeMatch::segment indexes this span. The span's contents are copied.
  void Index(std::span<const Line2> segments);

  /// Matches `pieces` (edges may appear in several pieces) against the indexed segments; writes
  /// at most out.size() matches, returns how many. Candidates beyond capacity are dropped
  /// (counted in dropped_candidates()).
  int Match(std::span<const VisiblePiece> pieces, const EdgeMatchOptions& options,
            std::span<EdgeMatch> out);

  /// Index(segments), then Match(pieces, options, out).
  int Match(std::span<const VisiblePiece> pieces, std::span<const Line2> segments,
            const EdgeMatchOptions& options, std::span<EdgeMatch> out);

  [[nodiscard]] int dropped_candidates() const { return dropped_; }

  /// [px] After Match(): the overlap of the segments left unassigned that lie on an edge which
  /// has its one segment (the other pieces of an image edge broken by noise, texture or faint
  /// contrast), each segment counted once, at most an edge's visible length with its match.
  [[nodiscard]] double extra_covered_px() const { return extra_px_; }

 private:
  /// An indexed segment: what the tests need, kept in direction order.
  struct Indexed {
    double angle = 0;  ///< [rad] direction in [0, pi)
    double x1 = 0, y1 = 0, x2 = 0, y2 = 0, length = 0;
    std::uint32_t segment = 0;
  };
  const EdgeMatch* FindCandidate(std::size_t n, std::uint32_t piece, std::uint32_t segment) const;
  void Uncross(std::size_t n, std::span<EdgeMatch> m) const;
  std::vector<Indexed> indexed_;
  std::vector<double> angles_;  ///< of indexed_, ascending
  std::size_t num_indexed_ = 0;
  std::size_t num_segments_ = 0;  ///< segments given to Index() (and kept)
  std::vector<EdgeMatch> candidates_;
  std::vector<std::uint8_t> edge_used_;
  std::vector<std::uint8_t> segment_used_;
  std::vector<double> edge_room_;  ///< [px] per edge: visible length not yet covered
  double extra_px_ = 0;
  int dropped_ = 0;
};

}  // namespace tribors
