// ViewServer on cpp-httplib (Debian's libcpp-httplib-dev): one handler per route, every file lookup
// through resolve_inside, every refusal a status and a one-line text body. Engine calls run under
// OutputScene's lock; everything else runs concurrently on httplib's thread pool.
// Partners: include/handsplat/view/server.hpp, docs/viewer.md, tests/view/test_server.py.
#include "handsplat/view/server.hpp"

#include <fmt/format.h>
#include <httplib.h>

#include <charconv>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>

#include "handsplat/view/browser_formats.hpp"
#include "handsplat/view/safe_path.hpp"

namespace handsplat::view {

namespace fs = std::filesystem;

namespace {

// A request the server cannot parse (a frame that is not a number): 400.
struct BadRequest : std::runtime_error {
  using std::runtime_error::runtime_error;
};

const char* content_type(const fs::path& file) {
  static const std::map<std::string, const char*> types = {{".html", "text/html; charset=utf-8"},
                                                           {".js", "text/javascript; charset=utf-8"},
                                                           {".mjs", "text/javascript; charset=utf-8"},
                                                           {".css", "text/css; charset=utf-8"},
                                                           {".json", "application/json"},
                                                           {".map", "application/json"},
                                                           {".png", "image/png"},
                                                           {".csv", "text/csv; charset=utf-8"},
                                                           {".log", "text/plain; charset=utf-8"},
                                                           {".txt", "text/plain; charset=utf-8"},
                                                           {".md", "text/plain; charset=utf-8"},
                                                           {".wasm", "application/wasm"},
                                                           {".avi", "video/x-msvideo"},
                                                           {".exr", "image/x-exr"},
                                                           {".ply", "application/octet-stream"},
                                                           {".bin", "application/octet-stream"}};
  const auto it = types.find(file.extension().string());
  return it == types.end() ? "application/octet-stream" : it->second;
}

void text(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_content(message + "\n", "text/plain; charset=utf-8");
}

// Serves `relative` from under root, or refuses: 403 for a path that leaves root, 404 for none there.
void serve_file(const fs::path& root, const std::string& relative, httplib::Response& res) {
  const ResolvedPath p = resolve_inside(root, relative);
  if (p.check == PathCheck::kOutside) return text(res, 403, fmt::format("'{}' leaves the served folder", relative));
  if (p.check == PathCheck::kMissing)
    return text(res, 404, fmt::format("'{}' is not a file of the served folder", relative));
  std::ifstream in(p.file, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in && !in.eof()) return text(res, 500, fmt::format("'{}' could not be read", relative));
  if (bytes.empty()) return res.set_content("", content_type(p.file));
  // A sized content provider, not set_content: httplib brotli-compresses text bodies at its highest
  // quality whenever the browser accepts it, 16 s for Spark's 3 MB module on two cores, for nothing
  // over loopback. Providers of known length are sent as they are.
  auto shared = std::make_shared<const std::string>(std::move(bytes));
  res.set_content_provider(shared->size(), content_type(p.file),
                           [shared](size_t offset, size_t length, httplib::DataSink& sink) {
                             return sink.write(shared->data() + offset, length);
                           });
}

int parse_frame(const std::string& s, int frames) {
  int t = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), t);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty())
    throw BadRequest(fmt::format("frame '{}' is not a frame number, expected 0..{}", s, frames - 1));
  return t;
}

void no_store(httplib::Response& res) { res.set_header("Cache-Control", "no-store"); }

}  // namespace

fs::path viewer_dir() {
  const char* env = std::getenv("HANDSPLAT_VIEWER_DIR");
  const fs::path dir = env && *env ? fs::path(env) : fs::path(HANDSPLAT_VIEWER_SOURCE_DIR);
  for (const char* needed : {"app/index.html", "app/viewer.js"})
    if (!fs::is_regular_file(dir / needed))
      throw std::runtime_error(
          fmt::format("{}: missing, expected the viewer page (set HANDSPLAT_VIEWER_DIR to the "
                      "repository's viewer/ folder)",
                      (dir / needed).string()));
  for (const char* needed :
       {"node_modules/three/build/three.module.js", "node_modules/@sparkjsdev/spark/dist/spark.module.js"})
    if (!fs::is_regular_file(dir / needed))
      throw std::runtime_error(
          fmt::format("{}: missing; the page's pinned npm packages are installed by tools/setup.sh "
                      "(npm ci in {})",
                      (dir / needed).string(), dir.string()));
  return dir;
}

struct ViewServer::Impl {
  OutputScene& scene;
  fs::path app, three, spark;
  httplib::Server http;

  Impl(OutputScene& s, const fs::path& viewer)
      : scene(s),
        app(viewer / "app"),
        three(viewer / "node_modules" / "three"),
        spark(viewer / "node_modules" / "@sparkjsdev" / "spark" / "dist") {
    using httplib::Request, httplib::Response;
    http.Get("/", [this](const Request&, Response& res) { serve_file(app, "index.html", res); });
    http.Get("/app/(.*)", [this](const Request& req, Response& res) { serve_file(app, req.matches[1], res); });
    http.Get("/vendor/three/(.*)",
             [this](const Request& req, Response& res) { serve_file(three, req.matches[1], res); });
    http.Get("/vendor/spark/(.*)",
             [this](const Request& req, Response& res) { serve_file(spark, req.matches[1], res); });
    http.Get("/files/(.*)", [this](const Request& req, Response& res) {
      no_store(res);
      serve_file(scene.dir(), req.matches[1], res);
    });
    http.Get("/api/scene", [this](const Request&, Response& res) {
      no_store(res);
      res.set_content(scene.describe().dump(), "application/json");
    });
    http.Get(R"(/api/frames/([^/]*)/(input|mask)\.png)", [this](const Request& req, Response& res) {
      const int t = parse_frame(req.matches[1], scene.num_frames());
      no_store(res);
      res.set_content(req.matches[2] == "input" ? scene.input_png(t) : scene.mask_png(t), "image/png");
    });
    http.Get(R"(/api/frames/([^/]*)/([^/]*)/([^/]*)\.(splat|mesh))", [this](const Request& req, Response& res) {
      const int t = parse_frame(req.matches[1], scene.num_frames());
      const std::string stage = req.matches[2], agent = req.matches[3];
      no_store(res);
      if (req.matches[4] == "splat")
        res.set_content(encode_splat(scene.posed_gaussians(stage, t, agent)), "application/octet-stream");
      else
        res.set_content(encode_mesh(scene.posed_mesh(stage, t, agent)), "application/octet-stream");
    });
    http.set_exception_handler([](const Request& req, Response& res, std::exception_ptr ep) {
      try {
        std::rethrow_exception(ep);
      } catch (const NotFound& e) {
        text(res, 404, e.what());
      } catch (const BadRequest& e) {
        text(res, 400, e.what());
      } catch (const std::exception& e) {
        fmt::print(stderr, "handsplat view: {} failed: {}\n", req.path, e.what());
        text(res, 500, e.what());
      }
    });
    // Unrouted paths (and any refusal without a message) still say what was refused.
    http.set_error_handler(httplib::Server::HandlerWithResponse([](const Request& req, Response& res) {
      if (res.body.empty()) text(res, res.status, fmt::format("{} {}: no such page or data", res.status, req.path));
      return httplib::Server::HandlerResponse::Handled;
    }));
  }
};

ViewServer::ViewServer(OutputScene& scene, const fs::path& viewer) : impl_(std::make_unique<Impl>(scene, viewer)) {}
ViewServer::~ViewServer() = default;

int ViewServer::bind(const std::string& host, int port) {
  if (port == 0) {
    const int p = impl_->http.bind_to_any_port(host);
    if (p < 0) throw std::runtime_error(fmt::format("cannot listen on {} (any port)", host));
    return p;
  }
  if (!impl_->http.bind_to_port(host, port))
    throw std::runtime_error(
        fmt::format("cannot listen on {}:{} (in use, or not an address of this machine); "
                    "choose another with --port or --host",
                    host, port));
  return port;
}

void ViewServer::serve() { impl_->http.listen_after_bind(); }
void ViewServer::stop() { impl_->http.stop(); }

}  // namespace handsplat::view
