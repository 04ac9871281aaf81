// Entry point of the `handsplat` executable: parses, runs one subcommand, and turns every exception
// into a one-paragraph message and a non-zero exit code.
#include <fmt/format.h>

#include <cstdio>
#include <exception>

#include "commands.hpp"
#include "handsplat/cl/error.hpp"

int main(int argc, char** argv) {
  CLI::App app{"handsplat: two hands and an object from monocular video as 3D Gaussian splats, on any OpenCL device"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "handsplat 0.1.0");
  handsplat::cli::GlobalOptions global;
  handsplat::cli::Action action;
  handsplat::cli::register_devices(app, global, action);
  handsplat::cli::register_render(app, global, action);
  handsplat::cli::register_evaluate(app, global, action);
  handsplat::cli::register_synth(app, global, action);
  handsplat::cli::register_reconstruct(app, global, action);
  handsplat::cli::register_batch(app, global, action);
  handsplat::cli::register_report(app, global, action);
  handsplat::cli::register_view(app, global, action);
  handsplat::cli::register_selftest(app, global, action);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    return action ? action() : 0;
  } catch (const handsplat::ocl::ClError& e) {
    fmt::print(stderr, "handsplat: OpenCL error: {}\n", e.what());
  } catch (const cl::Error& e) {
    fmt::print(stderr, "handsplat: OpenCL error: {}: {} ({})\n", e.what(), handsplat::ocl::error_name(e.err()),
               e.err());
  } catch (const std::exception& e) {
    fmt::print(stderr, "handsplat: error: {}\n", e.what());
  }
  return 1;
}
