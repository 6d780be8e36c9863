// Scale invariance: the same scene in kilometres, metres or tenths of a millimetre (camera, shapes,
// lights and point intensities scaled with it) gives the same image in every mode.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include "ImportTestUtil.h"

using namespace lucent;
using nlohmann::json;

namespace {

json v3(double x, double y, double z, double s) { return json::array({x * s, y * s, z * s}); }

// A floor, a diffuse sphere, a mirror sphere, a box-like emitter (path) and point, directional and spot
// lights (every mode), all at scale s. Point and spot intensities scale with s^2 (irradiance I / r^2 stays the same);
// radiance and irradiance are scale-free.
std::string scaledScene(double s, const std::string& mode) {
  json doc;
  doc["film"] = {{"width", 48}, {"height", 32}};
  doc["camera"] = {{"position", v3(0, 1.2, 4, s)}, {"look_at", v3(0, 0.4, 0, s)}, {"fov_y", 45}};
  doc["render"] = {{"mode", mode}, {"spp", mode == "raster" ? 4 : 16}, {"max_depth", 4}, {"seed", 5}};
  doc["materials"] = {{"white", {{"type", "diffuse"}, {"albedo", {0.7, 0.7, 0.7}}}},
                      {"red", {{"type", "phong"}, {"kd", {0.6, 0.1, 0.1}}, {"ks", {0.2, 0.2, 0.2}}, {"shininess", 40}}},
                      {"mirror", {{"type", "mirror"}, {"albedo", {0.9, 0.9, 0.9}}}},
                      {"lamp", {{"type", "diffuse"}, {"albedo", {0, 0, 0}}, {"emission", {4, 4, 4}}}}};
  json floor = {{"type", "mesh"}, {"material", "white"}};
  floor["positions"] = json::array();
  for (auto [x, z] : {std::pair{-3, -3}, {3, -3}, {3, 3}, {-3, 3}})
    for (const json& c : v3(x, 0, z, s)) floor["positions"].push_back(c);
  floor["indices"] = {0, 2, 1, 0, 3, 2};
  json lamp = {{"type", "mesh"}, {"material", "lamp"}, {"indices", {0, 1, 2, 0, 2, 3}}};
  lamp["positions"] = json::array();
  for (auto [x, z] : {std::pair{-0.4, -1.4}, {0.4, -1.4}, {0.4, -0.6}, {-0.4, -0.6}})
    for (const json& c : v3(x, 2, z, s)) lamp["positions"].push_back(c);
  doc["shapes"] = {floor,
                   {{"type", "sphere"}, {"material", "red"}, {"center", v3(-0.6, 0.5, 0, s)}, {"radius", 0.5 * s}},
                   {{"type", "sphere"}, {"material", "mirror"}, {"center", v3(0.7, 0.4, 0.3, s)}, {"radius", 0.4 * s}}};
  if (mode == "path") doc["shapes"].push_back(lamp);
  doc["lights"] = {{{"type", "point"}, {"position", v3(1.5, 2.5, 1.5, s)}, {"intensity", v3(3, 3, 3, s * s)}},
                   {{"type", "directional"}, {"direction", {-0.3, -1, -0.4}}, {"irradiance", {0.6, 0.55, 0.5}}},
                   {{"type", "spot"}, {"position", v3(-1.8, 2.2, 1.2, s)}, {"direction", {0.5, -1, -0.45}},
                    {"intensity", v3(4, 3, 2, s * s)}, {"inner_angle", 12}, {"outer_angle", 25}}};
  return doc.dump();
}

// Relative L1 difference of two images, and the fraction of pixels that differ by more than 2 %.
void compare(const Image& a, const Image& b, double& relL1, double& badFraction) {
  double diff = 0, sum = 0;
  std::size_t bad = 0;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      const Color p = a.at(x, y), q = b.at(x, y);
      double d = 0, m = 0;
      for (int k = 0; k < 3; ++k) d += std::abs(double(p[k]) - q[k]), m += std::abs(double(q[k]));
      diff += d, sum += m;
      if (d > 0.02 * m + 1e-3) ++bad;
    }
  relL1 = diff / std::max(sum, 1e-30);
  badFraction = double(bad) / double(a.pixelCount());
}

}  // namespace

TEST_CASE("scale invariance: 1e-4, 1 and 1e4 give the same image in path, Whitted and raster", "[scale]") {
  for (const std::string mode : {"path", "whitted", "raster"}) {
    const Image ref = test::renderDoc(scaledScene(1.0, mode), {}, "scale_" + mode + "_1").image;
    double mean = 0;
    for (float v : ref.rgb) mean += v;
    mean /= double(ref.rgb.size());
    INFO(mode << ": mean " << mean);
    REQUIRE(mean > 0.05);  // the scene is lit: an all-black image would compare equal too
    for (double s : {1e-4, 1e4}) {
      const Image img = test::renderDoc(scaledScene(s, mode), {}, "scale_" + mode + "_" + std::to_string(s)).image;
      double relL1, bad;
      compare(img, ref, relL1, bad);
      INFO("scale " << s << ": relative L1 " << relL1 << ", pixels off by > 2 %: " << bad);
      // Same seeds, same sample positions: only float rounding of the scaled coordinates differs, which
      // moves a silhouette sample now and then (a pixel or two of edge noise), nothing else.
      CHECK(relL1 < 0.01);
      CHECK(bad < 0.02);
    }
  }
}
