// The hand model folder format (docs/hand_model_format.md): model.json plus one .npy per array, each
// shape checked against the header's counts on load. Partners: include/handsplat/models/hand_model.hpp,
// include/handsplat/io/npy.hpp, tools/convert_mano.py and tools/make_hand_model.py (the writers in Python).
#include <fmt/format.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "handsplat/io/atomic_file.hpp"
#include "handsplat/io/npy.hpp"
#include "handsplat/models/hand_model.hpp"

namespace handsplat::models {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kFormatName = "handsplat-hand-model";
constexpr int kFormatVersion = 1;

struct JsonFile {
  fs::path path;
  json j;

  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw std::runtime_error(fmt::format("{}: field '{}': {}", path.string(), field, what));
  }
  const json& get(const std::string& field) const {
    auto it = j.find(field);
    if (it == j.end()) fail(field, "missing");
    return *it;
  }
  std::string str(const std::string& field) const {
    const json& v = get(field);
    if (!v.is_string()) fail(field, fmt::format("found {}, expected a string", v.dump()));
    return v.get<std::string>();
  }
  int64_t integer(const std::string& field) const {
    const json& v = get(field);
    if (!v.is_number_integer()) fail(field, fmt::format("found {}, expected an integer", v.dump()));
    return v.get<int64_t>();
  }
  template <size_t N>
  std::array<int, N> int_array(const std::string& field) const {
    const json& v = get(field);
    if (!v.is_array() || v.size() != N)
      fail(field, fmt::format("found {}, expected a list of {} integers", v.dump(), N));
    std::array<int, N> out{};
    for (size_t i = 0; i < N; ++i) {
      if (!v[i].is_number_integer()) fail(field, fmt::format("entry {} is {}, expected an integer", i, v[i].dump()));
      out[i] = v[i].get<int>();
    }
    return out;
  }
};

}  // namespace

HandModel HandModel::load(const fs::path& dir) {
  JsonFile header{dir / "model.json", {}};
  {
    std::ifstream f(header.path);
    if (!f)
      throw std::runtime_error(
          fmt::format("{}: cannot open (expected a hand model folder with model.json)", header.path.string()));
    try {
      header.j = json::parse(f);
    } catch (const json::exception& e) {
      throw std::runtime_error(fmt::format("{}: invalid JSON: {}", header.path.string(), e.what()));
    }
    if (!header.j.is_object())
      throw std::runtime_error(fmt::format("{}: expected a JSON object", header.path.string()));
  }
  if (header.str("format") != kFormatName)
    header.fail("format", fmt::format("found \"{}\", expected \"{}\"", header.str("format"), kFormatName));
  if (header.integer("version") != kFormatVersion)
    header.fail("version", fmt::format("found {}, expected {}", header.integer("version"), kFormatVersion));

  HandModelData d;
  d.name = header.str("name");
  const std::string side = header.str("side");
  if (side != "right" && side != "left")
    header.fail("side", fmt::format("found \"{}\", expected \"right\" or \"left\"", side));
  d.side = side == "right" ? HandSide::kRight : HandSide::kLeft;
  {
    const json& f = header.get("flat_hand_mean");
    if (!f.is_boolean()) header.fail("flat_hand_mean", fmt::format("found {}, expected true or false", f.dump()));
    d.flat_hand_mean_default = f.get<bool>();
  }
  const int64_t V = header.integer("num_vertices");
  const int64_t F = header.integer("num_faces");
  if (V < 1 || V > 10'000'000) header.fail("num_vertices", fmt::format("found {}, expected 1..10000000", V));
  if (F < 1 || F > 20'000'000) header.fail("num_faces", fmt::format("found {}, expected 1..20000000", F));
  const std::pair<const char*, int64_t> dims[] = {
      {"num_joints", kNumJoints}, {"num_shape", kNumShape}, {"num_pose_features", kNumPoseFeatures}};
  for (const auto& [field, want] : dims)
    if (header.integer(field) != want)
      header.fail(field, fmt::format("found {}, expected {}", header.integer(field), want));
  d.parents = header.int_array<kNumJoints>("parents");
  if (d.parents != kManoParents)
    header.fail("parents", fmt::format("found {}, expected the MANO tree [-1,0,1,2,0,4,5,0,7,8,0,10,11,0,13,14]",
                                       header.get("parents").dump()));
  d.fingertip_ids = header.int_array<kNumFingertips>("fingertip_ids");
  for (int i = 0; i < kNumFingertips; ++i)
    if (d.fingertip_ids[i] < 0 || d.fingertip_ids[i] >= V)
      header.fail("fingertip_ids", fmt::format("entry {} is {}, expected 0..{}", i, d.fingertip_ids[i], V - 1));

  const json& files = header.get("files");
  if (!files.is_object()) header.fail("files", "expected an object mapping array names to .npy file names");
  auto array = [&](const char* key, const std::vector<int64_t>& shape) {
    auto it = files.find(key);
    if (it == files.end() || !it->is_string()) header.fail(fmt::format("files.{}", key), "missing or not a string");
    const std::string name = it->get<std::string>();
    if (name.empty() || fs::path(name).is_absolute() || name.find("..") != std::string::npos)
      header.fail(fmt::format("files.{}", key), fmt::format("\"{}\" is not a plain file name in the folder", name));
    io::NpyArray a = io::read_npy(dir / name);
    a.require_shape(shape, key);
    return a;
  };
  auto to_rows = [](const io::NpyArray& a, int64_t rows, int64_t cols, RowMatrixXd& m) {
    const std::vector<double> v = a.to_double();
    m = Eigen::Map<const RowMatrixXd>(v.data(), rows, cols);
  };
  {
    const std::vector<double> v = array("v_template", {V, 3}).to_double();
    d.v_template = Eigen::Map<const RowMatrix<3>>(v.data(), V, 3);
  }
  {
    const io::NpyArray a = array("faces", {F, 3});
    const std::vector<int32_t> v = a.to_int32();
    d.faces = Eigen::Map<const RowMatrixXi>(v.data(), F, 3);
    for (int64_t i = 0; i < 3 * F; ++i)
      if (v[i] < 0 || v[i] >= V)
        throw std::runtime_error(fmt::format("{}: faces: entry [{}][{}] = {} is out of range, expected 0..{}",
                                             a.path.string(), i / 3, i % 3, v[i], V - 1));
  }
  to_rows(array("j_regressor", {kNumJoints, V}), kNumJoints, V, d.j_regressor);
  to_rows(array("weights", {V, kNumJoints}), V, kNumJoints, d.weights);
  to_rows(array("shapedirs", {V, 3, kNumShape}), 3 * V, kNumShape, d.shapedirs);
  to_rows(array("posedirs", {V, 3, kNumPoseFeatures}), 3 * V, kNumPoseFeatures, d.posedirs);
  {
    const std::vector<double> v = array("hands_mean", {kNumPose}).to_double();
    d.hands_mean = Eigen::Map<const Eigen::Matrix<double, kNumPose, 1>>(v.data());
  }
  return HandModel(std::move(d), dir.string());
}

void HandModel::save(const fs::path& dir, bool float64) const {
  const auto& d = data_;
  if (d.num_vertices() == 0) throw std::runtime_error(fmt::format("{}: cannot save an empty hand model", dir.string()));
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error(fmt::format("{}: cannot create folder: {}", dir.string(), ec.message()));
  const io::NpyDtype dt = float64 ? io::NpyDtype::kFloat64 : io::NpyDtype::kFloat32;
  const int64_t V = d.num_vertices(), F = d.num_faces();
  auto put = [&](const char* file, const std::vector<int64_t>& shape, const double* p, Eigen::Index n) {
    io::write_npy(dir / file, shape, std::span<const double>(p, static_cast<size_t>(n)), dt);
  };
  put("v_template.npy", {V, 3}, d.v_template.data(), d.v_template.size());
  {
    const std::vector<int32_t> f(d.faces.data(), d.faces.data() + d.faces.size());
    io::write_npy(dir / "faces.npy", {F, 3}, std::span<const int32_t>(f));
  }
  put("j_regressor.npy", {kNumJoints, V}, d.j_regressor.data(), d.j_regressor.size());
  put("weights.npy", {V, kNumJoints}, d.weights.data(), d.weights.size());
  put("shapedirs.npy", {V, 3, kNumShape}, d.shapedirs.data(), d.shapedirs.size());
  put("posedirs.npy", {V, 3, kNumPoseFeatures}, d.posedirs.data(), d.posedirs.size());
  put("hands_mean.npy", {kNumPose}, d.hands_mean.data(), d.hands_mean.size());

  json j;
  j["format"] = kFormatName;
  j["version"] = kFormatVersion;
  j["name"] = d.name;
  j["side"] = d.is_right() ? "right" : "left";
  j["units"] = "metres";
  j["num_vertices"] = V;
  j["num_faces"] = F;
  j["num_joints"] = kNumJoints;
  j["num_shape"] = kNumShape;
  j["num_pose_features"] = kNumPoseFeatures;
  j["flat_hand_mean"] = flat_hand_mean_;
  j["parents"] = d.parents;
  j["fingertip_ids"] = d.fingertip_ids;
  j["files"] = {{"v_template", "v_template.npy"}, {"faces", "faces.npy"},         {"j_regressor", "j_regressor.npy"},
                {"weights", "weights.npy"},       {"shapedirs", "shapedirs.npy"}, {"posedirs", "posedirs.npy"},
                {"hands_mean", "hands_mean.npy"}};
  io::write_file_atomically(dir / "model.json", j.dump(2) + "\n");
}

}  // namespace handsplat::models
