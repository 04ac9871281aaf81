// `handsplat devices`: every OpenCL platform and device with the capabilities the engine uses.
#include <fmt/format.h>

#include "commands.hpp"
#include "handsplat/cl/device.hpp"

namespace handsplat::cli {

void register_devices(CLI::App& app, GlobalOptions& global, Action& action) {
  auto* cmd = app.add_subcommand("devices", "List OpenCL platforms and devices, and which one would be chosen");
  cmd->add_option("--device", global.device, "Show which device this choice selects (P:D or part of a name)")
      ->envname("HANDSPLAT_DEVICE");
  cmd->callback([&global, &action] {
    action = [&global] {
      const auto devices = ocl::list_devices();
      fmt::print("{}", ocl::describe_devices(devices));
      if (devices.empty()) return 1;
      const auto chosen = ocl::select_device(global.device);
      fmt::print("Selected: {} {} [{}]\n", chosen.info.id(), chosen.info.name, chosen.info.type);
      return 0;
    };
  });
}

}  // namespace handsplat::cli
