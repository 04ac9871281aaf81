// `handsplat batch`: every sequence of a manifest (or one entry, as a job array runs it) into
// ROOT/<name>/ with reconstruct's resume semantics: a sequence whose status is done is skipped, one
// with an earlier run's config.json and run.json continues from its checkpoints, any other starts
// afresh. A failure is recorded in its status.json and the next sequence runs; a stop request
// (Ctrl-C, SIGTERM before a time limit) checkpoints the running sequence and ends the batch.
// Partners: host/batch/runner.cpp, host/cli/cmd_batch.cpp, tests/batch/test_runner.cpp, docs/batch.md.
#pragma once

#include <atomic>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "handsplat/batch/manifest.hpp"
#include "handsplat/batch/status.hpp"

namespace handsplat::batch {

struct BatchOptions {
  std::filesystem::path root;                        // output root
  std::filesystem::path models_dir = "data/models";  // used when the manifest names none
  std::filesystem::path lpips_dir;                   // empty: $HANDSPLAT_LPIPS_WEIGHTS
  std::optional<int> index;                          // only this entry of the manifest (0-based)
  std::string device;                                // see ocl::select_device
  bool quiet = false;
  bool write_outputs = true;                // renders, EXR, meshes, videos (tests switch them off)
  const std::atomic<bool>* stop = nullptr;  // Ctrl-C / SIGTERM
  int stop_after = -1;                      // tests: interrupt each training job after this many iterations
};

struct SequenceOutcome {
  std::string name;
  std::string result;    // "done", "skipped" (finished earlier), "failed", "interrupted", "not run" (after a stop)
  std::string message;   // the error, or a note (resumed, finished with another configuration)
  double seconds = 0.0;  // this attempt
};

struct BatchResult {
  std::vector<SequenceOutcome> outcomes;
  bool interrupted = false;
  int count(const std::string& result) const;
  // 0: every sequence done or skipped; 1: some failed; 130: interrupted (resubmit to continue).
  int exit_code() const;
};

// Throws std::runtime_error before running anything for an index out of range or a root it cannot create.
BatchResult run_batch(const Manifest& manifest, const BatchOptions& options);

// "index<TAB>name<TAB>state" per entry (state: the status.json state, or "new"), for `batch --list` and
// tools/slurm/submit.sh's --unfinished.
std::string list_entries(const Manifest& manifest, const std::filesystem::path& root);

}  // namespace handsplat::batch
