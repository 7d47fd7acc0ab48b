#pragma once

#include <algorithm>
#include <chrono>
#include <limits>

namespace gth {

// Wall-clock stopwatch.
class Timer {
 public:
  Timer() : start_(std::chrono::steady_clock::now()) {}
  void Restart() { start_ = std::chrono::steady_clock::now(); }
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

// The shortest wall-clock time of `reps` calls of `run`, after one warm-up call that is not
// timed (kernel generation, first touch of the buffers).
template <typename F>
double BestSeconds(int reps, F&& run) {
  run();
  double best = std::numeric_limits<double>::max();
  for (int r = 0; r < reps; ++r) {
    const Timer timer;
    run();
    best = std::min(best, timer.Seconds());
  }
  return best;
}

}  // namespace gth
