// Soak of the cell loop (tests/support/cell_soak.hpp): the Cell in-process on a fast looping
// replay, one PLC client running the Modbus trigger handshake for every cycle and two more
// polling the status registers at 1 kHz. Prints cycles, RSS after warm-up and at the end,
// allocations per cycle, Modbus requests sent / answered, trigger-to-result latency at the start
// and at the end; exits 1 when a criterion fails (RSS growth <= 1 MiB, 0 allocations, every
// request answered, one result per trigger, no fault, latency at the end <= 2 x start + 2 ms).
//
//   build/release/tests/cell_soak_bench [cycles=200000] [--real-every N=10] [--pollers N=2]
//                                       [--warmup N=1000] [--quiet-results 0|1]
//
// --real-every 1 recognizes a real cube frame in every cycle (about 8 ms per cycle: 200,000
// cycles take about half an hour); the default mixes in empty-scene frames (see cell_soak.hpp).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "tests/support/cell_soak.hpp"

int main(int argc, char** argv) {
  using namespace tribors::test;
  SoakOptions o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&](int* out) {
      if (i + 1 >= argc) return false;
      *out = std::atoi(argv[++i]);
      return true;
    };
    bool ok = true;
    if (a == "--real-every")
      ok = value(&o.real_every) && o.real_every >= 1;
    else if (a == "--pollers")
      ok = value(&o.pollers) && o.pollers >= 0;
    else if (a == "--warmup")
      ok = value(&o.warmup_cycles) && o.warmup_cycles >= 1;
    else if (a[0] != '-')
      ok = (o.cycles = std::atoi(a.c_str())) > 0;
    else
      ok = false;
    if (!ok) {
      std::fprintf(stderr,
                   "usage: cell_soak_bench [cycles=200000] [--real-every N] [--pollers N] "
                   "[--warmup N]\n");
      return 2;
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  SoakReport r;
  {
    DiscardStdout quiet;  // the cell's result lines (one per cycle)
    r = RunSoak(o);
  }
  const double total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  PrintSoak(stdout, o, r);
  std::printf("wall time         %.1f s in all (model, recording, warm-up, measured cycles)\n",
              total_s);
  const std::vector<std::string> failures = SoakFailures(o, r, SoakCriteria{});
  for (const std::string& f : failures)
    std::printf("FAILED: %s\n", f.c_str());
  std::printf("%s\n", failures.empty() ? "soak: all criteria met" : "soak: FAILED");
  return failures.empty() ? 0 : 1;
}
