#include "core/lines/collinear_groups.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace tribors {

namespace {
constexpr float kPi = std::numbers::pi_v<float>;
constexpr int kMoments = 6;  // w, sx, sy, sxx, sxy, syy
}  // namespace

CollinearGrouper::CollinearGrouper(std::size_t capacity, const CollinearGroupOptions& options)
    : options_(options),
      cos_angle_(std::cos(options.max_angle_deg * kPi / 180.0f)),
      items_(capacity),
      by_angle_(capacity),
      parent_(capacity),
      slot_(capacity),
      moments_(capacity * kMoments),
      groups_(capacity) {}

std::uint32_t CollinearGrouper::Find(std::uint32_t i) {
  while (parent_[i] != i) {
    parent_[i] = parent_[parent_[i]];
    i = parent_[i];
  }
  return i;
}

bool CollinearGrouper::Joins(std::uint32_t i, std::uint32_t j) const {
  const Item& a = items_[i];
  const Item& b = items_[j];
  const Segment& sa = in_[i];
  const Segment& sb = in_[j];
  // Bright-side normals (segment.hpp: the brighter side is along (dy, -dx) for polarity +1).
  const float nax = a.uy * sa.polarity, nay = -a.ux * sa.polarity;
  const float nbx = b.uy * sb.polarity, nby = -b.ux * sb.polarity;
  if (nax * nbx + nay * nby < cos_angle_) return false;
  const bool a_longer = a.len >= b.len;
  const Item& L = a_longer ? a : b;
  const Segment& sl = a_longer ? sa : sb;
  const Item& S = a_longer ? b : a;
  const Segment& ss = a_longer ? sb : sa;
  const float tol = options_.max_offset_px;
  const auto offset = [&](float x, float y) {
    return std::fabs((x - sl.x1) * -L.uy + (y - sl.y1) * L.ux);
  };
  if (offset(ss.x1, ss.y1) > tol || offset(ss.x2, ss.y2) > tol) return false;
  float t1 = (ss.x1 - sl.x1) * L.ux + (ss.y1 - sl.y1) * L.uy;
  float t2 = (ss.x2 - sl.x1) * L.ux + (ss.y2 - sl.y1) * L.uy;
  if (t2 < t1) std::swap(t1, t2);
  const float gap = std::max(t1 - L.len, -t2);
  return gap <= options_.max_gap_px && gap <= options_.max_gap_ratio * (L.len + S.len);
}

std::span<const SegmentGroup> CollinearGrouper::Group(std::span<const Segment> segments) {
  const std::size_t n = std::min(segments.size(), items_.size());
  in_ = segments.first(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Segment& s = segments[i];
    const float len = s.length();
    Item& it = items_[i];
    it.len = len;
    it.ux = len > 0 ? s.dx() / len : 1.0f;
    it.uy = len > 0 ? s.dy() / len : 0.0f;
    float ang = std::atan2(it.uy, it.ux);
    if (ang < 0) ang += kPi;
    if (ang >= kPi) ang -= kPi;
    it.angle = ang;
    by_angle_[i] = static_cast<std::uint32_t>(i);
    parent_[i] = static_cast<std::uint32_t>(i);
  }
  const auto by_angle_end = by_angle_.begin() + static_cast<std::ptrdiff_t>(n);
  std::sort(by_angle_.begin(), by_angle_end, [&](std::uint32_t x, std::uint32_t y) {
    return items_[x].angle != items_[y].angle ? items_[x].angle < items_[y].angle : x < y;
  });
  const float window = options_.max_angle_deg * kPi / 180.0f;
  const auto unite = [&](std::uint32_t i, std::uint32_t j) {
    if (!Joins(i, j)) return;
    const std::uint32_t ri = Find(i), rj = Find(j);
    if (ri != rj) parent_[std::max(ri, rj)] = std::min(ri, rj);  // root = smallest index
  };
  for (std::size_t p = 0; p < n; ++p) {
    const std::uint32_t i = by_angle_[p];
    const float ai = items_[i].angle;
    for (std::size_t q = p + 1; q < n && items_[by_angle_[q]].angle - ai <= window; ++q)
      unite(i, by_angle_[q]);
    // Across the wrap at 0 = pi: only the segments near pi look at those near 0.
    for (std::size_t q = 0; q < p && items_[by_angle_[q]].angle + kPi - ai <= window; ++q)
      unite(i, by_angle_[q]);
  }

  // Moments of each group, each member a uniform mass along its length.
  for (std::size_t i = 0; i < n; ++i) {
    parent_[i] = Find(static_cast<std::uint32_t>(i));
    std::fill_n(moments_.begin() + static_cast<std::ptrdiff_t>(i * kMoments), kMoments, 0.0);
  }
  for (std::size_t i = 0; i < n; ++i) {
    const Segment& s = segments[i];
    const Item& it = items_[i];
    double* m = &moments_[parent_[i] * kMoments];
    const double w = it.len, mx = s.mid_x(), my = s.mid_y(), spread = w * w / 12.0;
    m[0] += w;
    m[1] += w * mx;
    m[2] += w * my;
    m[3] += w * (mx * mx + spread * it.ux * it.ux);
    m[4] += w * (mx * my + spread * it.ux * it.uy);
    m[5] += w * (my * my + spread * it.uy * it.uy);
  }
  // The fitted line of each group of two or more, stored over its moments as (cx, cy, ux, uy,
  // bad, members); a member off it breaks the group up.
  for (std::size_t i = 0; i < n; ++i) {
    if (parent_[i] != i) continue;
    double* m = &moments_[i * kMoments];
    const double w = std::max(m[0], 1e-9);
    const double cx = m[1] / w, cy = m[2] / w;
    const double cxx = m[3] / w - cx * cx, cxy = m[4] / w - cx * cy, cyy = m[5] / w - cy * cy;
    const double theta = 0.5 * std::atan2(2.0 * cxy, cxx - cyy);
    m[0] = cx, m[1] = cy, m[2] = std::cos(theta), m[3] = std::sin(theta), m[4] = 0, m[5] = 0;
  }
  const float tol = options_.max_offset_px;
  for (std::size_t i = 0; i < n; ++i) {
    double* m = &moments_[parent_[i] * kMoments];
    m[5] += 1;
    const Segment& s = segments[i];
    for (const auto& [x, y] : {std::pair{s.x1, s.y1}, std::pair{s.x2, s.y2}})
      if (std::fabs((x - m[0]) * -m[3] + (y - m[1]) * m[2]) > tol) m[4] = 1;
  }
  std::size_t ng = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t r = parent_[i];
    const double* m = &moments_[r * kMoments];
    const bool alone = m[5] < 2 || m[4] != 0;
    const Segment& s = segments[i];
    if (alone || r == i) {
      slot_[i] = static_cast<std::uint32_t>(ng);
      groups_[ng++] = {s.x1, s.y1, s.x2, s.y2, items_[i].len, static_cast<std::uint32_t>(i), 1};
      if (alone) continue;
    }
    // Members of a group: x1..x2 hold the extreme projections on the fitted line until the end.
    SegmentGroup& g = groups_[slot_[r]];
    float t1 = static_cast<float>((s.x1 - m[0]) * m[2] + (s.y1 - m[1]) * m[3]);
    float t2 = static_cast<float>((s.x2 - m[0]) * m[2] + (s.y2 - m[1]) * m[3]);
    if (t2 < t1) std::swap(t1, t2);
    if (r == i) {
      g.x1 = t1, g.x2 = t2;
      continue;
    }
    g.x1 = std::min(g.x1, t1), g.x2 = std::max(g.x2, t2);
    g.support_px += items_[i].len;
    ++g.members;
    if (items_[i].len > items_[g.first].len) g.first = static_cast<std::uint32_t>(i);
  }
  for (std::size_t k = 0; k < ng; ++k) {
    SegmentGroup& g = groups_[k];
    if (g.members < 2) continue;
    const double* m = &moments_[parent_[g.first] * kMoments];
    double ux = m[2], uy = m[3];
    const Item& lead = items_[g.first];
    float t1 = g.x1, t2 = g.x2;
    if (ux * lead.ux + uy * lead.uy < 0) {  // along the lead member's direction
      ux = -ux, uy = -uy;
      std::swap(t1, t2);
      t1 = -t1, t2 = -t2;
    }
    g.x1 = static_cast<float>(m[0] + t1 * ux), g.y1 = static_cast<float>(m[1] + t1 * uy);
    g.x2 = static_cast<float>(m[0] + t2 * ux), g.y2 = static_cast<float>(m[1] + t2 * uy);
    g.support_px = std::min(g.support_px, t2 - t1);
  }
  return {groups_.data(), ng};
}

}  // namespace tribors
