// The communication of one distributed training step: ProcessGroup's
// rank-order sum of a network's gradients (PARAMS floats), timed over ROUNDS
// rounds after a warm-up. Run one process per rank with MASTER_ADDR,
// MASTER_PORT, RANK and WORLD_SIZE set (scripts/bench.sh scale does).
// Usage: fxr_sum_bench PARAMS ROUNDS   prints (rank 0) "sum of N floats over W
// ranks: median M ms, p90 P ms"
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "core/error.hpp"
#include "train/distributed.hpp"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: fxr_sum_bench PARAMS ROUNDS (with MASTER_ADDR, MASTER_PORT, RANK, WORLD_SIZE)\n");
    return 2;
  }
  try {
    const auto n = static_cast<size_t>(std::atol(argv[1]));
    const int rounds = std::max(1, std::atoi(argv[2]));
    fxr::train::ProcessGroup g(fxr::train::rendezvous_from(fxr::train::process_env()), std::chrono::seconds(60));
    std::vector<float> v(n);
    std::vector<double> ms;
    for (int r = 0; r < rounds + 10; ++r) {
      std::fill(v.begin(), v.end(), 1.f + static_cast<float>(g.rank()));  // sums stay finite
      g.barrier();
      const auto t0 = std::chrono::steady_clock::now();
      g.sum_in_rank_order(v);
      const double t = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      if (r >= 10) ms.push_back(t);  // the first rounds set up buffers
    }
    std::sort(ms.begin(), ms.end());
    if (g.rank() == 0) {
      std::printf("sum of %zu floats over %d ranks: median %.2f ms, p90 %.2f ms\n", n, g.world(), ms[ms.size() / 2],
                  ms[ms.size() * 9 / 10]);
    }
  } catch (const fxr::Error& e) {
    std::fprintf(stderr, "fxr_sum_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
