// OpenEXR read/write of named float planes via the Imf C++ API (OutputFile/InputFile/FrameBuffer), plus
// the RGB loss-weight reader. Partners: include/handsplat/io/exr_image.hpp, tests/io/test_exr_image.cpp.
#include "handsplat/io/exr_image.hpp"

#include <IexBaseExc.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <fmt/format.h>

#include <cmath>
#include <set>
#include <stdexcept>
#include <system_error>

#include "handsplat/io/atomic_file.hpp"
#include "handsplat/io/camera_json.hpp"  // kMaxImageSide

namespace handsplat::io {
namespace {

namespace fs = std::filesystem;

std::runtime_error error(const fs::path& path, const std::string& what) {
  return std::runtime_error(fmt::format("{}: {}", path.string(), what));
}

std::string channel_list(const ExrImage& img) {
  std::string names;
  for (const auto& [name, plane] : img.channels) names += (names.empty() ? "" : ", ") + name;
  return names.empty() ? "none" : names;
}

}  // namespace

const std::vector<float>& ExrImage::channel(const std::string& name) const {
  const auto it = channels.find(name);
  if (it == channels.end()) {
    throw std::runtime_error(
        fmt::format("{}: no channel '{}' (channels present: {})", source, name, channel_list(*this)));
  }
  return it->second;
}

void write_exr(const fs::path& path, int width, int height, const std::vector<ExrChannel>& channels) {
  if (width < 1 || width > kMaxImageSide || height < 1 || height > kMaxImageSide) {
    throw error(path,
                fmt::format("image size {}x{}, expected width and height in 1..{}", width, height, kMaxImageSide));
  }
  if (channels.empty()) throw error(path, "no channels to write");
  std::set<std::string> seen;
  for (const ExrChannel& c : channels) {
    if (c.name.empty()) throw error(path, "a channel has an empty name");
    if (!seen.insert(c.name).second) throw error(path, fmt::format("channel '{}' given twice", c.name));
    if (c.data == nullptr) throw error(path, fmt::format("channel '{}' has no data (null pointer)", c.name));
  }
  write_atomically(path, [&](const fs::path& tmp) {
    try {
      Imf::Header header(width, height);
      header.compression() = Imf::ZIP_COMPRESSION;
      Imf::FrameBuffer fb;
      for (const ExrChannel& c : channels) {
        header.channels().insert(c.name.c_str(), Imf::Channel(Imf::FLOAT));
        fb.insert(c.name.c_str(), Imf::Slice(Imf::FLOAT, const_cast<char*>(reinterpret_cast<const char*>(c.data)),
                                             sizeof(float), sizeof(float) * static_cast<size_t>(width)));
      }
      Imf::OutputFile file(tmp.c_str(), header);
      file.setFrameBuffer(fb);
      file.writePixels(height);
      // the destructor writes the line-offset table, so the file is complete only when this scope ends
    } catch (const Iex::BaseExc& e) {
      throw error(path, fmt::format("OpenEXR write failed: {}", e.what()));
    }
  });
}

ExrImage read_exr(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw error(path, "cannot open for reading: no such file");
  ExrImage img;
  img.source = path.string();
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const int64_t w = static_cast<int64_t>(dw.max.x) - dw.min.x + 1;
    const int64_t h = static_cast<int64_t>(dw.max.y) - dw.min.y + 1;
    if (w < 1 || h < 1 || w > kMaxImageSide || h > kMaxImageSide) {
      throw error(path, fmt::format("data window is {}x{}, expected sides in 1..{}", w, h, kMaxImageSide));
    }
    img.width = static_cast<int>(w);
    img.height = static_cast<int>(h);
    Imf::FrameBuffer fb;
    const Imf::ChannelList& list = file.header().channels();
    for (auto it = list.begin(); it != list.end(); ++it) {
      if (it.channel().xSampling != 1 || it.channel().ySampling != 1) {
        throw error(path, fmt::format("channel '{}' is subsampled ({}x{}); only full-resolution channels are "
                                      "supported",
                                      it.name(), it.channel().xSampling, it.channel().ySampling));
      }
      std::vector<float>& plane = img.channels[it.name()];
      plane.assign(static_cast<size_t>(w * h), 0.0f);
      fb.insert(it.name(), Imf::Slice::Make(Imf::FLOAT, plane.data(), dw));
    }
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
  } catch (const Iex::BaseExc& e) {
    throw error(path, fmt::format("cannot read as OpenEXR: {}", e.what()));
  }
  return img;
}

std::vector<float> read_exr_rgb_weights(const fs::path& path, int width, int height) {
  const ExrImage img = read_exr(path);
  if (img.width != width || img.height != height) {
    throw error(path, fmt::format("weights image is {}x{}, expected the render size {}x{} (width x height)", img.width,
                                  img.height, width, height));
  }
  const char* names[3] = {"R", "G", "B"};
  std::vector<float> out(static_cast<size_t>(width) * height * 3);
  for (int c = 0; c < 3; ++c) {
    if (!img.has(names[c])) {
      throw error(path, fmt::format("weights image has no channel '{}' (channels present: {}), expected R, G, B",
                                    names[c], channel_list(img)));
    }
    const std::vector<float>& plane = img.channel(names[c]);
    for (size_t i = 0; i < plane.size(); ++i) {
      if (!std::isfinite(plane[i])) {
        throw error(path, fmt::format("channel '{}' at pixel (x={}, y={}) is {}, expected a finite weight", names[c],
                                      i % width, i / width, plane[i]));
      }
      out[i * 3 + c] = plane[i];
    }
  }
  return out;
}

}  // namespace handsplat::io
