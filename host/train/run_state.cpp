// Progress display and the frame sampler. Partners: include/handsplat/train/run_state.hpp.
#include "handsplat/train/run_state.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cstdio>

namespace handsplat::train {

Progress::Progress(const std::filesystem::path& log_file, bool quiet)
    : quiet_(quiet), tty_(isatty(fileno(stdout)) != 0) {
  if (!log_file.empty()) {
    log_.open(log_file, std::ios::app);
    if (!log_) throw std::runtime_error(fmt::format("{}: cannot open the log file for writing", log_file.string()));
  }
}

void Progress::message(const std::string& text) {
  std::lock_guard lock(mutex_);
  if (log_) log_ << text << '\n' << std::flush;
  if (quiet_) return;
  if (tty_) std::fputs("\r\033[K", stdout);
  std::fputs((text + "\n").c_str(), stdout);
  std::fflush(stdout);
}

void Progress::iteration(const std::string& series, int iteration, int total, const ops::LossReport& report,
                         double seconds) {
  std::string terms;
  for (const auto& t : report.terms) terms += fmt::format(" {} {:.4g}", t.name, t.value);
  const double rate = seconds > 0 ? iteration / seconds : 0.0;
  const int eta = rate > 0 ? static_cast<int>((total - iteration) / rate) : 0;
  const std::string line = fmt::format("[{}] {}/{} | total {:.5g} |{} | {:.2f} it/s | ETA {}:{:02d}", series, iteration,
                                       total, report.total(), terms, rate, eta / 60, eta % 60);
  std::lock_guard lock(mutex_);
  if (log_) log_ << line << '\n' << std::flush;
  if (quiet_) return;
  if (!tty_) {
    std::fputs((line + "\n").c_str(), stdout);
    std::fflush(stdout);
    return;
  }
  status_[series] =
      fmt::format("{} {}/{} {:.4g} ETA {}:{:02d}", series, iteration, total, report.total(), eta / 60, eta % 60);
  std::string s;
  for (const auto& [k, v] : status_) s += (s.empty() ? "" : " | ") + v;
  std::fputs(("\r\033[K" + s).c_str(), stdout);
  std::fflush(stdout);
  if (iteration >= total) {
    status_.erase(series);
    std::fputs(("\r\033[K" + line + "\n").c_str(), stdout);
  }
}

StageResult run_stage_loop(const RunShared& shared, const std::string& series, int first, int iterations,
                           ocl::Profiler* profiler, const std::function<ops::LossReport(int)>& step,
                           const std::function<void(int, bool)>& save, const std::filesystem::path& checkpoint) {
  const TrainConfig& cfg = *shared.config;
  StageResult result;
  result.series = series;
  result.iterations = iterations;
  const auto t0 = std::chrono::steady_clock::now();
  int ran = 0;
  for (int it = first; it < iterations; ++it) {
    if ((shared.stop && shared.stop->load()) || (shared.stop_after >= 0 && ran >= shared.stop_after)) {
      save(it, false);
      throw Interrupted(fmt::format("{} stopped at iteration {}; checkpoint {}", series, it, checkpoint.string()));
    }
    const ops::LossReport report = step(it);
    ++ran;
    if (ran == 1) result.first_total = report.total();
    result.last_total = report.total();
    const int done = it + 1;
    if (done % cfg.log_every == 0 || done == iterations || done == 1) {
      CurveRow row{series, done, shared.seconds(), {{"total", report.total()}}};
      for (const auto& t : report.terms) row.terms.emplace_back(t.name, t.value);
      if (shared.curves) shared.curves->add(row);
      // The rate from this process's iterations, so a resumed run's ETA is honest.
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      shared.progress->iteration(series, done, iterations, report, secs * done / ran);
      if (profiler) profiler->collect();
    }
    if (done % cfg.checkpoint_every == 0 && done < iterations) save(done, false);
  }
  save(iterations, true);
  result.iterations_run = ran;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (profiler) result.kernels = profiler->collect();
  return result;
}

namespace {
uint64_t counter_hash(uint64_t seed, int stage, int agent, int iteration, int slot) {
  uint64_t z = seed * 0x9E3779B97F4A7C15ull ^ (static_cast<uint64_t>(stage) << 56) ^
               (static_cast<uint64_t>(agent) << 48) ^ (static_cast<uint64_t>(slot) << 32) ^
               static_cast<uint32_t>(iteration);
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return z;
}
}  // namespace

int sample_frame(uint64_t seed, int stage, int agent, int iteration, int slot, int frames) {
  return static_cast<int>(counter_hash(seed, stage, agent, iteration, slot) % static_cast<uint64_t>(frames));
}

double sample_unit(uint64_t seed, int stage, int agent, int iteration, int slot) {
  return static_cast<double>(counter_hash(seed, stage, agent, iteration, slot) >> 11) * 0x1.0p-53;
}

}  // namespace handsplat::train
