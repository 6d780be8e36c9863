// The facade: determinism across thread counts and splits, stop conditions, cancellation, --stats JSON.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <cstring>
#include <thread>

#include "renderer/image/ImageIO.h"
#include "renderer/render/ReportJson.h"
#include "renderer/render/Render.h"
#include "tests/trace/SceneBuilders.h"

using namespace lucent;

namespace {

std::shared_ptr<const SceneDesc> smallCornell(int spp, int threads, int res = 32) {
  SceneDesc s = test::cornellBox(res, res, spp);
  s.render.threads = threads;
  s.render.seed = 11;
  return std::make_shared<const SceneDesc>(std::move(s));
}

bool sameFilm(const Film& a, const Film& b) {
  if (a.width() != b.width() || a.height() != b.height()) return false;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) {
      const Film::Pixel &p = a.pixel(x, y), &q = b.pixel(x, y);
      if (p.n != q.n || std::memcmp(&p.sum, &q.sum, sizeof(p.sum)) != 0 ||
          std::memcmp(&p.sumSq, &q.sumSq, sizeof(p.sumSq)) != 0)
        return false;
    }
  return a.serialize() == b.serialize();  // the octave states and folded contrasts too
}

}  // namespace

TEST_CASE("same seed: bitwise-identical film and EXR with 1 and 2 threads", "[render][determinism]") {
  for (RenderMode mode : {RenderMode::Path, RenderMode::Whitted}) {
    auto s1 = std::make_shared<SceneDesc>(*smallCornell(8, 1));
    s1->render.mode = mode;
    auto s2 = std::make_shared<SceneDesc>(*s1);
    s2->render.threads = 2;
    RenderSession a(s1), b(s2);
    StopToken stop;
    const RenderReport ra = render(a, {}, stop), rb = render(b, {}, stop);
    CHECK(ra.spp == 8);
    CHECK(rb.spp == 8);
    CHECK(sameFilm(a.film(), b.film()));
    CHECK(encodeImage(a.film().resolve(), ImageFormat::Exr) == encodeImage(b.film().resolve(), ImageFormat::Exr));
    CHECK(ra.counters.v == rb.counters.v);
  }
}

TEST_CASE("sample ranges: split within a session is bitwise equal, across sessions merges exactly", "[render][determinism]") {
  auto scene = smallCornell(16, 2);
  RenderSession whole(scene), parts(scene), first(scene), second(scene);
  StopToken stop;
  Counters c;
  REQUIRE(whole.renderSamples(0, 16, stop, c));
  REQUIRE(parts.renderSamples(0, 5, stop, c));
  REQUIRE(parts.renderSamples(5, 11, stop, c));
  CHECK(sameFilm(whole.film(), parts.film()));

  REQUIRE(first.renderSamples(0, 8, stop, c));
  REQUIRE(second.renderSamples(8, 8, stop, c));
  first.film().merge(second.film());
  // Adding two partial sums rounds differently from one running sum: equal to double precision.
  double worst = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      REQUIRE(first.film().pixel(x, y).n == whole.film().pixel(x, y).n);
      const Color a = first.film().mean(x, y), b = whole.film().mean(x, y);
      for (int k = 0; k < 3; ++k) worst = std::max(worst, double(std::fabs(a[k] - b[k])) / (std::fabs(b[k]) + 1e-6));
    }
  CHECK(worst < 1e-6);
}

TEST_CASE("stop at spp: exactly the target, in passes of growing size", "[render][stop]") {
  RenderSession session(smallCornell(37, 2));
  StopToken stop;
  int calls = 0;
  const RenderReport r = render(session, [&](const Film&, const RenderReport&) { ++calls; }, stop);
  CHECK(r.spp == 37);
  CHECK(r.stop_reason == "spp");
  CHECK(calls == int(r.passes.size()));
  REQUIRE(r.passes.size() >= 3);
  CHECK(r.passes[0].spp == 1);
  CHECK(r.passes[1].spp == 2);
  CHECK(r.passes[2].spp == 4);
  CHECK(r.passes.back().spp == 37);
  CHECK(r.progress == 1.0);
  CHECK(r.counters[Counters::camera_rays] == 37u * 32u * 32u);
  for (std::size_t i = 1; i < r.passes.size(); ++i) CHECK(r.passes[i].seconds >= r.passes[i - 1].seconds);
  CHECK(session.film().pixel(5, 5).n == 37u);
}

TEST_CASE("stop at seconds: within one pass of the budget", "[render][stop]") {
  auto s = std::make_shared<SceneDesc>(*smallCornell(1 << 20, 2, 48));
  s->render.seconds = 0.4;
  RenderSession session(s);
  StopToken stop;
  const RenderReport r = render(session, {}, stop);
  CHECK(r.stop_reason == "seconds");
  REQUIRE(r.passes.size() >= 2);
  const double lastPass = r.passes.back().seconds - r.passes[r.passes.size() - 2].seconds;
  CHECK(r.seconds >= 0.4);
  CHECK(r.passes[r.passes.size() - 2].seconds < 0.4);  // the pass before had not reached it
  CHECK(r.seconds <= 0.4 + lastPass + 0.05);
}

TEST_CASE("stop at target_error: the first pass whose estimate reaches it, progress is log-error based",
          "[render][stop]") {
  auto s = std::make_shared<SceneDesc>(*smallCornell(1 << 20, 2));
  s->render.target_error = 0.08;
  RenderSession session(s);
  StopToken stop;
  std::vector<double> progress;
  const RenderReport r = render(session, [&](const Film&, const RenderReport& rep) { progress.push_back(rep.progress); }, stop);
  CHECK(r.stop_reason == "target_error");
  REQUIRE(r.passes.size() >= 2);
  CHECK(r.passes.back().error <= 0.08);
  CHECK(r.passes[r.passes.size() - 2].error > 0.08);
  for (std::size_t i = 1; i < progress.size(); ++i) CHECK(progress[i] >= progress[i - 1] - 1e-9);
  CHECK(progress.back() == 1.0);
}

TEST_CASE("cancel via StopToken: from the callback and from another thread mid-pass", "[render][cancel]") {
  {
    RenderSession session(smallCornell(1 << 20, 2));
    StopToken stop;
    const RenderReport r = render(session, [&](const Film&, const RenderReport& rep) {
      if (rep.passes.size() == 3) stop.requestStop();
    }, stop);
    CHECK(r.stop_reason == "cancelled");
    CHECK(r.passes.size() == 3);
    CHECK(r.spp == 4);
  }
  {
    RenderSession session(smallCornell(1 << 20, 2, 64));
    StopToken stop;
    std::thread canceller([stop] {
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      stop.requestStop();
    });
    const RenderReport r = render(session, {}, stop);
    canceller.join();
    CHECK(r.stop_reason == "cancelled");
    CHECK(r.seconds < 3.0);  // a cancel lands within a pass of at most ~1 s
  }
}

TEST_CASE("reportToJson has the CONTRACT section 4 --stats schema", "[render][json]") {
  RenderSession session(smallCornell(4, 2));
  StopToken stop;
  const RenderReport r = render(session, {}, stop);
  const nlohmann::json j = reportToJson(r);
  CHECK(j.at("mode") == "path");
  CHECK(j.at("spp") == 4);
  CHECK(j.at("seconds").is_number());
  CHECK(j.at("setup_seconds").is_number());
  REQUIRE(j.at("passes").is_array());
  REQUIRE(j.at("passes").size() == r.passes.size());
  for (const auto& p : j.at("passes")) {
    CHECK(p.at("spp").is_number_integer());
    CHECK(p.at("seconds").is_number());
    CHECK((p.at("error").is_number() || p.at("error").is_null()));
  }
  CHECK(j.at("passes")[0].at("error").is_null());  // one sample: no variance estimate yet
  CHECK(j.at("plan").at("effects").is_array());
  CHECK(j.at("plan").at("skipped").is_array());
  for (int i = 0; i < Counters::kCount; ++i) CHECK(j.at("counters").contains(std::string(Counters::name(i))));
  CHECK(j.at("counters").at("camera_rays") == 4 * 32 * 32);
  CHECK(j.at("counters").at("nan_samples") == 0);
}
