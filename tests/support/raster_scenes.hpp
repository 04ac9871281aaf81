// The seeded scenes of include/handsplat/ref/raster/random_scene.hpp under the tests' namespace
// (they live in ref/ so that `handsplat selftest` generates the same scenes the tests do).
#pragma once

#include "handsplat/ref/raster/random_scene.hpp"

namespace handsplat::test {
using ref::random_scene;
using ref::scene_camera;
using ref::SceneSpec;
}  // namespace handsplat::test
