// render.denoise through the facade (issue 29): the plan, the film's feature layers, the per-pass and
// final denoised images and their estimates, the EXR layers, and what raster does with it.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>

#include "renderer/denoise/FeatureLayers.h"
#include "renderer/image/ImageIO.h"
#include "renderer/image/Metrics.h"
#include "renderer/render/ReportJson.h"
#include "renderer/render/Render.h"
#include "tests/trace/SceneBuilders.h"

using namespace lucent;
namespace fs = std::filesystem;

namespace {
std::shared_ptr<const SceneDesc> cornell(int spp, bool denoise, RenderMode mode = RenderMode::Path, int res = 32) {
  SceneDesc s = test::cornellBox(res, res, spp);
  s.render.threads = 2;
  s.render.seed = 3;
  s.render.denoise = denoise;
  s.render.mode = mode;
  return std::make_shared<const SceneDesc>(std::move(s));
}
}  // namespace

TEST_CASE("a job that does not denoise keeps 48-byte pixels and reports nothing of it", "[denoise][render]") {
  RenderSession session(cornell(4, false));
  StopToken stop;
  const RenderReport r = render(session, {}, stop);
  CHECK(session.film().bytesPerPixel() == 48);
  CHECK_FALSE(session.film().keepsFeatures());
  CHECK_FALSE(session.denoises());
  CHECK(session.denoisedSpp() == 0);
  CHECK(r.counters[Counters::feature_rays] == 0);
  const nlohmann::json j = reportToJson(r);
  CHECK_FALSE(j.contains("denoise"));
  CHECK_FALSE(j["plan"].contains("denoise"));
  for (const auto& p : j["passes"]) CHECK_FALSE(p.contains("denoised_error"));
}

TEST_CASE("render.denoise: features at the first hit, a denoised final image and the estimates", "[denoise][render]") {
  RenderSession session(cornell(16, true, RenderMode::Path, 48));
  REQUIRE(session.plan().denoise.enabled);
  StopToken stop;
  int previews = 0;
  const RenderReport r = render(
      session,
      [&](const Film&, const RenderReport& rep) {
        if (rep.passes.back().denoised_error >= 0 && !rep.passes.back().denoised_final) ++previews;
      },
      stop);
  const Film& film = session.film();
  CHECK(film.bytesPerPixel() == 156);
  REQUIRE(film.keepsFeatures());
  // The red wall's pixels see its albedo (0.63, 0.065, 0.05), its normal +x and a depth of a few units.
  const Film::FeaturePixel f = film.featurePixel(2, 24);
  const double n = double(film.pixel(2, 24).n);
  CHECK(f.sum[0] / n == Approx(0.63).margin(0.02));
  CHECK(f.sum[1] / n == Approx(0.065).margin(0.02));
  CHECK(f.sum[3] / n == Approx(1.0).margin(0.05));
  CHECK(f.sum[6] / n > 2.0);
  CHECK(f.sum[6] / n < 6.0);
  // The last pass carries the final (NFOR) image's estimate; the job keeps the image.
  REQUIRE(!r.passes.empty());
  CHECK(r.passes.back().denoised_final);
  CHECK(r.passes.back().denoised_error > 0);
  CHECK(r.denoised_error == r.passes.back().denoised_error);
  CHECK(r.denoise_seconds > 0);
  CHECK(session.denoisedSpp() == 16);
  const Image& den = session.denoisedImage();
  REQUIRE(den.width == 48);
  const Image raw = film.resolve();
  // Smoother than the raw image, and the same brightness.
  CHECK(r.denoised_error < r.passes.back().error);
  CHECK(meanValue(den) == Approx(meanValue(raw)).epsilon(0.03));
  CHECK(countNonFinite(den) == 0);
  const nlohmann::json j = reportToJson(r);
  CHECK(j["plan"]["denoise"]["enabled"] == true);
  CHECK(j["denoise"]["error"].get<double>() == Approx(r.denoised_error));
  CHECK(j["passes"].back()["denoiser"] == "final");
  (void)previews;  // the preview budget may or may not allow one on a job this short
}

TEST_CASE("the EXR of a denoising job carries albedo, normal, depth and variance layers", "[denoise][render]") {
  RenderSession session(cornell(4, true));
  StopToken stop;
  render(session, {}, stop);
  const Film& film = session.film();
  const fs::path path = fs::temp_directory_path() / "lucent_denoise_layers.exr";
  writeImageAtomic(path, film.width(), film.height(), [&](int y0, int y1, float* rgb) { film.resolveRows(y0, y1, rgb); },
                   ImageFormat::Exr, featureChannels(film, true));
  const std::vector<std::string> names = imageChannelNames(path);
  for (const char* want : {"R", "G", "B", "albedo.R", "albedo.G", "albedo.B", "normal.X", "normal.Y", "normal.Z",
                           "depth.Z", "variance.R", "variance.G", "variance.B", "noisy.R", "noisy.G", "noisy.B"})
    CHECK(std::find(names.begin(), names.end(), want) != names.end());
  // The colour is still what readImage sees first, and the layers hold the film's values.
  const Image back = readImage(path);
  CHECK(maxAbsDiff(back, film.resolve()) == 0.0);
  const std::vector<float> alb = readImageChannels(path, {"albedo.R", "depth.Z"});
  const Film::FeaturePixel f = film.featurePixel(5, 7);
  const float n = float(film.pixel(5, 7).n);
  const std::size_t i = 7 * std::size_t(film.width()) + 5;
  CHECK(alb[2 * i] == Approx(f.sum[0] / n));
  CHECK(alb[2 * i + 1] == Approx(f.sum[6] / n));
  fs::remove(path);
}

TEST_CASE("raster accepts render.denoise and says in the plan why it does not", "[denoise][render]") {
  RenderSession session(cornell(2, true, RenderMode::Raster));
  CHECK(session.plan().denoise.requested);
  CHECK_FALSE(session.plan().denoise.enabled);
  CHECK_FALSE(session.plan().denoise.reason.empty());
  StopToken stop;
  const RenderReport r = render(session, {}, stop);
  CHECK(r.denoised_error < 0);
  CHECK_FALSE(session.film().keepsFeatures());
  CHECK(reportToJson(r)["plan"]["denoise"]["enabled"] == false);
}

TEST_CASE("whitted denoises too, and the denoised image does not depend on the thread count", "[denoise][render]") {
  auto s1 = std::make_shared<SceneDesc>(*cornell(8, true, RenderMode::Whitted));
  auto s2 = std::make_shared<SceneDesc>(*s1);
  s1->render.threads = 1;
  RenderSession a(s1), b(s2);
  StopToken stop;
  render(a, {}, stop);
  render(b, {}, stop);
  REQUIRE(a.denoisedSpp() == 8);
  CHECK(a.denoisedImage().rgb == b.denoisedImage().rgb);
  CHECK(a.film().serialize() == b.film().serialize());
}
