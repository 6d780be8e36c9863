// disk_full_everywhere (issue 27, docs/api.md "Storage failures"), below the HTTP layer: the storage
// health gate, the embedded queue on a real full disk (a small tmpfs; skipped with a message where
// mounting is not allowed), and the image writer on one. The server end to end is disk_full_test.py.
#include <catch2/catch.hpp>
#include <sqlite3.h>
#include <unistd.h>

#include <fstream>
#include <iterator>
#include <random>
#include <sstream>
#include <thread>

#include "renderer/core/Error.h"
#include "renderer/image/ImageIO.h"
#include "server/jobs/JobQueue.h"
#include "server/jobs/ResultStore.h"
#include "server/jobs/StorageHealth.h"
#include "tests/support/Tmpfs.h"

using namespace lucent;
using namespace lucent::server;
using namespace std::chrono_literals;

namespace {

template <class P>
bool eventually(P pred, std::chrono::milliseconds timeout) {
  for (auto end = std::chrono::steady_clock::now() + timeout; std::chrono::steady_clock::now() < end;) {
    if (pred()) return true;
    std::this_thread::sleep_for(10ms);
  }
  return pred();
}

// A column of one job read by a connection of its own: what is durable, not what the queue shows.
std::string durableState(const std::filesystem::path& db, const std::string& id) {
  sqlite3* c = nullptr;
  REQUIRE(sqlite3_open_v2(db.c_str(), &c, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK);
  sqlite3_stmt* s = nullptr;
  REQUIRE(sqlite3_prepare_v2(c, "SELECT state FROM jobs WHERE id = ?", -1, &s, nullptr) == SQLITE_OK);
  sqlite3_bind_text(s, 1, id.c_str(), -1, SQLITE_TRANSIENT);
  std::string state = sqlite3_step(s) == SQLITE_ROW ? reinterpret_cast<const char*>(sqlite3_column_text(s, 0)) : "";
  sqlite3_finalize(s);
  sqlite3_close(c);
  return state;
}

void execOn(const std::filesystem::path& db, const std::string& sql) {
  sqlite3* c = nullptr;
  REQUIRE(sqlite3_open_v2(db.c_str(), &c, SQLITE_OPEN_READWRITE, nullptr) == SQLITE_OK);
  sqlite3_busy_timeout(c, 5000);
  REQUIRE(sqlite3_exec(c, sql.c_str(), nullptr, nullptr, nullptr) == SQLITE_OK);
  sqlite3_close(c);
}

Image noise(int w, int h) {
  Image img = Image::make(w, h);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (float& v : img.rgb) v = u(rng);
  return img;
}

}  // namespace

TEST_CASE("storage health: one trial after the backoff or once free space grew - a success reopens the gate",
          "[server][storage]") {
  Logger log(LogLevel::Off);
  std::uint64_t free = 1000;
  StorageHealthOptions o;
  o.first_backoff = 200ms;
  o.max_backoff = 800ms;
  o.space_growth = 100;
  o.probe_interval = 0ms;  // no probe thread: only the writes below decide
  o.free_bytes = [&](const std::filesystem::path&) { return free; };
  StorageHealth h(log, o);
  bool trial = true;
  REQUIRE(h.admit(trial));
  CHECK_FALSE(trial);
  CHECK(h.healthJson() == R"({"status":"ok"})");

  // Checkpoints failing degrade nothing: jobs still start.
  h.failed(StorageArea::Checkpoints, "disk_full", "write checkpoint.bin: No space left on device");
  CHECK_FALSE(h.ok());
  CHECK(h.admit(trial));
  CHECK_FALSE(trial);

  h.failed(StorageArea::Images, "disk_full", "cannot write image.exr: No space left on device");
  CHECK_FALSE(h.admit(trial));  // within the backoff
  CHECK(eventually([&] { return h.admit(trial); }, 1s));
  CHECK(trial);
  bool second = false;
  CHECK_FALSE(h.admit(second));  // one trial at a time
  h.failed(StorageArea::Images, "disk_full", "again");
  const auto t0 = std::chrono::steady_clock::now();
  h.trialEnded(true);  // failed: the backoff doubles (400 ms)
  CHECK(eventually([&] { return h.admit(trial); }, 2s));
  CHECK(std::chrono::steady_clock::now() - t0 >= 350ms);
  h.trialEnded(true);  // 800 ms now; but free space grows: at once
  CHECK_FALSE(h.admit(trial));
  free += 100;
  CHECK(h.admit(trial));
  CHECK(trial);
  const std::string body = h.healthJson();
  CHECK(body.find("\"status\":\"storage_failing\"") != std::string::npos);
  CHECK(body.find("\"area\":\"images\"") != std::string::npos);
  CHECK(body.find("\"code\":\"disk_full\"") != std::string::npos);

  h.succeeded(StorageArea::Images);  // the trial's images were stored
  h.trialEnded(true);
  CHECK(h.admit(second));
  CHECK_FALSE(second);
  CHECK_FALSE(h.ok());  // checkpoints still failing until one lands
  h.succeeded(StorageArea::Checkpoints);
  CHECK(h.ok());
  std::ostringstream m;
  h.renderMetrics(m);
  CHECK(m.str().find("lucent_storage_ok 1") != std::string::npos);
  CHECK(m.str().find("lucent_storage_write_failures_total{area=\"images\",code=\"disk_full\"} 2") != std::string::npos);
}

TEST_CASE("disk_full_everywhere: the queue on a full disk refuses submissions, keeps a finish in memory until "
          "it lands, gives back a stranded running record without a restart",
          "[server][storage]") {
  test::Tmpfs fs(1u << 20);
  if (!fs.mounted()) {
    WARN(fs.why());
    return;
  }
  Logger log(LogLevel::Off);
  StorageHealthOptions so;
  so.root = fs.path();
  StorageHealth health(log, so);
  EmbeddedQueueOptions qo;
  qo.database = (fs.path() / "jobs.sqlite").string();
  qo.storage = &health;
  qo.maintenance_interval = 50ms;
  auto q = makeEmbeddedQueue(qo);
  const JobRecord a = q->submit("{}", 0, "path", "{}");
  const JobRecord b = q->submit("{}", 0, "path", "{}");
  const auto claimed = q->claim("w", 100ms);
  REQUIRE(claimed);
  REQUIRE(claimed->id == a.id);

  fs.fill();
  // A scene of 256 KiB needs new pages: the commit fails, nothing is accepted, and it says why.
  const std::string big(256 << 10, ' ');
  try {
    q->submit("{" + big + "}", 0, "path", "{}");
    FAIL("a submission on a full disk was accepted");
  } catch (const StorageFailure& e) {
    CHECK(e.code() == "disk_full");
    CHECK(e.area() == StorageArea::Database);
  }
  CHECK(health.failing(StorageArea::Database));
  CHECK(q->list(10).size() == 2);

  // The worker finishes while the disk is full: the job reads done at once, the table catches up later.
  q->finish(a.id, JobState::Done, "", R"({"progress":{"spp":4}})", "[]");
  CHECK(q->get(a.id)->state == JobState::Done);
  CHECK(q->countByState()[JobState::Done] == 1);
  CHECK(q->countByState()[JobState::Running] == 0);
  std::this_thread::sleep_for(200ms);
  CHECK(durableState(qo.database, a.id) == "running");  // still refused

  fs.release();
  CHECK(eventually([&] { return durableState(qo.database, a.id) == "done"; }, 5s));
  CHECK(eventually([&] { return !health.failing(StorageArea::Database); }, 5s));

  // A running record no worker holds (whatever left it) goes back to the queue, with no restart.
  execOn(qo.database, "UPDATE jobs SET state = 'running', attempts = 1 WHERE id = '" + b.id + "'");
  CHECK(eventually([&] { return q->get(b.id)->state == JobState::Queued; }, 5s));
  const auto again = q->claim("w", 1000ms);
  REQUIRE(again);
  CHECK(again->id == b.id);

  // A give-back after a storage failure: queued with its code, the claim not counted as an attempt.
  q->retryLater(b.id, "disk_full", "the images could not be stored");
  const auto held = q->get(b.id);
  CHECK(held->state == JobState::Queued);
  CHECK(held->error_code == "disk_full");
  CHECK(held->retries == 1);
  CHECK(held->attempts == again->attempts - 1);
}

TEST_CASE("disk_full_everywhere: an image the disk refuses throws IoError and leaves no file - a job's images "
          "are stored both or neither",
          "[server][storage]") {
  test::Tmpfs fs(256u << 10);
  if (!fs.mounted()) {
    WARN(fs.why());
    return;
  }
  // 256x256 noise: the EXR (~800 KB) cannot fit; the PNG (~200 KB) alone could.
  const Image img = noise(256, 256);
  try {
    writeImageAtomic(fs.path() / "a.exr", img);
    FAIL("an EXR larger than the disk was written");
  } catch (const IoError& e) {
    CHECK(e.noSpace());
    CHECK(std::string(e.what()).find("No space left on device") != std::string::npos);
  }
  std::size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(fs.path())) files += entry.is_regular_file();
  CHECK(files == 0);  // no temporary file, no short file

  ResultStore store(fs.path());
  Film film(256, 256);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x) film.addSample(x, y, Color(u(rng), u(rng), u(rng)), 0);
  CHECK_THROWS_AS(store.writeImages("00000000000000aa", film), IoError);
  CHECK_FALSE(store.hasImage("00000000000000aa", false));
  CHECK_FALSE(store.hasImage("00000000000000aa", true));
  REQUIRE(fs.grow(4u << 20));
  store.writeImages("00000000000000aa", film);
  CHECK(store.hasImage("00000000000000aa", false));
  CHECK(store.hasImage("00000000000000aa", true));
  const Image back = readImage(store.imagePath("00000000000000aa", true));
  CHECK(back.width == 256);
  CHECK(back.rgb == film.resolve().rgb);
}

TEST_CASE("a denoising job stored before any denoise (cancelled at once): a colour-only image and the raw "
          "variant with the feature layers",
          "[server][storage][denoise]") {
  const auto dir = std::filesystem::temp_directory_path() / ("lucent-store-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  ResultStore store(dir);
  Film film(8, 4, Film::Variance::Keep);
  film.keepFeatures();
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 8; ++x) film.addSample(x, y, Color(0.5f), 0, FeatureSample{Color(0.25f), Vec3(0, 0, 1), 2.f});
  store.writeImages("00000000000000bb", film);  // no denoised image
  const auto bytes = [](const std::filesystem::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
  };
  // Blender reads an EXR with extra layers as a MULTILAYER image without pixels: the image is colour only.
  const std::string image = bytes(store.imagePath("00000000000000bb", true));
  const std::string raw = bytes(store.imagePath("00000000000000bb", true, true));
  REQUIRE_FALSE(image.empty());
  CHECK(image.find("albedo.R") == std::string::npos);
  CHECK(raw.find("albedo.R") != std::string::npos);
  CHECK(store.hasImage("00000000000000bb", false, true));
  CHECK(readImage(store.imagePath("00000000000000bb", true)).rgb == film.resolve().rgb);
  std::filesystem::remove_all(dir);
}
