// Sequence folder loader (include/handsplat/io/sequence.hpp, docs/sequence_format.md): reads
// sequence.json, initial.json, gt.json, meshes, frames and masks, collecting every problem before
// throwing one error that lists them all. The writer is host/io/sequence_write.cpp.
#include "handsplat/io/sequence.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <regex>
#include <set>
#include <stdexcept>

#include "handsplat/io/image_codec.hpp"
#include "handsplat/io/npy.hpp"

namespace handsplat::io {

namespace fs = std::filesystem;
using nlohmann::json;

const char* agent_name(Agent agent) {
  switch (agent) {
    case Agent::kRight:
      return "right";
    case Agent::kLeft:
      return "left";
    case Agent::kObject:
      return "object";
  }
  return "?";
}

bool parse_agent(const std::string& name, Agent& agent) {
  for (Agent a : kAllAgents) {
    if (name == agent_name(a)) {
      agent = a;
      return true;
    }
  }
  return false;
}

raster::Camera Intrinsics::camera() const {
  raster::Camera c;
  c.width = width;
  c.height = height;
  c.fx = fx;
  c.fy = fy;
  c.cx = cx;
  c.cy = cy;
  return c;
}

Intrinsics Intrinsics::resized(int new_width, int new_height) const {
  Intrinsics r = *this;
  const double sx = static_cast<double>(new_width) / width;
  const double sy = static_cast<double>(new_height) / height;
  r.fx *= sx;
  r.cx *= sx;
  r.fy *= sy;
  r.cy *= sy;
  r.width = new_width;
  r.height = new_height;
  return r;
}

Points3 ObjectTrack::posed_vertices(int t) const {
  const Eigen::Vector3d& r = rotation.at(static_cast<size_t>(t));
  const double angle = r.norm();
  const Eigen::Matrix3d R =
      angle > 0 ? Eigen::AngleAxisd(angle, r / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
  Points3 out = (scale * mesh.vertices) * R.transpose();
  out.rowwise() += translation.at(static_cast<size_t>(t)).transpose();
  return out;
}

bool Sequence::has(Agent agent) const { return std::find(agents.begin(), agents.end(), agent) != agents.end(); }

namespace {

// Every problem of a sequence, "<file>: <field>: <what was found>, expected <what>".
class Problems {
 public:
  void add(const fs::path& file, const std::string& field, const std::string& msg) {
    lines_.push_back(field.empty() ? fmt::format("{}: {}", file.string(), msg)
                                   : fmt::format("{}: {}: {}", file.string(), field, msg));
  }
  bool empty() const { return lines_.empty(); }
  size_t size() const { return lines_.size(); }
  [[noreturn]] void raise(const fs::path& dir) const {
    std::string msg =
        fmt::format("sequence {} has {} problem{}:", dir.string(), lines_.size(), lines_.size() == 1 ? "" : "s");
    for (const auto& l : lines_) msg += "\n  " + l;
    throw std::runtime_error(msg);
  }

 private:
  std::vector<std::string> lines_;
};

// JSON has no NaN or Infinity; Python's json module writes them as bare tokens and nlohmann writes
// them as null. Bare tokens are turned into null so that the loader can name the field that holds one
// instead of failing on the whole file.
std::optional<json> parse_json_file(const fs::path& path, Problems& problems) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    problems.add(path, "", "file is missing or unreadable");
    return std::nullopt;
  }
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    static const std::regex nonfinite(R"((-?\bInfinity\b|\bNaN\b))");
    const std::string patched = std::regex_replace(text, nonfinite, "null");
    if (patched != text) {
      try {
        return json::parse(patched);
      } catch (const json::parse_error&) {
      }
    }
    problems.add(path, "", fmt::format("is not valid JSON ({})", e.what()));
    return std::nullopt;
  }
}

std::string kind_of(const json& j) {
  if (j.is_null()) return "null (NaN or Inf when written)";
  if (j.is_boolean()) return "a boolean";
  if (j.is_number()) return "a number";
  if (j.is_string()) return "a string";
  if (j.is_array()) return fmt::format("an array of {}", j.size());
  return "an object";
}

bool read_number(const json& j, const fs::path& file, const std::string& field, Problems& p, double& out) {
  if (!j.is_number()) {
    p.add(file, field, fmt::format("is {}, expected a finite number", kind_of(j)));
    return false;
  }
  out = j.get<double>();
  if (!std::isfinite(out)) {
    p.add(file, field, fmt::format("is {}, expected a finite number", out));
    return false;
  }
  return true;
}

// A fixed-length vector; the first bad element is reported (one line per vector, not per element).
template <int N>
bool read_fixed(const json& j, const fs::path& file, const std::string& field, Problems& p,
                Eigen::Matrix<double, N, 1>& out) {
  if (!j.is_array() || j.size() != static_cast<size_t>(N)) {
    p.add(file, field, fmt::format("is {}, expected an array of {} numbers", kind_of(j), N));
    return false;
  }
  for (int k = 0; k < N; ++k) {
    if (!read_number(j[static_cast<size_t>(k)], file, fmt::format("{}[{}]", field, k), p, out[k])) return false;
  }
  return true;
}

// [T][N] per-frame vectors. `single_ok` accepts one [N] vector for all frames (betas).
template <int N>
void read_track(const json& parent, const char* key, size_t frames, const fs::path& file, const std::string& prefix,
                Problems& p, std::vector<Eigen::Matrix<double, N, 1>>& out, bool single_ok = false) {
  const std::string field = prefix + "." + key;
  if (!parent.contains(key)) {
    p.add(file, field, fmt::format("is missing, expected [{}][{}] numbers", frames, N));
    return;
  }
  const json& j = parent[key];
  out.assign(frames, Eigen::Matrix<double, N, 1>::Zero());
  if (single_ok && j.is_array() && j.size() == static_cast<size_t>(N) && (j.empty() || !j[0].is_array())) {
    Eigen::Matrix<double, N, 1> v;
    if (read_fixed<N>(j, file, field, p, v)) out.assign(frames, v);
    return;
  }
  if (!j.is_array()) {
    p.add(file, field, fmt::format("is {}, expected [{}][{}] numbers", kind_of(j), frames, N));
    return;
  }
  if (j.size() != frames) {
    p.add(file, field, fmt::format("has {} frames, expected {} (the frames of sequence.json)", j.size(), frames));
    return;
  }
  for (size_t t = 0; t < frames; ++t) read_fixed<N>(j[t], file, fmt::format("{}[{}]", field, t), p, out[t]);
}

fs::path resolve(const fs::path& root, const std::string& rel) {
  const fs::path p(rel);
  return p.is_absolute() ? p : root / p;
}

void read_hand(const json& j, const std::string& side, size_t frames, const fs::path& file, const fs::path& root,
               bool allow_vertices, Problems& p, HandTrack& hand) {
  if (!j.is_object()) {
    p.add(file, side, fmt::format("is {}, expected an object", kind_of(j)));
    return;
  }
  if (j.contains("flat_hand_mean")) {
    if (j["flat_hand_mean"].is_boolean())
      hand.flat_hand_mean = j["flat_hand_mean"].get<bool>();
    else
      p.add(file, side + ".flat_hand_mean", fmt::format("is {}, expected true or false", kind_of(j["flat_hand_mean"])));
  }
  std::vector<Eigen::Matrix<double, 3, 1>> phi, gamma;
  read_track<3>(j, "global_orient", frames, file, side, p, phi);
  read_track<3>(j, "transl", frames, file, side, p, gamma);
  read_track<45>(j, "hand_pose", frames, file, side, p, hand.hand_pose);
  read_track<10>(j, "betas", frames, file, side, p, hand.betas, true);
  hand.global_orient.assign(phi.begin(), phi.end());
  hand.transl.assign(gamma.begin(), gamma.end());
  if (j.contains("vertices")) {
    const std::string field = side + ".vertices";
    if (!allow_vertices) {
      p.add(file, field, "is given, expected vertices only in the ground truth");
    } else if (!j["vertices"].is_string()) {
      p.add(file, field, fmt::format("is {}, expected the name of a [T, V, 3] .npy file", kind_of(j["vertices"])));
    } else {
      hand.vertices_file = resolve(root, j["vertices"].get<std::string>());
      if (!fs::exists(hand.vertices_file)) {
        p.add(hand.vertices_file, "", fmt::format("is missing (named by {} in {})", field, file.filename().string()));
      } else {
        try {
          const NpyArray a = read_npy(hand.vertices_file);
          if (a.shape.size() != 3 || a.shape[0] != static_cast<int64_t>(frames) || a.shape[2] != 3 || a.shape[1] < 1) {
            p.add(hand.vertices_file, "shape",
                  fmt::format("is {}, expected ({}, V, 3) for {} frames", a.shape_string(), frames, frames));
          } else {
            const auto v = a.to_double();  // throws on NaN / Inf, naming the file
            const auto nv = static_cast<Eigen::Index>(a.shape[1]);
            hand.vertices.resize(frames);
            for (size_t t = 0; t < frames; ++t)
              hand.vertices[t] = Eigen::Map<const Points3>(v.data() + t * static_cast<size_t>(nv) * 3, nv, 3);
          }
        } catch (const std::exception& e) {
          p.add(hand.vertices_file, "", e.what());
        }
      }
    }
  }
}

void read_object(const json& j, size_t frames, const fs::path& file, const fs::path& root, Problems& p,
                 ObjectTrack& obj) {
  if (!j.is_object()) {
    p.add(file, "object", fmt::format("is {}, expected an object", kind_of(j)));
    return;
  }
  if (!j.contains("mesh") || !j["mesh"].is_string()) {
    p.add(file, "object.mesh", "is missing or not a string, expected the canonical mesh file (.obj or .ply)");
  } else {
    obj.mesh_file = resolve(root, j["mesh"].get<std::string>());
    if (!fs::exists(obj.mesh_file)) {
      p.add(obj.mesh_file, "", fmt::format("is missing (named by object.mesh in {})", file.filename().string()));
    } else {
      try {
        obj.mesh = read_mesh(obj.mesh_file);
      } catch (const std::exception& e) {
        p.add(obj.mesh_file, "", e.what());  // read_mesh messages already start with the file name
      }
    }
  }
  if (!j.contains("scale")) {
    obj.scale = 1.0;
  } else if (read_number(j["scale"], file, "object.scale", p, obj.scale) && obj.scale <= 0) {
    p.add(file, "object.scale", fmt::format("is {}, expected a positive number", obj.scale));
  }
  std::vector<Eigen::Matrix<double, 3, 1>> rot, trans;
  read_track<3>(j, "rotation", frames, file, "object", p, rot);
  read_track<3>(j, "translation", frames, file, "object", p, trans);
  obj.rotation.assign(rot.begin(), rot.end());
  obj.translation.assign(trans.begin(), trans.end());
}

// Reads initial.json or gt.json. `required` lists agents that must be present.
SequenceState read_state(const fs::path& file, const fs::path& root, size_t frames, const std::vector<Agent>& agents,
                         bool is_gt, Problems& p) {
  SequenceState s;
  const auto j = parse_json_file(file, p);
  if (!j) return s;
  if (!j->is_object()) {
    p.add(file, "", fmt::format("is {}, expected a JSON object with keys right, left, object", kind_of(*j)));
    return s;
  }
  for (auto it = j->begin(); it != j->end(); ++it) {
    Agent a;
    if (!parse_agent(it.key(), a)) {
      p.add(file, it.key(), "is not an agent, expected right, left or object");
      continue;
    }
    if (std::find(agents.begin(), agents.end(), a) == agents.end()) {
      p.add(file, it.key(), "is given, but sequence.json's agents do not list it");
      continue;
    }
    if (a == Agent::kObject) {
      s.object.emplace();
      read_object(*it, frames, file, root, p, *s.object);
    } else {
      auto& h = s.hand(a);
      h.emplace();
      read_hand(*it, it.key(), frames, file, root, is_gt, p, *h);
    }
  }
  if (!is_gt) {
    for (Agent a : agents) {
      if (!j->contains(agent_name(a)))
        p.add(file, agent_name(a), "is missing, expected an initial estimate for every agent of sequence.json");
    }
  }
  return s;
}

// Keeps the entries of the selected frames.
template <typename T>
void select(std::vector<T>& v, const std::vector<int>& keep) {
  if (v.empty()) return;
  std::vector<T> out;
  out.reserve(keep.size());
  for (int i : keep) out.push_back(v[static_cast<size_t>(i)]);
  v = std::move(out);
}

void select_state(SequenceState& s, const std::vector<int>& keep) {
  for (auto* h : {&s.right, &s.left}) {
    if (!*h) continue;
    select((*h)->global_orient, keep);
    select((*h)->transl, keep);
    select((*h)->hand_pose, keep);
    select((*h)->betas, keep);
    select((*h)->vertices, keep);
  }
  if (s.object) {
    select(s.object->rotation, keep);
    select(s.object->translation, keep);
  }
}

// A mask's single channel; multi-channel files are accepted when all channels are equal.
bool mask_channel(const cv::Mat& m, const fs::path& file, Problems& p, cv::Mat& out) {
  if (m.depth() != CV_8U) {
    p.add(file, "", fmt::format("has {}-bit samples, expected an 8-bit mask", m.elemSize1() * 8));
    return false;
  }
  if (m.channels() == 1) {
    out = m;
    return true;
  }
  std::vector<cv::Mat> ch;
  cv::split(m, ch);
  for (size_t c = 1; c < std::min<size_t>(ch.size(), 3); ++c) {
    if (cv::countNonZero(ch[c] != ch[0]) != 0) {
      p.add(file, "", fmt::format("has {} channels that differ, expected a single-channel mask", m.channels()));
      return false;
    }
  }
  out = ch[0];
  return true;
}

std::string value_list(const std::set<int>& values) {
  std::string s;
  int n = 0;
  for (int v : values) {
    if (n++ == 5) {
      s += ", ...";
      break;
    }
    s += (s.empty() ? "" : ", ") + std::to_string(v);
  }
  return s;
}

std::set<int> distinct_values(const cv::Mat& m) {
  int hist[256] = {};
  for (int r = 0; r < m.rows; ++r) {
    const auto* row = m.ptr<uint8_t>(r);
    for (int c = 0; c < m.cols; ++c) ++hist[row[c]];
  }
  std::set<int> s;
  for (int v = 0; v < 256; ++v)
    if (hist[v]) s.insert(v);
  return s;
}

cv::Mat downscale_mask(const cv::Mat& m01, cv::Size size) {
  if (m01.size() == size) return m01;
  cv::Mat f, small;
  m01.convertTo(f, CV_32F);
  cv::resize(f, small, size, 0, 0, cv::INTER_AREA);
  cv::Mat out = small >= 0.5f;  // 0 / 255
  return out / 255;
}

// The steps of load_sequence, in the order it takes them; each adds what is wrong to `p` and goes on,
// so that one load names every problem of a sequence at once.

// sequence.json of `dir` as a JSON object; raises at once when there is none, since nothing else can
// be checked then.
json read_sequence_json(const fs::path& dir, Problems& p) {
  const fs::path seq_file = dir / "sequence.json";
  if (!fs::is_directory(dir)) {
    p.add(dir, "", "is not a folder, expected a sequence folder holding sequence.json");
    p.raise(dir);
  }
  auto jopt = parse_json_file(seq_file, p);
  if (!jopt) p.raise(dir);
  if (!jopt->is_object()) {
    p.add(seq_file, "", fmt::format("is {}, expected a JSON object", kind_of(*jopt)));
    p.raise(dir);
  }
  return std::move(*jopt);
}

// format, version, name, hand_model and generator.
void read_header(const json& j, const fs::path& dir, const fs::path& seq_file, Problems& p, Sequence& seq) {
  if (j.contains("format") && j["format"] != "handsplat-sequence")
    p.add(seq_file, "format", fmt::format("is {}, expected \"handsplat-sequence\"", j["format"].dump()));
  if (j.contains("version") && j["version"] != 1)
    p.add(seq_file, "version", fmt::format("is {}, expected 1", j["version"].dump()));
  seq.name = j.value("name", dir.filename().string());
  if (j.contains("hand_model")) {
    if (j["hand_model"].is_string())
      seq.hand_model = j["hand_model"].get<std::string>();
    else
      p.add(seq_file, "hand_model",
            fmt::format("is {}, expected \"procedural\" or \"mano\"", kind_of(j["hand_model"])));
  }
  if (j.contains("generator")) {
    if (!j["generator"].is_object()) {
      p.add(seq_file, "generator",
            fmt::format("is {}, expected an object of generation parameters", kind_of(j["generator"])));
    } else {
      for (auto it = j["generator"].begin(); it != j["generator"].end(); ++it)
        seq.generator[it.key()] = it->is_string() ? it->get<std::string>() : it->dump();
    }
  }
}

Intrinsics read_intrinsics(const json& j, const fs::path& seq_file, Problems& p) {
  Intrinsics K;
  if (!j.contains("intrinsics") || !j["intrinsics"].is_object()) {
    p.add(seq_file, "intrinsics", "is missing, expected {fx, fy, cx, cy, width, height}");
    return K;
  }
  const json& ji = j["intrinsics"];
  for (auto [key, dst] : {std::pair{"fx", &K.fx}, {"fy", &K.fy}, {"cx", &K.cx}, {"cy", &K.cy}}) {
    const std::string field = std::string("intrinsics.") + key;
    if (!ji.contains(key))
      p.add(seq_file, field, "is missing, expected a number of pixels");
    else if (read_number(ji[key], seq_file, field, p, *dst) && (key[0] == 'f') && *dst <= 0)
      p.add(seq_file, field, fmt::format("is {}, expected a positive focal length", *dst));
  }
  for (auto [key, dst] : {std::pair{"width", &K.width}, {"height", &K.height}}) {
    const std::string field = std::string("intrinsics.") + key;
    if (!ji.contains(key) || !ji[key].is_number_integer() || ji[key].get<long long>() <= 0 ||
        ji[key].get<long long>() > 65536)
      p.add(seq_file, field,
            fmt::format("is {}, expected a positive whole number of pixels",
                        ji.contains(key) ? ji[key].dump() : "missing"));
    else
      *dst = ji[key].get<int>();
  }
  return K;
}

// The agents listed, each once, in the canonical order right, left, object.
std::vector<Agent> read_agents(const json& j, const fs::path& seq_file, Problems& p) {
  std::vector<Agent> agents;
  if (!j.contains("agents") || !j["agents"].is_array() || j["agents"].empty()) {
    p.add(seq_file, "agents", "is missing or empty, expected a list such as [\"right\", \"left\", \"object\"]");
    return agents;
  }
  std::set<int> seen;
  for (size_t k = 0; k < j["agents"].size(); ++k) {
    const json& a = j["agents"][k];
    Agent agent;
    if (!a.is_string() || !parse_agent(a.get<std::string>(), agent)) {
      p.add(seq_file, fmt::format("agents[{}]", k), fmt::format("is {}, expected right, left or object", a.dump()));
    } else if (!seen.insert(static_cast<int>(agent)).second) {
      p.add(seq_file, fmt::format("agents[{}]", k), fmt::format("repeats {}", a.dump()));
    }
  }
  for (Agent a : kAllAgents)
    if (seen.count(static_cast<int>(a))) agents.push_back(a);
  return agents;
}

// true for "label_map" (one HOLD-style label image per frame), false for "per_agent" (the default).
bool read_label_map_mode(const json& j, const fs::path& seq_file, Problems& p) {
  if (!j.contains("masks")) return false;
  const std::string m = j["masks"].is_string() ? j["masks"].get<std::string>() : "";
  if (m == "label_map") return true;
  if (m != "per_agent")
    p.add(seq_file, "masks", fmt::format("is {}, expected \"per_agent\" or \"label_map\"", j["masks"].dump()));
  return false;
}

struct FrameFiles {
  fs::path image;
  std::array<fs::path, kNumAgents> masks;  // per_agent mode, indexed by Agent
  fs::path label;                          // label_map mode
};

// The files of every frame, which must exist; decoding is left to the selected frames (load_frame).
std::vector<FrameFiles> read_frame_files(const json& j, const fs::path& dir, const fs::path& seq_file,
                                         const std::vector<Agent>& agents, bool label_map, Problems& p) {
  std::vector<FrameFiles> files;
  if (!j.contains("frames") || !j["frames"].is_array() || j["frames"].empty()) {
    p.add(seq_file, "frames", "is missing or empty, expected a list of {image, masks} entries");
    return files;
  }
  const json& jf = j["frames"];
  files.resize(jf.size());
  for (size_t t = 0; t < jf.size(); ++t) {
    const std::string field = fmt::format("frames[{}]", t);
    const json& f = jf[t];
    if (!f.is_object()) {
      p.add(seq_file, field, fmt::format("is {}, expected an object with image and masks", kind_of(f)));
      continue;
    }
    auto need_file = [&](const json& parent, const std::string& key, const std::string& fld, fs::path& out) {
      if (!parent.contains(key) || !parent[key].is_string()) {
        p.add(seq_file, fld, "is missing, expected a file name relative to the sequence folder");
        return;
      }
      out = resolve(dir, parent[key].get<std::string>());
      if (!fs::is_regular_file(out)) p.add(out, "", fmt::format("is missing (named by {} in sequence.json)", fld));
    };
    need_file(f, "image", field + ".image", files[t].image);
    if (label_map) {
      need_file(f, "label", field + ".label", files[t].label);
    } else if (!f.contains("masks") || !f["masks"].is_object()) {
      p.add(seq_file, field + ".masks", "is missing, expected {agent: mask file} for every agent");
    } else {
      for (Agent a : agents)
        need_file(f["masks"], agent_name(a), fmt::format("{}.masks.{}", field, agent_name(a)),
                  files[t].masks[static_cast<size_t>(a)]);
    }
  }
  return files;
}

// The initial estimate and, when asked for and present, the ground truth, over all `frames`.
void read_states(const json& j, const fs::path& dir, const fs::path& seq_file, size_t frames,
                 const SequenceLoadOptions& options, Problems& p, Sequence& seq) {
  if (!j.contains("initial") || !j["initial"].is_string()) {
    p.add(seq_file, "initial", "is missing, expected the initial-estimate file (e.g. \"initial.json\")");
  } else if (frames > 0) {
    seq.initial = read_state(resolve(dir, j["initial"].get<std::string>()), dir, frames, seq.agents, false, p);
  }
  if (options.load_ground_truth && j.contains("ground_truth")) {
    if (!j["ground_truth"].is_string())
      p.add(seq_file, "ground_truth", "is not a string, expected a file name");
    else if (frames > 0)
      seq.ground_truth =
          read_state(resolve(dir, j["ground_truth"].get<std::string>()), dir, frames, seq.agents, true, p);
  }
}

// The source indices options.first, + stride, ... of `frames`, at most options.count of them.
std::vector<int> select_frames(const SequenceLoadOptions& options, size_t frames, Problems& p) {
  std::vector<int> keep;
  if (options.stride < 1) p.add("load options", "stride", fmt::format("is {}, expected >= 1", options.stride));
  if (options.downscale < 1) p.add("load options", "downscale", fmt::format("is {}, expected >= 1", options.downscale));
  if (options.count == 0 || options.count < -1)
    p.add("load options", "count", fmt::format("is {}, expected -1 (all) or a positive number", options.count));
  if (frames > 0 && (options.first < 0 || options.first >= static_cast<int>(frames)))
    p.add("load options", "first", fmt::format("is {}, expected a frame in [0, {})", options.first, frames));
  if (options.stride >= 1 && options.first >= 0) {
    for (int t = options.first; t < static_cast<int>(frames); t += options.stride) {
      if (options.count > 0 && static_cast<int>(keep.size()) == options.count) break;
      keep.push_back(t);
    }
  }
  return keep;
}

// How the selected frames are decoded: checked against the intrinsics' size, downscaled by k to out_size.
struct FrameDecoding {
  const Sequence& seq;
  const Intrinsics& K;
  bool label_map = false;
  bool load_images = true;
  int k = 1;
  cv::Size out_size;
  bool sized() const { return K.width > 0 && K.height > 0; }
};

// A mask or label image as one 8-bit channel, its size checked; false (with the problem added) when unusable.
bool load_mask_image(const FrameDecoding& d, const fs::path& file, Problems& p, cv::Mat& out) {
  if (file.empty() || !fs::is_regular_file(file)) return false;
  const cv::Mat raw = io::imread(file.string(), cv::IMREAD_UNCHANGED);
  if (raw.empty()) {
    p.add(file, "", "cannot be decoded as an image, expected a PNG mask");
    return false;
  }
  if (d.sized() && (raw.cols != d.K.width || raw.rows != d.K.height)) {
    p.add(file, "size",
          fmt::format("is {}x{}, expected {}x{} (intrinsics of sequence.json)", raw.cols, raw.rows, d.K.width,
                      d.K.height));
    return false;
  }
  return mask_channel(raw, file, p, out);
}

// label_map mode: the listed agents' masks from one label image (HOLD's values 50, 150, 250).
void load_label_masks(const FrameDecoding& d, const fs::path& file, Problems& p, SequenceFrame& fr) {
  cv::Mat lab;
  if (!load_mask_image(d, file, p, lab)) return;
  const auto values = distinct_values(lab);
  std::set<int> bad;
  for (int v : values) {
    if (v != kHoldLabelBackground && v != kHoldLabelObject && v != kHoldLabelRight && v != kHoldLabelLeft)
      bad.insert(v);
  }
  const std::pair<int, Agent> labels[] = {
      {kHoldLabelRight, Agent::kRight}, {kHoldLabelLeft, Agent::kLeft}, {kHoldLabelObject, Agent::kObject}};
  for (auto [v, a] : labels) {
    if (values.count(v) && !d.seq.has(a))
      p.add(file, "",
            fmt::format("has pixels labelled {} ({}), but sequence.json's agents do not list {}", v, agent_name(a),
                        agent_name(a)));
  }
  if (!bad.empty()) {
    p.add(file, "",
          fmt::format("has label values {}, expected only 0, 50 (object), 150 (right), 250 (left)", value_list(bad)));
    return;
  }
  for (auto [v, a] : labels) {
    if (!d.seq.has(a)) continue;
    cv::Mat m = (lab == v) / 255;
    fr.masks[static_cast<size_t>(a)] = downscale_mask(m, d.out_size);
  }
}

// per_agent mode: one binary mask file per agent, 0/1 or 0/255.
void load_agent_masks(const FrameDecoding& d, const FrameFiles& files, Problems& p, SequenceFrame& fr) {
  for (Agent a : d.seq.agents) {
    const auto& file = files.masks[static_cast<size_t>(a)];
    cv::Mat m;
    if (!load_mask_image(d, file, p, m)) continue;
    const auto values = distinct_values(m);
    const bool is01 = std::all_of(values.begin(), values.end(), [](int v) { return v == 0 || v == 1; });
    const bool is0255 = std::all_of(values.begin(), values.end(), [](int v) { return v == 0 || v == 255; });
    if (!is01 && !is0255) {
      std::set<int> bad;
      for (int v : values)
        if (v != 0 && v != 255) bad.insert(v);
      p.add(file, "", fmt::format("is not binary: has values {}, expected only 0 and 255", value_list(bad)));
      continue;
    }
    cv::Mat m01 = is0255 ? cv::Mat(m / 255) : m.clone();
    fr.masks[static_cast<size_t>(a)] = downscale_mask(m01, d.out_size);
  }
}

// Frame t: its RGB image and masks, decoded when options.load_images.
SequenceFrame load_frame(const FrameDecoding& d, int t, const FrameFiles& files, Problems& p) {
  SequenceFrame fr;
  fr.source_index = t;
  fr.image_file = files.image;
  if (!d.load_images) return fr;
  if (!fr.image_file.empty() && fs::is_regular_file(fr.image_file)) {
    cv::Mat bgr = io::imread(fr.image_file.string(), cv::IMREAD_COLOR);
    if (bgr.empty()) {
      p.add(fr.image_file, "", "cannot be decoded as an image, expected a PNG or JPG frame");
    } else if (d.sized() && (bgr.cols != d.K.width || bgr.rows != d.K.height)) {
      p.add(fr.image_file, "size",
            fmt::format("is {}x{}, expected {}x{} (intrinsics of sequence.json)", bgr.cols, bgr.rows, d.K.width,
                        d.K.height));
    } else {
      cv::cvtColor(bgr, fr.image, cv::COLOR_BGR2RGB);
      if (d.k > 1) cv::resize(fr.image, fr.image, d.out_size, 0, 0, cv::INTER_AREA);
    }
  }
  if (d.label_map)
    load_label_masks(d, files.label, p, fr);
  else
    load_agent_masks(d, files, p, fr);
  return fr;
}

}  // namespace

Sequence load_sequence(const fs::path& dir, const SequenceLoadOptions& options) {
  Problems p;
  Sequence seq;
  seq.root = dir;
  const fs::path seq_file = dir / "sequence.json";
  const json j = read_sequence_json(dir, p);
  read_header(j, dir, seq_file, p, seq);
  const Intrinsics K = read_intrinsics(j, seq_file, p);
  seq.agents = read_agents(j, seq_file, p);
  const bool label_map = read_label_map_mode(j, seq_file, p);
  const std::vector<FrameFiles> files = read_frame_files(j, dir, seq_file, seq.agents, label_map, p);
  read_states(j, dir, seq_file, files.size(), options, p, seq);
  const std::vector<int> keep = select_frames(options, files.size(), p);

  const int k = std::max(1, options.downscale);
  const cv::Size out_size(std::max(1, static_cast<int>(std::lround(static_cast<double>(K.width) / k))),
                          std::max(1, static_cast<int>(std::lround(static_cast<double>(K.height) / k))));
  const FrameDecoding decoding{seq, K, label_map, options.load_images, k, out_size};
  for (int t : keep) seq.frames.push_back(load_frame(decoding, t, files[static_cast<size_t>(t)], p));

  if (!p.empty()) p.raise(dir);
  select_state(seq.initial, keep);
  if (seq.ground_truth) select_state(*seq.ground_truth, keep);
  seq.intrinsics = k > 1 ? K.resized(out_size.width, out_size.height) : K;
  return seq;
}

}  // namespace handsplat::io
