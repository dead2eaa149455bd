#pragma once
/// Search of an image's segments for the triplets that fit a model triplet (Eq. 1-3), without
/// enumerating all N^3 ordered triplets.
///
/// The cost of TripletCost() splits into a part that depends only on the base and the second
/// line and a part that depends only on the base and the third line, once the base direction
/// (phi1 or phi1 + pi) is fixed:
///   cost(a, b, c) = min over dir of [ P2(a, b, dir) + P3(a, c, dir) ]
/// Per frame, SetSegments() precomputes the pair geometry (midpoint distances, directions,
/// relative orientations) of all ordered segment pairs once, and indexes each base's pairs by
/// their relative orientation gamma. Per model triplet, the P3 terms of each base are sorted, so
/// that counting the triplets cheaper than a bound costs O(N^2 log N) instead of O(N^3);
/// FindBest() visits only the pairs whose gamma alone keeps them under the current k-th best
/// cost (a window of the index), so its work shrinks as the bound tightens. All memory is sized
/// at construction; nothing allocates afterwards.

#include <cstdint>
#include <limits>
#include <numbers>
#include <span>
#include <vector>

#include "core/triplet/triplet.hpp"

namespace tribors {

struct TripletMatch {
  std::uint16_t a = 0, b = 0, c = 0;  ///< segment indices: base, second, third
  float cost = 0;
  float scale = 1;  ///< s of Eq. 3
};

class TripletSearch {
 public:
  /// `max_segments` <= 65535 bounds SetSegments(); memory is O(max_segments^2).
  explicit TripletSearch(int max_segments);

  /// Precomputes the pair geometry. Segments beyond max_segments are ignored (returns false).
  bool SetSegments(std::span<const Line2> segments);
  [[nodiscard]] int size() const { return n_; }
  /// size() rounded up to a multiple of 8: the length of a sorted row with its padding.
  [[nodiscard]] int padded_size() const { return (n_ + 7) / 8 * 8; }

  /// Exact cost of (a, b, c) against `model` (equal to TripletCost of ComputeTriplet(a, b, c)
  /// up to rounding); +infinity outside the scale range or for degenerate pairs.
  [[nodiscard]] double Cost(int a, int b, int c, const TripletStats& model,
                            const CostOptions& options, double* scale = nullptr) const;

  /// Number of ordered triplets of distinct segments whose cost is below `bound`. The scale
  /// gate of Eq. 3 is not applied here (this counts resemblance, as the paper's
  /// distinctiveness does).
  std::int64_t CountCheaper(const TripletStats& model, const CostOptions& options, double bound);

  /// The `out.size()` cheapest triplets (within the scale range) costing less than `max_cost`,
  /// best first. Returns how many were found. O(N^2) per model triplet plus a scan of the third
  /// lines for the base pairs that can still beat the current k-th best.
  int FindBest(const TripletStats& model, const CostOptions& options, std::span<TripletMatch> out,
               double max_cost = std::numeric_limits<double>::infinity());

 private:
  struct Seg {
    double mx, my, len, phi;  // phi in [0, pi)
    float log_len;            // log(len), for FindBest()'s base order
  };
  struct Pair {
    float dist;   // |m_b - m_a| [px]
    float alpha;  // direction of m_b - m_a, atan2, (-pi, pi]
    float gamma;  // orientation of b relative to a, (-pi, 0]
    float r;      // len_b / len_a
    float q;      // dist / len_a
    float theta;  // direction of m_b - m_a from a's orientation phi_a, [0, 2 pi)
  };
  struct Sorted {
    float cost;
    std::uint16_t index;
  };
  [[nodiscard]] const Pair& pair(int a, int b) const { return pairs_[a * max_ + b]; }
  /// Distance + orientation terms of the second (slot 0) or third (slot 1) line x against base
  /// a, for both base directions (dir 0 in t[0], 1 in t[1]); +infinity for a degenerate pair.
  void Terms(int a, int x, int slot, const TripletStats& m, const CostOptions& o, double* t) const;
  /// For each base direction with dirs[dir] set: writes the P3 terms of base a to p3_[dir] (by
  /// segment index) and fills sorted_[dir] with those below `below`, cheapest first, their
  /// count in valid[dir] (0 for the other directions).
  void SortThirds(int a, const bool* dirs, const TripletStats& m, const CostOptions& o, float below,
                  int* valid);
  /// The gamma buckets [first, last] (at most three spans, wrapped modulo pi) that hold every
  /// gamma differing from `mu_gamma` by less than `half_width` [rad] (a superset, bounds widened
  /// for float rounding); spans == -1: the whole row. The same for every base, so FindBest()
  /// computes them only when the bound changes.
  struct GammaSpans {
    double half_width = std::numeric_limits<double>::quiet_NaN();  // computed for (NaN: none)
    int spans = 0;
    int bucket[3][2] = {};
  };
  static void SetGammaSpans(double mu_gamma, double half_width, GammaSpans* g);
  /// Fills base_order_ with the segments of positive length by |log len + log_inv| (with the
  /// gate off, all keys 0), ties by index; returns their number. O(N) from by_len_.
  int OrderBases(float log_inv, bool gate);
  /// Position ranges [begin, end) of base a's gamma-sorted row for the buckets `g`, rounded out
  /// to whole blocks of 8 and merged where they touch (at most two). Returns their number.
  int GammaWindow(int a, const GammaSpans& g, int (*ranges)[2]) const;
  /// The bucket of a gamma in (-pi, 0]: 0..kGammaBuckets - 1, non-decreasing in gamma.
  static int GammaBucket(float gamma) {
    constexpr float kPiF = std::numbers::pi_v<float>;
    constexpr float kScale = kGammaBuckets / kPiF;
    const float x = (gamma + kPiF) * kScale;
    if (!(x >= 0.0f)) return 0;  // also NaN (a non-finite segment)
    return x >= kGammaBuckets ? kGammaBuckets - 1 : static_cast<int>(x);
  }
  static constexpr int kGammaBuckets = 32;

  int max_ = 0;
  int stride_ = 0;  // row length of the sorted pair arrays: max_ rounded up to a multiple of 8
  int n_ = 0;
  std::vector<Seg> segs_;
  std::vector<Pair> pairs_;
  // The pair features again as separate arrays (rows by base), each row sorted by gamma
  // (ascending, ties by segment index), so the search's loops vectorize and can be limited to a
  // gamma window; pidx_ is the other segment of the pair at that position. r is +infinity for
  // pairs that cannot form a triplet (a == b, coincident midpoints).
  std::vector<float> pr_, pq_, ptheta_, pgamma_;
  std::vector<std::uint16_t> pidx_;
  std::vector<std::uint16_t> order_;  // scratch of SetSegments(): one row's sort order
  // Per base, where each of the kGammaBuckets gamma buckets starts in its sorted row (and the
  // row's end): the window lookup of FindBest() without a binary search.
  std::vector<std::uint16_t> bucket_start_;
  std::vector<float> p2_[2];        // FindBest: P2 by row position, for the current base
  std::vector<Sorted> sorted_[2];   // per base direction, the P3 terms of the current base
  std::vector<float> p3_[2];        // P3 by segment index (CountCheaper) or row position (FindBest)
  std::vector<double> rem_[2];      // CountCheaper: the bound minus P2, by segment index
  std::vector<Sorted> base_order_;  // FindBest: the bases in the order they are searched
  // SetSegments: the segments of positive length by log length (ties by index), from which
  // FindBest() merges its base order outward from the model's base length.
  std::vector<std::uint16_t> by_len_;
  int num_by_len_ = 0;
  std::vector<float> scale3_;  // third line's share of the scale sum, by row position
};

}  // namespace tribors
