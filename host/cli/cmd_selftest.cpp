// `handsplat selftest [--device D] [--quick]`: the device's kernels against the built-in references
// (handsplat/selftest/selftest.hpp); prints the table and exits 1 when any check fails.
#include <fmt/format.h>

#include <memory>

#include "commands.hpp"
#include "handsplat/cl/context.hpp"
#include "handsplat/selftest/selftest.hpp"

namespace handsplat::cli {

void register_selftest(CLI::App& app, GlobalOptions& global, Action& action) {
  auto* cmd = app.add_subcommand(
      "selftest", "Check this device's kernels against the built-in C++ references; exit 1 on any failure");
  auto options = std::make_shared<selftest::Options>();
  cmd->add_option("--device", global.device, "OpenCL device (P:D or part of a name)")->envname("HANDSPLAT_DEVICE");
  cmd->add_flag("--quick", options->quick, "Only the smallest case of each kernel");
  // For the tests: proves a wrong value fails the run. Hidden from --help.
  cmd->add_option("--inject-error", options->inject_error, "Perturb one device value of this check")->group("");
  cmd->callback([options, &global, &action] {
    action = [options, &global] {
      ocl::ContextOptions copt;
      copt.device = global.device;
      ocl::Context ctx(copt);
      fmt::print("Device: {} {} [{}], {}\n", ctx.info().id(), ctx.info().name, ctx.info().type,
                 ctx.info().driver_version);
      const auto rows = selftest::run(ctx, *options);
      fmt::print("{}", selftest::format_table(rows));
      for (const auto& r : rows)
        if (!r.pass) return 1;
      return 0;
    };
  });
}

}  // namespace handsplat::cli
