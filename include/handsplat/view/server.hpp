// The HTTP side of `handsplat view`: the page and its assets from the viewer folder (viewer/app and the
// pinned npm packages under viewer/node_modules), every file of the output folder under /files/, and
// the posed data the page asks for under /api/, each refused with a status that says why (docs/viewer.md
// lists the routes). Nothing outside those two folders is ever read. Partners: host/view/server.cpp,
// host/cli/cmd_view.cpp, tests/view/test_server.py.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "handsplat/view/output_scene.hpp"

namespace handsplat::view {

// The viewer folder this build serves from (the source tree's viewer/), unless HANDSPLAT_VIEWER_DIR says
// otherwise. Throws naming the missing file and `tools/setup.sh` when its npm packages are not installed.
std::filesystem::path viewer_dir();

class ViewServer {
 public:
  ViewServer(OutputScene& scene, const std::filesystem::path& viewer_dir);
  ~ViewServer();

  // Binds host:port (port 0: a free port) and returns the port; throws when the address is taken.
  int bind(const std::string& host, int port);
  // Answers requests on the pool's threads until stop(); returns after the last one finished.
  void serve();
  // Safe from any thread; serve() returns soon after.
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace handsplat::view
