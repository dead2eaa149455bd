#include "tools/train/statistics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/triplet/triplet_search.hpp"

namespace tribors::tools {
namespace {

constexpr double kPi = std::numbers::pi;

double Period(int param) {
  switch (param) {
    case kTheta2:
    case kTheta3:
      return 2 * kPi;
    case kGamma2:
    case kGamma3:
      return kPi;
    default:
      return 0;  // not periodic
  }
}

}  // namespace

void ParameterStatistics(int param, std::span<const double> values, double* mean, double* sigma) {
  const double period = Period(param);
  const double n = static_cast<double>(values.size());
  if (values.empty()) {
    *mean = 0;
    *sigma = 0;
    return;
  }
  if (period == 0) {
    double s = 0;
    for (double v : values)
      s += v;
    const double mu = s / n;
    double q = 0;
    for (double v : values)
      q += (v - mu) * (v - mu);
    *mean = mu;
    *sigma = std::sqrt(q / n);
    return;
  }
  // Circular mean on the circle of this period, then the RMS of wrapped differences.
  const double k = 2 * kPi / period;
  double c = 0, s = 0;
  for (double v : values) {
    c += std::cos(k * v);
    s += std::sin(k * v);
  }
  double mu = std::atan2(s, c) / k;
  // Back into the parameter's canonical range.
  if (param == kGamma2 || param == kGamma3) {
    while (mu > 0)
      mu -= kPi;
    while (mu <= -kPi)
      mu += kPi;
  } else {
    while (mu < 0)
      mu += 2 * kPi;
    while (mu >= 2 * kPi)
      mu -= 2 * kPi;
  }
  double q = 0;
  for (double v : values) {
    const double d = WrapAngle(v - mu, period);
    q += d * d;
  }
  *mean = mu;
  *sigma = std::sqrt(q / n);
}

void RankTriplets(std::vector<TrainedTriplet>* triplets, int max_triplets) {
  std::vector<TrainedTriplet>& t = *triplets;
  // Rank: likely to be seen, unlikely to be confused. Ties broken by edge ids (deterministic).
  std::sort(t.begin(), t.end(), [](const TrainedTriplet& x, const TrainedTriplet& y) {
    const double sx = x.p_t / (1.0 + x.distinctiveness), sy = y.p_t / (1.0 + y.distinctiveness);
    if (sx != sy) return sx > sy;
    return x.edges < y.edges;
  });
  if (static_cast<int>(t.size()) > max_triplets) t.resize(static_cast<std::size_t>(max_triplets));
  for (std::size_t r = 0; r < t.size(); ++r)
    t[r].rank = static_cast<std::uint32_t>(r);
}

ClassStatistics BuildClassStatistics(std::span<const ImageObservations> images, int num_edges,
                                     const StatisticsOptions& o) {
  ClassStatistics out;
  out.images = static_cast<int>(images.size());
  out.edge_rates.assign(static_cast<std::size_t>(num_edges), 0.0);
  if (images.empty()) return out;
  const double n_images = static_cast<double>(images.size());

  // Per image: the segment matched to each edge, or -1.
  std::vector<std::vector<std::int32_t>> seg_of(images.size(),
                                                std::vector<std::int32_t>(num_edges, -1));
  for (std::size_t i = 0; i < images.size(); ++i)
    for (const auto& m : images[i].matches)
      if (m.edge < static_cast<std::uint32_t>(num_edges) && m.segment < images[i].segments.size())
        seg_of[i][m.edge] = static_cast<std::int32_t>(m.segment);
  for (std::size_t i = 0; i < images.size(); ++i)
    for (int e = 0; e < num_edges; ++e)
      if (seg_of[i][e] >= 0) out.edge_rates[e] += 1.0 / n_images;
  if (out.images < o.min_images) return out;

  std::vector<int> candidates;
  for (int e = 0; e < num_edges; ++e)
    if (out.edge_rates[e] >= o.min_p_t) candidates.push_back(e);

  std::vector<TrainedTriplet> kept;
  std::vector<std::size_t> with_all;  // images where all three are detected
  std::array<std::vector<double>, kNumTripletParams> values;
  for (std::size_t x = 0; x < candidates.size(); ++x)
    for (std::size_t y = x + 1; y < candidates.size(); ++y)
      for (std::size_t z = y + 1; z < candidates.size(); ++z) {
        ++out.candidates;
        const int e3[3] = {candidates[x], candidates[y], candidates[z]};
        with_all.clear();
        for (std::size_t i = 0; i < images.size(); ++i)
          if (seg_of[i][e3[0]] >= 0 && seg_of[i][e3[1]] >= 0 && seg_of[i][e3[2]] >= 0)
            with_all.push_back(i);
        const double p_t = static_cast<double>(with_all.size()) / n_images;
        if (p_t < o.min_p_t || static_cast<int>(with_all.size()) < o.min_images) continue;
        ++out.kept_after_p_t;

        // The ordering with the smallest sum of variances.
        double best_var = INFINITY;
        TrainedTriplet best;
        for (const auto& ord : kOrderings) {
          const int ea = e3[ord[0]], eb = e3[ord[1]], ec = e3[ord[2]];
          for (auto& v : values)
            v.clear();
          std::array<double, 5> abs_sum{};
          bool ok = true;
          for (std::size_t i : with_all) {
            const auto& segs = images[i].segments;
            TripletFeatures f;
            if (!ComputeTriplet(segs[seg_of[i][ea]], segs[seg_of[i][eb]], segs[seg_of[i][ec]],
                                &f)) {
              ok = false;
              break;
            }
            for (int p = 0; p < kNumTripletParams; ++p)
              values[p].push_back(f.p[p]);
            abs_sum[0] += f.l1;
            abs_sum[1] += f.l2;
            abs_sum[2] += f.l3;
            abs_sum[3] += f.d2;
            abs_sum[4] += f.d3;
          }
          if (!ok) continue;
          TripletStats st;
          double var = 0;
          for (int p = 0; p < kNumTripletParams; ++p) {
            ParameterStatistics(p, values[p], &st.mu[p], &st.sigma[p]);
            var += st.sigma[p] * st.sigma[p];
          }
          for (int k = 0; k < 5; ++k)
            st.mu_abs[k] = abs_sum[k] / static_cast<double>(with_all.size());
          st.mu_l1 = st.mu_abs[0];
          if (var < best_var) {
            best_var = var;
            best.edges = {static_cast<std::uint32_t>(ea), static_cast<std::uint32_t>(eb),
                          static_cast<std::uint32_t>(ec)};
            best.stats = st;
          }
        }
        if (!std::isfinite(best_var)) continue;
        bool reliable = true;
        for (int p = 0; p < kNumTripletParams; ++p) {
          const bool orientation = p >= kNumDistanceParams;
          if (best.stats.sigma[p] > (orientation ? o.max_sigma_orientation : o.max_sigma_distance))
            reliable = false;
          best.stats.sigma[p] =
              std::max(best.stats.sigma[p],
                       orientation ? o.sigma_floor_orientation : o.sigma_floor_distance);
        }
        if (!reliable) continue;
        best.p_t = p_t;
        kept.push_back(best);
      }
  out.kept_after_sigma = static_cast<int>(kept.size());

  // Distinctiveness: per image, how many false image triplets are cheaper than the true one.
  TripletSearch search(o.max_segments);
  std::vector<double> false_sum(kept.size(), 0.0);
  std::vector<int> seen(kept.size(), 0);
  for (std::size_t i = 0; i < images.size(); ++i) {
    search.SetSegments(images[i].segments);
    for (std::size_t t = 0; t < kept.size(); ++t) {
      const auto& tr = kept[t];
      const std::int32_t a = seg_of[i][tr.edges[0]], b = seg_of[i][tr.edges[1]],
                         c = seg_of[i][tr.edges[2]];
      if (a < 0 || b < 0 || c < 0 || a >= search.size() || b >= search.size() || c >= search.size())
        continue;
      CostOptions wide = o.cost;
      wide.min_scale = 0;
      wide.max_scale = 1e300;
      const double true_cost = search.Cost(a, b, c, tr.stats, wide);
      if (!std::isfinite(true_cost)) continue;
      false_sum[t] += static_cast<double>(search.CountCheaper(tr.stats, o.cost, true_cost));
      ++seen[t];
    }
  }
  std::vector<TrainedTriplet> pruned;
  for (std::size_t t = 0; t < kept.size(); ++t) {
    kept[t].distinctiveness = seen[t] > 0 ? false_sum[t] / seen[t] : 0.0;
    if (seen[t] > 0 && kept[t].distinctiveness <= o.max_distinctiveness) pruned.push_back(kept[t]);
  }
  RankTriplets(&pruned, o.max_triplets);
  out.kept_after_distinctiveness = static_cast<int>(pruned.size());
  out.triplets = std::move(pruned);
  return out;
}

}  // namespace tribors::tools
