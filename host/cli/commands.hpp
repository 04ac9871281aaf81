// Subcommands of the `handsplat` executable. Each lives in its own cmd_<name>.cpp and adds itself
// to the app; main.cpp calls every register function and owns the single catch cascade.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

namespace handsplat::cli {

// Options every device-using command shares.
struct GlobalOptions {
  std::string device;   // --device / HANDSPLAT_DEVICE
  bool timing = false;  // render --timing: print per-kernel device time at the end
};

// A command's action runs after parsing; it returns the process exit code.
using Action = std::function<int()>;

void register_devices(CLI::App& app, GlobalOptions& global, Action& action);
void register_render(CLI::App& app, GlobalOptions& global, Action& action);
void register_evaluate(CLI::App& app, GlobalOptions& global, Action& action);
void register_synth(CLI::App& app, GlobalOptions& global, Action& action);
void register_reconstruct(CLI::App& app, GlobalOptions& global, Action& action);
// Many sequences: cmd_batch.cpp, cmd_report.cpp.
void register_batch(CLI::App& app, GlobalOptions& global, Action& action);
void register_report(CLI::App& app, GlobalOptions& global, Action& action);
// The browser viewer: cmd_view.cpp.
void register_view(CLI::App& app, GlobalOptions& global, Action& action);
// Is this device right: cmd_selftest.cpp.
void register_selftest(CLI::App& app, GlobalOptions& global, Action& action);

}  // namespace handsplat::cli
