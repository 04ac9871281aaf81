// Sequence folder writer (include/handsplat/io/sequence.hpp): frames, per-agent masks, meshes, the
// parameter JSON files and ground-truth vertex arrays, each written atomically. Used by the synthetic
// generator (host/models/synth/generator.cpp); host/io/sequence.cpp reads what this writes.
#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string_view>

#include "handsplat/io/atomic_file.hpp"
#include "handsplat/io/image_codec.hpp"
#include "handsplat/io/npy.hpp"
#include "handsplat/io/sequence.hpp"

namespace handsplat::io {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

void write_bytes_atomically(const fs::path& path, const void* data, size_t size) {
  fs::create_directories(path.parent_path());
  write_file_atomically(path, std::string_view(static_cast<const char*>(data), size));
}

// Per-frame rows stay on one line each, so a 48-frame file is 48 readable lines per field.
void pretty(const json& j, std::string& out, int indent) {
  const auto flat = [](const json& a) {
    for (const auto& e : a)
      if (e.is_structured()) return false;
    return true;
  };
  const std::string pad(static_cast<size_t>(indent + 2), ' ');
  const bool compact = !j.is_structured() || (j.is_array() && flat(j)) || j.dump().size() <= 110;
  if (compact) {
    out += j.dump();
  } else if (j.is_array()) {
    out += "[\n";
    for (size_t i = 0; i < j.size(); ++i) {
      out += pad;
      pretty(j[i], out, indent + 2);
      out += i + 1 < j.size() ? ",\n" : "\n";
    }
    out += std::string(static_cast<size_t>(indent), ' ') + "]";
  } else {
    out += "{\n";
    size_t i = 0;
    for (auto it = j.begin(); it != j.end(); ++it, ++i) {
      out += pad + json(it.key()).dump() + ": ";
      pretty(*it, out, indent + 2);
      out += i + 1 < j.size() ? ",\n" : "\n";
    }
    out += std::string(static_cast<size_t>(indent), ' ') + "}";
  }
}

void write_json(const fs::path& path, const json& j) {
  std::string s;
  pretty(j, s, 0);
  s += '\n';
  write_bytes_atomically(path, s.data(), s.size());
}

template <typename Vec>
json rows(const std::vector<Vec>& v, const std::string& what) {
  json a = json::array();
  for (const auto& r : v) {
    if (!r.allFinite()) throw std::runtime_error(fmt::format("write_sequence: {} holds a non-finite value", what));
    json row = json::array();
    for (Eigen::Index k = 0; k < r.size(); ++k) row.push_back(r[k]);
    a.push_back(std::move(row));
  }
  return a;
}

void check_frames(const std::string& what, size_t got, size_t want) {
  if (got != want)
    throw std::runtime_error(fmt::format("write_sequence: {} has {} frames, expected {}", what, got, want));
}

json hand_json(const HandTrack& h, const std::string& what, size_t frames, const fs::path& dir, bool gt,
               const SequenceWriteOptions& opt) {
  check_frames(what + ".global_orient", h.global_orient.size(), frames);
  check_frames(what + ".transl", h.transl.size(), frames);
  check_frames(what + ".hand_pose", h.hand_pose.size(), frames);
  check_frames(what + ".betas", h.betas.size(), frames);
  json j;
  j["flat_hand_mean"] = h.flat_hand_mean;
  j["global_orient"] = rows(h.global_orient, what + ".global_orient");
  j["transl"] = rows(h.transl, what + ".transl");
  j["hand_pose"] = rows(h.hand_pose, what + ".hand_pose");
  j["betas"] = rows(h.betas, what + ".betas");
  if (gt && opt.write_gt_vertices && !h.vertices.empty()) {
    check_frames(what + ".vertices", h.vertices.size(), frames);
    const auto nv = h.vertices[0].rows();
    std::vector<float> flat;
    flat.reserve(frames * static_cast<size_t>(nv) * 3);
    for (const auto& v : h.vertices) {
      if (v.rows() != nv || !v.allFinite())
        throw std::runtime_error(fmt::format("write_sequence: {}.vertices differ in count or are not finite", what));
      for (Eigen::Index i = 0; i < v.rows(); ++i)
        for (int c = 0; c < 3; ++c) flat.push_back(static_cast<float>(v(i, c)));
    }
    const std::string rel = fmt::format("gt/{}_vertices.npy", what.substr(what.find('.') + 1));
    fs::create_directories((dir / rel).parent_path());
    write_npy(dir / rel, {static_cast<int64_t>(frames), static_cast<int64_t>(nv), 3}, flat);
    j["vertices"] = rel;
  }
  return j;
}

json object_json(const ObjectTrack& o, const std::string& what, size_t frames, const fs::path& dir,
                 const std::string& mesh_rel) {
  check_frames(what + ".rotation", o.rotation.size(), frames);
  check_frames(what + ".translation", o.translation.size(), frames);
  if (!(o.scale > 0) || !std::isfinite(o.scale))
    throw std::runtime_error(fmt::format("write_sequence: {}.scale is {}, expected a positive number", what, o.scale));
  write_mesh(dir / mesh_rel, o.mesh);
  json j;
  j["mesh"] = mesh_rel;
  j["scale"] = o.scale;
  j["rotation"] = rows(o.rotation, what + ".rotation");
  j["translation"] = rows(o.translation, what + ".translation");
  return j;
}

json state_json(const SequenceState& s, const std::string& file, size_t frames, const fs::path& dir, bool gt,
                const SequenceWriteOptions& opt) {
  json j = json::object();
  if (s.right) j["right"] = hand_json(*s.right, file + ".right", frames, dir, gt, opt);
  if (s.left) j["left"] = hand_json(*s.left, file + ".left", frames, dir, gt, opt);
  if (s.object)
    j["object"] = object_json(*s.object, file + ".object", frames, dir,
                              gt ? "meshes/object_gt.ply" : "meshes/object_initial.ply");
  return j;
}

}  // namespace

void write_sequence(const fs::path& dir, const Sequence& seq, const SequenceWriteOptions& opt) {
  const Intrinsics& K = seq.intrinsics;
  if (K.width <= 0 || K.height <= 0 || !(K.fx > 0) || !(K.fy > 0) || !std::isfinite(K.cx) || !std::isfinite(K.cy))
    throw std::runtime_error(fmt::format("write_sequence {}: intrinsics are invalid (fx {}, fy {}, {}x{})",
                                         dir.string(), K.fx, K.fy, K.width, K.height));
  if (seq.frames.empty() || seq.agents.empty())
    throw std::runtime_error(fmt::format("write_sequence {}: no frames or no agents", dir.string()));
  const size_t frames = seq.frames.size();
  for (Agent a : seq.agents) {
    const bool given = a == Agent::kObject ? seq.initial.object.has_value() : seq.initial.hand(a).has_value();
    if (!given)
      throw std::runtime_error(
          fmt::format("write_sequence {}: agent {} has no initial estimate", dir.string(), agent_name(a)));
  }
  fs::create_directories(dir);

  json jframes = json::array();
  std::vector<int> params = {cv::IMWRITE_JPEG_QUALITY, opt.jpeg_quality};
  for (size_t t = 0; t < frames; ++t) {
    const auto& fr = seq.frames[t];
    if (fr.image.type() != CV_8UC3 || fr.image.cols != K.width || fr.image.rows != K.height)
      throw std::runtime_error(
          fmt::format("write_sequence {}: frame {} image is not {}x{} CV_8UC3", dir.string(), t, K.width, K.height));
    json jf;
    const std::string image_rel = fmt::format("images/{:06d}.{}", t, opt.png_frames ? "png" : "jpg");
    cv::Mat bgr;
    cv::cvtColor(fr.image, bgr, cv::COLOR_RGB2BGR);
    std::vector<uchar> buf;
    if (!io::imencode(opt.png_frames ? ".png" : ".jpg", bgr, buf, opt.png_frames ? std::vector<int>{} : params))
      throw std::runtime_error(fmt::format("write_sequence: cannot encode {}", image_rel));
    write_bytes_atomically(dir / image_rel, buf.data(), buf.size());
    jf["image"] = image_rel;
    for (Agent a : seq.agents) {
      const cv::Mat& m = fr.masks[static_cast<size_t>(a)];
      if (m.type() != CV_8UC1 || m.cols != K.width || m.rows != K.height)
        throw std::runtime_error(fmt::format("write_sequence {}: frame {} mask {} is not {}x{} CV_8UC1", dir.string(),
                                             t, agent_name(a), K.width, K.height));
      const std::string mask_rel = fmt::format("masks/{}/{:06d}.png", agent_name(a), t);
      cv::Mat m255 = (m != 0);
      if (!io::imencode(".png", m255, buf))
        throw std::runtime_error(fmt::format("write_sequence: cannot encode {}", mask_rel));
      write_bytes_atomically(dir / mask_rel, buf.data(), buf.size());
      jf["masks"][agent_name(a)] = mask_rel;
    }
    jframes.push_back(std::move(jf));
  }

  write_json(dir / "initial.json", state_json(seq.initial, "initial", frames, dir, false, opt));
  if (seq.ground_truth) write_json(dir / "gt.json", state_json(*seq.ground_truth, "gt", frames, dir, true, opt));

  json j;
  j["format"] = "handsplat-sequence";
  j["version"] = 1;
  j["name"] = seq.name.empty() ? dir.filename().string() : seq.name;
  j["hand_model"] = seq.hand_model;
  j["intrinsics"] = {{"fx", K.fx}, {"fy", K.fy}, {"cx", K.cx}, {"cy", K.cy}, {"width", K.width}, {"height", K.height}};
  json agents = json::array();
  for (Agent a : seq.agents) agents.push_back(agent_name(a));
  j["agents"] = agents;
  j["masks"] = "per_agent";
  j["initial"] = "initial.json";
  if (seq.ground_truth) j["ground_truth"] = "gt.json";
  if (!seq.generator.empty()) j["generator"] = seq.generator;
  j["frames"] = std::move(jframes);
  write_json(dir / "sequence.json", j);
}

}  // namespace handsplat::io
