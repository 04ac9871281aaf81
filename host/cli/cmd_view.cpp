// `handsplat view OUT_DIR [--port P] [--host H]`: serves an output folder of `handsplat reconstruct` to
// the browser (view/server.hpp) until Ctrl-C. SIGINT and SIGTERM are blocked in every thread and taken
// by one waiting thread, which stops the server: in-flight requests finish, the port is released, exit 0;
// a second signal before that ends the process at once (exit 130).
// Partners: include/handsplat/view/server.hpp, docs/viewer.md.
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <pthread.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <thread>

#include "commands.hpp"
#include "handsplat/view/server.hpp"

namespace handsplat::cli {

namespace {

struct ViewArgs {
  std::string out;
  std::string host = "127.0.0.1";
  int port = 8765;
};

bool loopback(const std::string& host) { return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0; }

int run_view(const ViewArgs& a, const GlobalOptions& global) {
  // Blocked before any thread starts (the OpenCL driver starts its own), so every thread inherits the
  // mask and only the waiter below ever receives these signals.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  // A shell starts background jobs with SIGINT ignored, and an ignored signal never reaches sigwait.
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  const auto viewer = view::viewer_dir();  // before the device: a missing install fails at once
  view::OutputScene scene(a.out, global.device);
  view::ViewServer server(scene, viewer);
  const int port = server.bind(a.host, a.port);
  std::atomic<bool> served{false};
  std::thread waiter([&] {
    for (bool stopping = false;;) {
      int sig = 0;
      sigwait(&stop_signals, &sig);
      if (served) return;
      if (stopping) std::_Exit(130);  // a second Ctrl-C while a request hangs: leave at once
      stopping = true;
      server.stop();
    }
  });

  if (!loopback(a.host))
    fmt::print(stderr, "handsplat view: warning: listening on {}: anyone who can reach this machine can read {}\n",
               a.host, a.out);
  const std::string shown_host = a.host.find(':') != std::string::npos ? "[" + a.host + "]" : a.host;
  fmt::print("handsplat view: {} ({} frames, stages {}) on {}\n", a.out, scene.num_frames(),
             fmt::join(scene.stages(), ", "), scene.device_name());
  fmt::print("open http://{}:{}/ (Ctrl-C to stop)\n", shown_host, port);
  std::fflush(stdout);
  server.serve();
  // serve() also returns when listening fails after the bind; the waiter may then still wait.
  served = true;
  pthread_kill(waiter.native_handle(), SIGTERM);
  waiter.join();
  fmt::print("handsplat view: stopped\n");
  return 0;
}

}  // namespace

void register_view(CLI::App& app, GlobalOptions& global, Action& action) {
  auto args = std::make_shared<ViewArgs>();
  auto* cmd =
      app.add_subcommand("view", "Look at a reconstruction in the browser: posed Gaussians and meshes, frame by frame");
  cmd->add_option("OUT_DIR", args->out, "Output folder of handsplat reconstruct")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--port", args->port, "Port (0: any free one)")->capture_default_str()->check(CLI::Range(0, 65535));
  cmd->add_option("--host", args->host,
                  "Address to listen on; other than loopback, the folder is readable from elsewhere")
      ->capture_default_str();
  cmd->add_option("--device", global.device, "OpenCL device: P:D or part of its name")->envname("HANDSPLAT_DEVICE");
  cmd->callback([args, &global, &action] { action = [args, &global] { return run_view(*args, global); }; });
}

}  // namespace handsplat::cli
