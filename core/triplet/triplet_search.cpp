#include "core/triplet/triplet_search.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#ifdef __SSE2__
#include <immintrin.h>
#endif

namespace tribors {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr float kInfF = std::numeric_limits<float>::infinity();

float Finite(float x) {
  return std::isfinite(x) ? x : 0.0f;
}

}  // namespace

TripletSearch::TripletSearch(int max_segments)
    : max_(std::clamp(max_segments, 0, 65535)),
      stride_((max_ + 7) / 8 * 8),
      segs_(static_cast<std::size_t>(max_)),
      pairs_(static_cast<std::size_t>(max_) * static_cast<std::size_t>(max_)) {
  for (int d = 0; d < 2; ++d) {
    sorted_[d].resize(static_cast<std::size_t>(max_));
    p3_[d].resize(static_cast<std::size_t>(stride_));
    p2_[d].resize(static_cast<std::size_t>(stride_));
    rem_[d].resize(static_cast<std::size_t>(max_));
  }
  scale3_.resize(static_cast<std::size_t>(stride_));
  base_order_.resize(static_cast<std::size_t>(max_));
  by_len_.resize(static_cast<std::size_t>(max_));
  const std::size_t padded = static_cast<std::size_t>(max_) * static_cast<std::size_t>(stride_);
  for (auto* v : {&pr_, &pq_, &ptheta_, &pgamma_})
    v->resize(padded);
  pidx_.resize(padded);
  order_.resize(static_cast<std::size_t>(max_));
  bucket_start_.resize(static_cast<std::size_t>(max_) * (kGammaBuckets + 1));
}

bool TripletSearch::SetSegments(std::span<const Line2> segments) {
  n_ = static_cast<int>(std::min<std::size_t>(segments.size(), static_cast<std::size_t>(max_)));
  for (int i = 0; i < n_; ++i) {
    const Line2& l = segments[i];
    Seg& s = segs_[i];
    s.mx = 0.5 * (l.x1 + l.x2);
    s.my = 0.5 * (l.y1 + l.y2);
    s.len = std::sqrt((l.x2 - l.x1) * (l.x2 - l.x1) + (l.y2 - l.y1) * (l.y2 - l.y1));
    s.phi = PositiveMod(std::atan2(l.y2 - l.y1, l.x2 - l.x1), kPi);
    s.log_len = s.len > 0 ? static_cast<float>(std::log(s.len)) : 0.0f;
  }
  num_by_len_ = 0;
  for (int i = 0; i < n_; ++i)
    if (segs_[i].len > 0) by_len_[num_by_len_++] = static_cast<std::uint16_t>(i);
  std::sort(by_len_.begin(), by_len_.begin() + num_by_len_, [&](std::uint16_t x, std::uint16_t y) {
    const float lx = segs_[x].log_len, ly = segs_[y].log_len;
    return lx != ly ? lx < ly : x < y;
  });
  const int n8 = padded_size();
  for (int a = 0; a < n_; ++a) {
    const std::size_t row = static_cast<std::size_t>(a) * stride_;
    for (int b = 0; b < n_; ++b) {
      Pair& p = pairs_[static_cast<std::size_t>(a) * max_ + b];
      const double vx = segs_[b].mx - segs_[a].mx, vy = segs_[b].my - segs_[a].my;
      p.dist = static_cast<float>(std::sqrt(vx * vx + vy * vy));
      p.alpha = static_cast<float>(std::atan2(vy, vx));
      const double g = PositiveMod(segs_[b].phi - segs_[a].phi, kPi);
      p.gamma = static_cast<float>(g > 0.0 ? g - kPi : 0.0);
      const double la = segs_[a].len;
      p.r = la > 0 ? static_cast<float>(segs_[b].len / la) : 0.0f;
      p.q = la > 0 ? static_cast<float>(p.dist / la) : 0.0f;
      p.theta = static_cast<float>(PositiveMod(p.alpha - segs_[a].phi, kTwoPi));
      order_[b] = static_cast<std::uint16_t>(b);
    }
    // The row in gamma order (std::sort does not allocate).
    std::sort(order_.begin(), order_.begin() + n_, [&](std::uint16_t x, std::uint16_t y) {
      // NaN (from a non-finite segment) sorts as 0: the order stays strict and weak.
      const Pair* pa = &pairs_[static_cast<std::size_t>(a) * max_];
      const float gx = Finite(pa[x].gamma), gy = Finite(pa[y].gamma);
      return gx != gy ? gx < gy : x < y;
    });
    for (int j = 0; j < n_; ++j) {
      const int b = order_[j];
      const Pair& p = pair(a, b);
      const std::size_t i = row + j;
      const bool usable = a != b && p.dist > 0.0f && segs_[a].len > 0 && std::isfinite(p.gamma);
      pr_[i] = usable ? p.r : std::numeric_limits<float>::infinity();
      pq_[i] = p.q;
      ptheta_[i] = p.theta;
      pgamma_[i] = Finite(p.gamma);
      pidx_[i] = static_cast<std::uint16_t>(b);
    }
    // Padding to a multiple of 8: pairs of the base with itself, which never qualify.
    for (int j = n_; j < n8; ++j) {
      const std::size_t i = row + j;
      pr_[i] = std::numeric_limits<float>::infinity();
      pq_[i] = ptheta_[i] = pgamma_[i] = 0.0f;
      pidx_[i] = static_cast<std::uint16_t>(a);
    }
    // Where each gamma bucket starts in the sorted row (bucket indices ascend with gamma).
    std::uint16_t* start = &bucket_start_[static_cast<std::size_t>(a) * (kGammaBuckets + 1)];
    int j = 0;
    for (int q = 0; q <= kGammaBuckets; ++q) {
      while (j < n_ && GammaBucket(pgamma_[row + j]) < q)
        ++j;
      start[q] = static_cast<std::uint16_t>(j);
    }
  }
  return segments.size() <= static_cast<std::size_t>(max_);
}

void TripletSearch::Terms(int a, int x, int slot, const TripletStats& m, const CostOptions& o,
                          double* t) const {
  const Seg& sa = segs_[a];
  const Pair& p = pair(a, x);
  if (!(sa.len > 0.0) || !(p.dist > 0.0f)) {
    t[0] = t[1] = kInf;
    return;
  }
  // Only the theta term depends on the base direction.
  const int ir = slot == 0 ? kR2 : kR3, iq = slot == 0 ? kQ2 : kQ3;
  const int it = slot == 0 ? kTheta2 : kTheta3, ig = slot == 0 ? kGamma2 : kGamma3;
  const double r = segs_[x].len / sa.len;
  const double q = p.dist / sa.len;
  const double distance = o.distance_weight * (std::abs(r - m.mu[ir]) / m.sigma[ir] +
                                               std::abs(q - m.mu[iq]) / m.sigma[iq]);
  const double gamma = std::abs(WrapAngle(p.gamma - m.mu[ig], kPi)) / m.sigma[ig];
  for (int dir = 0; dir < 2; ++dir) {
    const double theta = PositiveMod(p.alpha - sa.phi - dir * kPi, kTwoPi);
    t[dir] = distance + o.orientation_weight *
                            (std::abs(WrapAngle(theta - m.mu[it], kTwoPi)) / m.sigma[it] + gamma);
  }
}

double TripletSearch::Cost(int a, int b, int c, const TripletStats& m, const CostOptions& o,
                           double* scale) const {
  if (a == b || a == c || b == c) return kInf;
  const std::array<double, 5> obs{segs_[a].len, segs_[b].len, segs_[c].len, pair(a, b).dist,
                                  pair(a, c).dist};
  double s = 0;
  int k = 0;
  for (int i = 0; i < 5; ++i)
    if (m.mu_abs[i] > 0) {
      s += obs[i] / m.mu_abs[i];
      ++k;
    }
  s = k > 0 ? s / k : 1.0;
  if (scale) *scale = s;
  if (!(s >= o.min_scale && s <= o.max_scale)) return kInf;
  double t2[2], t3[2];
  Terms(a, b, 0, m, o, t2);
  Terms(a, c, 1, m, o, t3);
  double best = kInf;
  for (int dir = 0; dir < 2; ++dir)
    best = std::min(best, t2[dir] + t3[dir]);
  return best;
}

void TripletSearch::SortThirds(int a, const bool* dirs, const TripletStats& m, const CostOptions& o,
                               float below, int* valid) {
  valid[0] = valid[1] = 0;
  for (int c = 0; c < n_; ++c) {
    double t[2] = {kInf, kInf};
    if (c != a) Terms(a, c, 1, m, o, t);
    for (int dir = 0; dir < 2; ++dir) {
      if (!dirs[dir]) continue;
      const float tf = static_cast<float>(t[dir]);
      p3_[dir][c] = tf;
      if (c != a && tf < below) sorted_[dir][valid[dir]++] = {tf, static_cast<std::uint16_t>(c)};
    }
  }
  for (int dir = 0; dir < 2; ++dir)
    if (dirs[dir])
      std::sort(sorted_[dir].begin(), sorted_[dir].begin() + valid[dir],
                [](const Sorted& x, const Sorted& y) { return x.cost < y.cost; });
}

std::int64_t TripletSearch::CountCheaper(const TripletStats& m, const CostOptions& o,
                                         double bound) {
  // Every term is >= 0, so a triplet below `bound` has its second line's term below it, and its
  // third line's term below bound minus that: a base without such a second line is skipped
  // before its third lines are computed, and only third lines below `bound` are sorted.
  const float below = static_cast<float>(bound);
  std::int64_t count = 0;
  for (int a = 0; a < n_; ++a) {
    bool any[2] = {false, false};
    for (int b = 0; b < n_; ++b) {
      double t[2] = {kInf, kInf};
      if (b != a) Terms(a, b, 0, m, o, t);
      for (int dir = 0; dir < 2; ++dir) {
        rem_[dir][b] = bound - t[dir];
        any[dir] = any[dir] || rem_[dir][b] > 0;
      }
    }
    if (!any[0] && !any[1]) continue;
    // Only the directions some second line qualifies in are needed (the union below needs both,
    // and then both qualify).
    int valid[2];
    SortThirds(a, any, m, o, below, valid);
    for (int b = 0; b < n_; ++b) {
      if (b == a) continue;
      const double rem[2] = {rem_[0][b], rem_[1][b]};
      if (rem[0] > 0 && rem[1] > 0) {
        // Both base directions can qualify (only near the seam): count the union exactly.
        for (int c = 0; c < n_; ++c)
          if (c != a && c != b && (p3_[0][c] < rem[0] || p3_[1][c] < rem[1])) ++count;
        continue;
      }
      for (int dir = 0; dir < 2; ++dir) {
        if (!(rem[dir] > 0)) continue;
        const auto& s = sorted_[dir];
        const auto end = s.begin() + valid[dir];
        const auto it = std::lower_bound(s.begin(), end, static_cast<float>(rem[dir]),
                                         [](const Sorted& e, float v) { return e.cost < v; });
        std::int64_t k = it - s.begin();
        if (p3_[dir][b] < static_cast<float>(rem[dir])) --k;  // c == b is not a triplet
        count += k;
      }
    }
  }
  return count;
}

namespace {

/// The second- or third-line terms of one base against a row of pairs, for both base directions
/// (the search's inner loop; branch-free so that it vectorizes). w: mu_r, mu_q, mu_theta,
/// mu_gamma, then the weights divided by sigma. Returns the minima through min0/min1. The minima
/// are kept per lane of 8 so that the compiler vectorizes them too (a single running minimum is
/// a reduction it may not reorder); min over lanes gives the same value as a sequential scan.
inline __attribute__((always_inline)) void RowTermsBody(
    const float* __restrict r, const float* __restrict q, const float* __restrict theta,
    const float* __restrict gamma, int n, const float* w, float* __restrict out0,
    float* __restrict out1, float* min0, float* min1) {
  constexpr float kPiF = static_cast<float>(kPi), kTwoPiF = static_cast<float>(kTwoPi);
  constexpr int kLanes = 8;
  const float mr = w[0], mq = w[1], mt = w[2], mg = w[3], wr = w[4], wq = w[5], wt = w[6],
              wg = w[7];
  const auto term = [&](int i, float* t0, float* t1) {
    float dg = gamma[i] - mg;  // in (-pi, pi): wrap to [-pi/2, pi/2]
    dg -= kPiF * static_cast<float>(dg > 0.5f * kPiF);
    dg += kPiF * static_cast<float>(dg < -0.5f * kPiF);
    const float common = std::fabs(r[i] - mr) * wr + std::fabs(q[i] - mq) * wq + std::fabs(dg) * wg;
    float d0 = theta[i] - mt;  // in (-2 pi, 2 pi): wrap to [-pi, pi]
    d0 -= kTwoPiF * static_cast<float>(d0 > kPiF);
    d0 += kTwoPiF * static_cast<float>(d0 < -kPiF);
    // The flipped base adds pi: the wrapped difference moves by pi the other way.
    const float d1 = d0 - kPiF + kTwoPiF * static_cast<float>(d0 <= 0.0f);
    *t0 = common + std::fabs(d0) * wt;
    *t1 = common + std::fabs(d1) * wt;
  };
  float m0[kLanes], m1[kLanes];
  for (int j = 0; j < kLanes; ++j)
    m0[j] = m1[j] = kInfF;
  const int whole = n - n % kLanes;
  for (int i = 0; i < whole; i += kLanes) {
    for (int j = 0; j < kLanes; ++j) {
      float t0, t1;
      term(i + j, &t0, &t1);
      out0[i + j] = t0;
      out1[i + j] = t1;
      m0[j] = t0 < m0[j] ? t0 : m0[j];
      m1[j] = t1 < m1[j] ? t1 : m1[j];
    }
  }
  for (int i = whole; i < n; ++i) {
    term(i, &out0[i], &out1[i]);
    m0[0] = out0[i] < m0[0] ? out0[i] : m0[0];
    m1[0] = out1[i] < m1[0] ? out1[i] : m1[0];
  }
  float a = kInfF, b = kInfF;
  for (int j = 0; j < kLanes; ++j) {
    a = m0[j] < a ? m0[j] : a;
    b = m1[j] < b ? m1[j] : b;
  }
  *min0 = a;
  *min1 = b;
}

void RowTermsPortable(const float* r, const float* q, const float* theta, const float* gamma, int n,
                      const float* w, float* out0, float* out1, float* min0, float* min1) {
  RowTermsBody(r, q, theta, gamma, n, w, out0, out1, min0, min1);
}

#if defined(__x86_64__) && !defined(TRIBORS_NO_AVX2)
#define TRIBORS_ROW_TERMS_AVX2 1
/// The same operations, 8 floats wide, written out with intrinsics (the auto-vectorized body
/// re-checked pointer aliasing and re-broadcast its constants in every block: about four times
/// the instructions). Same operations in the same order and no FMA: the results are
/// bit-identical to the portable version, so a model matches the same way on every x86-64
/// machine.
__attribute__((target("avx2"))) void RowTermsAvx2(const float* r, const float* q,
                                                  const float* theta, const float* gamma, int n,
                                                  const float* w, float* out0, float* out1,
                                                  float* min0, float* min1) {
  const int whole = n - n % 8;
  const __m256 pi = _mm256_set1_ps(static_cast<float>(kPi));
  const __m256 two_pi = _mm256_set1_ps(static_cast<float>(kTwoPi));
  const __m256 half_pi = _mm256_set1_ps(0.5f * static_cast<float>(kPi));
  const __m256 neg_half_pi = _mm256_set1_ps(-0.5f * static_cast<float>(kPi));
  const __m256 neg_pi = _mm256_set1_ps(-static_cast<float>(kPi));
  const __m256 zero = _mm256_setzero_ps();
  const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
  const __m256 mr = _mm256_set1_ps(w[0]), mq = _mm256_set1_ps(w[1]), mt = _mm256_set1_ps(w[2]),
               mg = _mm256_set1_ps(w[3]), wr = _mm256_set1_ps(w[4]), wq = _mm256_set1_ps(w[5]),
               wt = _mm256_set1_ps(w[6]), wg = _mm256_set1_ps(w[7]);
  __m256 m0 = _mm256_set1_ps(kInfF), m1 = m0;
  for (int i = 0; i < whole; i += 8) {
    __m256 dg = _mm256_sub_ps(_mm256_loadu_ps(gamma + i), mg);
    dg = _mm256_sub_ps(dg, _mm256_and_ps(_mm256_cmp_ps(dg, half_pi, _CMP_GT_OQ), pi));
    dg = _mm256_add_ps(dg, _mm256_and_ps(_mm256_cmp_ps(dg, neg_half_pi, _CMP_LT_OQ), pi));
    const __m256 common = _mm256_add_ps(
        _mm256_add_ps(
            _mm256_mul_ps(_mm256_and_ps(_mm256_sub_ps(_mm256_loadu_ps(r + i), mr), abs_mask), wr),
            _mm256_mul_ps(_mm256_and_ps(_mm256_sub_ps(_mm256_loadu_ps(q + i), mq), abs_mask), wq)),
        _mm256_mul_ps(_mm256_and_ps(dg, abs_mask), wg));
    __m256 d0 = _mm256_sub_ps(_mm256_loadu_ps(theta + i), mt);
    d0 = _mm256_sub_ps(d0, _mm256_and_ps(_mm256_cmp_ps(d0, pi, _CMP_GT_OQ), two_pi));
    d0 = _mm256_add_ps(d0, _mm256_and_ps(_mm256_cmp_ps(d0, neg_pi, _CMP_LT_OQ), two_pi));
    const __m256 d1 = _mm256_add_ps(_mm256_sub_ps(d0, pi),
                                    _mm256_and_ps(_mm256_cmp_ps(d0, zero, _CMP_LE_OQ), two_pi));
    const __m256 t0 = _mm256_add_ps(common, _mm256_mul_ps(_mm256_and_ps(d0, abs_mask), wt));
    const __m256 t1 = _mm256_add_ps(common, _mm256_mul_ps(_mm256_and_ps(d1, abs_mask), wt));
    _mm256_storeu_ps(out0 + i, t0);
    _mm256_storeu_ps(out1 + i, t1);
    m0 = _mm256_min_ps(t0, m0);  // t0 < m0 ? t0 : m0, as the portable body
    m1 = _mm256_min_ps(t1, m1);
  }
  float lanes0[8], lanes1[8];
  _mm256_storeu_ps(lanes0, m0);
  _mm256_storeu_ps(lanes1, m1);
  float tail0 = kInfF, tail1 = kInfF;
  if (whole < n)
    RowTermsBody(r + whole, q + whole, theta + whole, gamma + whole, n - whole, w, out0 + whole,
                 out1 + whole, &tail0, &tail1);
  float a = tail0, b = tail1;
  for (int j = 0; j < 8; ++j) {
    a = lanes0[j] < a ? lanes0[j] : a;
    b = lanes1[j] < b ? lanes1[j] : b;
  }
  *min0 = a;
  *min1 = b;
}
#endif

/// Whether any c in [c0, c0 + 8) has a third-line term below `lim` and a scale share in
/// [lo, hi] (lets the third-line scan skip eight at a time).
inline bool AnyCandidate8(const float* p3, const float* sc, float lim, float lo, float hi) {
#ifdef __SSE2__
  const __m128 l = _mm_set1_ps(lim), vlo = _mm_set1_ps(lo), vhi = _mm_set1_ps(hi);
  const auto ok = [&](int j) {
    const __m128 x = _mm_loadu_ps(p3 + j), s = _mm_loadu_ps(sc + j);
    return _mm_and_ps(_mm_cmplt_ps(x, l), _mm_and_ps(_mm_cmpge_ps(s, vlo), _mm_cmple_ps(s, vhi)));
  };
  return _mm_movemask_ps(_mm_or_ps(ok(0), ok(4))) != 0;
#else
  int any = 0;
  for (int j = 0; j < 8; ++j)
    any |= static_cast<int>(p3[j] < lim && sc[j] >= lo && sc[j] <= hi);
  return any != 0;
#endif
}

/// Whether any of x[0..8) is below `t`.
inline bool AnyBelow8(const float* x, float t) {
#ifdef __SSE2__
  const __m128 l = _mm_set1_ps(t);
  return _mm_movemask_ps(_mm_or_ps(_mm_cmplt_ps(_mm_loadu_ps(x), l),
                                   _mm_cmplt_ps(_mm_loadu_ps(x + 4), l))) != 0;
#else
  int any = 0;
  for (int j = 0; j < 8; ++j)
    any |= static_cast<int>(x[j] < t);
  return any != 0;
#endif
}

using RowTermsFn = void (*)(const float*, const float*, const float*, const float*, int,
                            const float*, float*, float*, float*, float*);

RowTermsFn ChooseRowTerms() {
#ifdef TRIBORS_ROW_TERMS_AVX2
  __builtin_cpu_init();  // may run before libgcc's own constructor
  if (__builtin_cpu_supports("avx2")) return RowTermsAvx2;
#endif
  return RowTermsPortable;
}

/// Chosen once, at start-up (static initialization), for the CPU the process runs on.
const RowTermsFn RowTerms = ChooseRowTerms();

}  // namespace

void TripletSearch::SetGammaSpans(double mu_gamma, double half_width, GammaSpans* g) {
  g->half_width = half_width;
  g->spans = 0;
  // A window as wide as the period holds everything (also for an infinite or NaN width).
  if (!(half_width < 0.5 * kPi - 1e-3)) {
    g->spans = -1;
    return;
  }
  // Widened for the float rounding of the search's gamma difference and its weighting.
  const double h = half_width * (1 + 1e-4) + 1e-5;
  // gamma lies in (-pi, 0]; the window wraps modulo pi into at most two spans (it is narrower
  // than pi). Whole buckets are taken: a superset.
  for (int shift = -1; shift <= 1; ++shift) {
    const double lo = std::max(-kPi, mu_gamma - h + shift * kPi);
    const double hi = std::min(0.0, mu_gamma + h + shift * kPi);
    if (!(lo <= hi)) continue;
    g->bucket[g->spans][0] = GammaBucket(static_cast<float>(lo));
    g->bucket[g->spans][1] = GammaBucket(static_cast<float>(hi));
    ++g->spans;
  }
}

int TripletSearch::GammaWindow(int a, const GammaSpans& g, int (*ranges)[2]) const {
  const int n8 = padded_size();
  if (g.spans < 0) {
    ranges[0][0] = 0;
    ranges[0][1] = n8;
    return 1;
  }
  const std::uint16_t* start = &bucket_start_[static_cast<std::size_t>(a) * (kGammaBuckets + 1)];
  int count = 0;
  for (int i = 0; i < g.spans; ++i) {
    // Rounded out to whole blocks of 8 (the padding makes that safe), so that the loops over
    // a range have no scalar tail; ranges that then touch are merged.
    const int b = start[g.bucket[i][0]] / 8 * 8;
    const int e = std::min(n8, (start[g.bucket[i][1] + 1] + 7) / 8 * 8);
    if (b >= e) continue;
    if (count > 0 && b <= ranges[count - 1][1]) {
      ranges[count - 1][1] = std::max(ranges[count - 1][1], e);
      continue;
    }
    ranges[count][0] = b;
    ranges[count][1] = e;
    ++count;
  }
  return count;
}

int TripletSearch::OrderBases(float log_inv, bool gate) {
  int bases = 0;
  if (!gate) {
    for (int a = 0; a < n_; ++a)
      if (segs_[a].len > 0) base_order_[bases++] = {0.0f, static_cast<std::uint16_t>(a)};
    return bases;
  }
  // log len + log_inv is non-decreasing along by_len_ (float addition is monotone): the keys
  // grow outward from where it turns non-negative, so the two sides merge into key order.
  const auto sum = [&](int i) { return segs_[by_len_[i]].log_len + log_inv; };
  int right = static_cast<int>(
      std::partition_point(by_len_.begin(), by_len_.begin() + num_by_len_,
                           [&](std::uint16_t x) { return segs_[x].log_len + log_inv < 0.0f; }) -
      by_len_.begin());
  int left = right - 1;
  while (left >= 0 || right < num_by_len_) {
    const bool take_left = right >= num_by_len_ || (left >= 0 && -sum(left) <= sum(right));
    const int i = take_left ? left-- : right++;
    base_order_[bases++] = {std::fabs(sum(i)), by_len_[i]};
  }
  // Equal keys by index, as a sort by (key, index) orders them (the sequence is already in key
  // order, so this moves only within runs of equal keys).
  for (int i = 1; i < bases; ++i) {
    const Sorted x = base_order_[i];
    int j = i;
    for (; j > 0 && base_order_[j - 1].cost == x.cost && base_order_[j - 1].index > x.index; --j)
      base_order_[j] = base_order_[j - 1];
    base_order_[j] = x;
  }
  return bases;
}

int TripletSearch::FindBest(const TripletStats& m, const CostOptions& o,
                            std::span<TripletMatch> out, double max_cost) {
  const int k = static_cast<int>(out.size());
  if (k == 0) return 0;
  float w[16];
  for (int slot = 0; slot < 2; ++slot) {
    const int ir = slot == 0 ? kR2 : kR3, iq = slot == 0 ? kQ2 : kQ3;
    const int it = slot == 0 ? kTheta2 : kTheta3, ig = slot == 0 ? kGamma2 : kGamma3;
    float* s = w + slot * 8;
    s[0] = static_cast<float>(m.mu[ir]);
    s[1] = static_cast<float>(m.mu[iq]);
    s[2] = static_cast<float>(m.mu[it]);
    s[3] = static_cast<float>(m.mu[ig]);
    s[4] = static_cast<float>(o.distance_weight / m.sigma[ir]);
    s[5] = static_cast<float>(o.distance_weight / m.sigma[iq]);
    s[6] = static_cast<float>(o.orientation_weight / m.sigma[it]);
    s[7] = static_cast<float>(o.orientation_weight / m.sigma[ig]);
  }
  // The scale of Eq. 3 is the mean of five ratios (segment lengths and pair distances over the
  // model's absolute ones); its parts per base, second and third line let the c loop skip
  // triplets outside the scale range before the exact Cost() (which decides, in double).
  double inv_abs[5];
  int used = 0;
  for (int i = 0; i < 5; ++i) {
    inv_abs[i] = m.mu_abs[i] > 0 ? 1.0 / m.mu_abs[i] : 0.0;
    used += m.mu_abs[i] > 0 ? 1 : 0;
  }
  const bool gate = used > 0;
  const double lo = o.min_scale * used * (1 - 1e-9), hi = o.max_scale * used * (1 + 1e-9);
  const float slack = static_cast<float>(1e-5 * (hi + 1.0));  // float rounding of the shares
  int found = 0;                                              // out[0..found) kept sorted by cost
  // The cost to beat: the k-th best so far (max_cost until k are found), and what a (b, dir) or
  // c term must stay under to possibly beat it (float slack: the terms are floats, Cost() is
  // double). Both change only when a triplet is kept.
  double worst = max_cost;
  float limit = 0;
  const auto update_bound = [&]() {
    worst = found < k ? max_cost : std::min(max_cost, static_cast<double>(out[found - 1].cost));
    limit = static_cast<float>(worst * 1.0001 + 1e-4);
  };
  update_bound();
  // Gamma windows of the current base: position ranges of its sorted row (at most two each),
  // from the buckets of the second- and third-line windows.
  int win2[3][2], win3[3][2];
  GammaSpans spans2, spans3;
  // The model's gammas as windows see them: any representative modulo pi is one (a model file's
  // mu need only be finite).
  const double mu_gamma2 = PositiveMod(m.mu[kGamma2], kPi) - kPi;
  const double mu_gamma3 = PositiveMod(m.mu[kGamma3], kPi) - kPi;
  // Bases whose length fits the model's base length best come first: their triplets tend to be
  // the cheap ones, so the bound (and with it the gamma windows) tightens early. The order only
  // changes which of equally cheap triplets is kept.
  const int bases =
      OrderBases(gate && inv_abs[0] > 0 ? static_cast<float>(std::log(inv_abs[0])) : 0.0f, gate);
  for (int ia = 0; ia < bases; ++ia) {
    const int a = base_order_[ia].index;
    const std::size_t row = static_cast<std::size_t>(a) * stride_;
    // Second-line terms of this base against the pairs whose gamma term alone stays under the
    // bound (outside the window the term is at least the bound: those pairs cannot qualify).
    if (const double hw = limit / w[7]; hw != spans2.half_width)
      SetGammaSpans(mu_gamma2, hw, &spans2);
    const int n2 = GammaWindow(a, spans2, win2);
    float min2[2] = {kInfF, kInfF};
    for (int i = 0; i < n2; ++i) {
      const std::size_t j = row + win2[i][0];
      float m0, m1;
      RowTerms(&pr_[j], &pq_[j], &ptheta_[j], &pgamma_[j], win2[i][1] - win2[i][0], w,
               p2_[0].data() + win2[i][0], p2_[1].data() + win2[i][0], &m0, &m1);
      min2[0] = std::min(min2[0], m0);
      min2[1] = std::min(min2[1], m1);
    }
    // Third-line terms are >= 0: a base whose best second line already costs too much is out.
    const float best2 = std::min(min2[0], min2[1]);
    if (!(best2 < limit)) continue;
    // A third line must stay under the bound minus the cheapest second line.
    if (const double hw = (limit - best2) / w[15]; hw != spans3.half_width)
      SetGammaSpans(mu_gamma3, hw, &spans3);
    const int n3 = GammaWindow(a, spans3, win3);
    float min3[2] = {kInfF, kInfF};
    for (int i = 0; i < n3; ++i) {
      const std::size_t j = row + win3[i][0];
      float m0, m1;
      RowTerms(&pr_[j], &pq_[j], &ptheta_[j], &pgamma_[j], win3[i][1] - win3[i][0], w + 8,
               p3_[0].data() + win3[i][0], p3_[1].data() + win3[i][0], &m0, &m1);
      min3[0] = std::min(min3[0], m0);
      min3[1] = std::min(min3[1], m1);
    }
    if (!(std::min(min2[0] + min3[0], min2[1] + min3[1]) < limit)) continue;
    const double scale_a = segs_[a].len * inv_abs[0];
    // The third line's share of the scale sum by row position (floats, for the 8-wide test;
    // Cost() checks the scale exactly), and its maximum: a (base, second line) pair whose sum is
    // out of range whatever the third line is skipped before its third-line scan.
    float* sc = scale3_.data();
    double max_scale_c = 0;
    for (int i = 0; i < n3; ++i)
      for (int j = win3[i][0]; j < win3[i][1]; ++j) {
        const int c = pidx_[row + j];
        const double v = gate ? segs_[c].len * inv_abs[2] + pair(a, c).dist * inv_abs[4] : 0.0;
        sc[j] = static_cast<float>(v);
        max_scale_c = std::max(max_scale_c, v);
      }
    for (int i2 = 0; i2 < n2; ++i2)
      for (int j2 = win2[i2][0]; j2 < win2[i2][1]; ++j2) {
        if (j2 % 8 == 0) {  // ranges are whole blocks of 8: skip blocks without a second line
          const float bound = limit;
          const auto under = [&](int dir) {  // what p2 + min3 < bound needs, with float slack
            return bound - min3[dir] + 1e-6f * (std::fabs(bound) + 1.0f);
          };
          if (!AnyBelow8(&p2_[0][j2], under(0)) && !AnyBelow8(&p2_[1][j2], under(1))) {
            j2 += 7;
            continue;
          }
        }
        const int b = pidx_[row + j2];
        for (int dir = 0; dir < 2; ++dir) {
          const float p2 = p2_[dir][j2];
          if (!(p2 + min3[dir] < limit)) continue;
          const double scale_ab =
              scale_a + segs_[b].len * inv_abs[1] + pair(a, b).dist * inv_abs[3];
          if (gate && (scale_ab > hi || scale_ab + max_scale_c < lo)) continue;
          // The window of the third line's scale share, widened for float rounding (Cost()
          // applies the exact scale gate).
          const float sc_lo = gate ? static_cast<float>(lo - scale_ab) - slack : -kInfF;
          const float sc_hi = gate ? static_cast<float>(hi - scale_ab) + slack : kInfF;
          const float* p3 = p3_[dir].data();
          float lim = limit - p2;
          for (int i3 = 0; i3 < n3; ++i3) {
            const int begin = win3[i3][0], end = win3[i3][1];
            for (int j = begin; j < end; ++j) {
              if ((j - begin) % 8 == 0 && j + 8 <= end &&
                  !AnyCandidate8(p3 + j, sc + j, lim, sc_lo, sc_hi)) {
                j += 7;  // none of these eight thirds can make it
                continue;
              }
              if (!(p3[j] < lim && sc[j] >= sc_lo && sc[j] <= sc_hi)) continue;
              const int c = pidx_[row + j];
              if (c == b) continue;
              double scale = 1;
              const double cost = Cost(a, b, c, m, o, &scale);
              if (!(cost < worst)) continue;
              bool duplicate = false;  // the other base direction may have inserted it already
              for (int f = 0; f < found; ++f)
                if (out[f].a == a && out[f].b == b && out[f].c == c) duplicate = true;
              if (duplicate) continue;
              int pos = found < k ? found++ : k - 1;
              while (pos > 0 && out[pos - 1].cost > cost) {
                out[pos] = out[pos - 1];
                --pos;
              }
              out[pos] = {static_cast<std::uint16_t>(a), static_cast<std::uint16_t>(b),
                          static_cast<std::uint16_t>(c), static_cast<float>(cost),
                          static_cast<float>(scale)};
              update_bound();
              lim = limit - p2;
            }
          }
        }
      }
  }
  return found;
}

}  // namespace tribors
