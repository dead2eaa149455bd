#include "drivers/io/gpio_timing.hpp"

namespace tribors::io {

Debouncer::Debouncer(std::int64_t debounce_ns, GpioEdge edge, bool active_low, bool initial_raw)
    : debounce_ns_(debounce_ns < 0 ? 0 : debounce_ns),
      edge_(edge),
      active_low_(active_low),
      stable_raw_(initial_raw),
      last_raw_(initial_raw) {}

bool Debouncer::Matches(Edge accepted) const {
  switch (edge_) {
    case GpioEdge::kRising:
      return accepted == Edge::kRising;
    case GpioEdge::kFalling:
      return accepted == Edge::kFalling;
    case GpioEdge::kBoth:
      return accepted != Edge::kNone;
  }
  return false;
}

Debouncer::Edge Debouncer::Update(std::int64_t t_ns, bool raw_level) {
  if (t_ns < latest_ns_) t_ns = latest_ns_;
  latest_ns_ = t_ns;
  const bool window_over = pending_ && t_ns - since_ns_ >= debounce_ns_;
  if (raw_level == last_raw_) return window_over ? Settle() : Edge::kNone;
  // A change. If the pending one has already lasted its window (the re-read came late), it
  // settles first; otherwise it did not last and is a bounce.
  Edge result = Edge::kNone;
  if (window_over) {
    result = Settle();
  } else if (pending_) {
    ++bounces_;
  }
  last_raw_ = raw_level;
  pending_ = true;
  since_ns_ = t_ns;
  if (debounce_ns_ == 0) result = Settle();
  return result;
}

Debouncer::Edge Debouncer::Settle() {
  pending_ = false;
  if (last_raw_ == stable_raw_) {  // the line came back: the change was a glitch
    ++bounces_;
    return Edge::kNone;
  }
  stable_raw_ = last_raw_;
  ++accepted_;
  const Edge edge = level() ? Edge::kRising : Edge::kFalling;
  if (Matches(edge)) ++triggers_;
  return edge;
}

}  // namespace tribors::io
