#pragma once
/// The tools' and firmware's clock for core: std::chrono::steady_clock.

#include <chrono>

#include "core/clock.hpp"

namespace tribors::tools {

class SteadyClock final : public Clock {
 public:
  std::int64_t NowNs() override {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
  }
};

}  // namespace tribors::tools
