// The blob store's garbage collection (server/jobs/BlobCollector): what a kept job's manifest names
// stays whatever its age or state; an unreferenced blob goes once it is older than the grace.
#include <catch2/catch.hpp>

#include <chrono>
#include <filesystem>
#include <thread>

#include "server/jobs/BlobCollector.h"
#include "server/jobs/SceneManifest.h"
#include "tests/assets/BlobTestUtil.h"

using namespace lucent::server;
using namespace lucent::test;
namespace fs = std::filesystem;

namespace {

std::string store(BlobStore& s, const std::string& bytes) {
  auto up = s.begin(sha256Hex(bytes), bytes.size());
  up->write(bytes.data(), bytes.size());
  return up->commit().digest;
}

std::string sceneNaming(const std::vector<std::string>& digests) {
  std::string assets;
  for (std::size_t i = 0; i < digests.size(); ++i)
    assets += (i ? "," : "") + std::string("\"f") + std::to_string(i) + ".bin\": \"sha256:" + digests[i] + "\"";
  return "{\"film\": {\"width\": 8}, \"assets\": {" + assets + "}, \"shapes\": []}";
}

void age(BlobStore& s, const std::string& d) {
  fs::last_write_time(*s.path(d), fs::file_time_type::clock::now() - std::chrono::hours(2));
}

}  // namespace

TEST_CASE("scene manifest: the digests of a scene's assets, read without the rest", "[assets]") {
  const std::string a(64, 'a'), b(64, 'b');
  const std::string scene = R"({"shapes": [{"type": "gltf", "file": "m.glb"}], "assets": {"m.glb": "sha256:)" + a +
                            R"(", "t.png": "sha256:)" + b + R"(", "dup.glb": "sha256:)" + a +
                            R"(", "bad": "md5:00", "worse": 3}, "film": {}})";
  CHECK(sceneManifestDigests(scene) == std::vector<std::string>{a, b});
  CHECK(sceneManifest(scene).size() == 3);
  CHECK(sceneManifest(scene).at("t.png") == b);
  CHECK(sceneManifestDigests(R"({"film": {}})").empty());
  CHECK(sceneManifestDigests("not json").empty());
  CHECK(sceneManifestDigests(R"({"nested": {"assets": {"x": "sha256:)" + a + R"("}}})").empty());
}

// An embedded queue, a blob store and the job service over them, in a temporary folder.
struct World {
  TempFolder dir{"gc"};
  std::unique_ptr<JobQueue> queue = [this] {
    EmbeddedQueueOptions qo;
    qo.database = (dir.path() / "jobs.sqlite").string();
    return makeEmbeddedQueue(qo);
  }();
  BlobStore blobs{{dir.path() / "blobs", 0, 1 << 20, {}}};
  JobService service{*queue, dir.path(), ServiceLimits{}, &blobs};
  Logger log{LogLevel::Off};
};

TEST_CASE("blob gc: a kept job's blobs stay, unreferenced old ones go, young ones stay", "[assets]") {
  World w;
  auto& [dir, queue, blobs, service, log] = w;
  BlobCollectorOptions o;
  o.grace = std::chrono::hours(1);
  BlobCollector gc(service, blobs, log, o);

  const std::string queued = store(blobs, "needed by a queued job");
  const std::string running = store(blobs, "needed by a running job");
  const std::string ended = store(blobs, "named by a finished job");
  const std::string orphan = store(blobs, "uploaded, never named");
  const std::string fresh = store(blobs, "uploaded a moment ago");
  queue->submit(sceneNaming({running}), 1, "path", "{}");
  queue->submit(sceneNaming({ended}), 1, "path", "{}");
  queue->submit(sceneNaming({queued}), 0, "path", "{}");
  const auto r1 = queue->claim("w", std::chrono::milliseconds(100));
  const auto r2 = queue->claim("w", std::chrono::milliseconds(100));
  REQUIRE(r1);
  REQUIRE(r2);
  const std::string endedId = sceneManifestDigests(r1->scene)[0] == ended ? r1->id : r2->id;
  queue->finish(endedId, JobState::Done, "", "{}", "[]");
  for (const std::string& d : {queued, running, ended, orphan}) age(blobs, d);

  const BlobStore::Collected c = gc.sweep();
  CHECK(c.blobs == 1);
  CHECK(!blobs.contains(orphan));
  for (const std::string& d : {queued, running, ended, fresh}) CHECK(blobs.contains(d));

  // A job submitted after the first sweep is read by the next one (incrementally).
  queue->submit(sceneNaming({fresh}), 0, "path", "{}");
  age(blobs, fresh);
  CHECK(gc.sweep().blobs == 0);
  CHECK(blobs.contains(fresh));

  // The interval: a quarter of the grace, within [1 s, 1 h].
  CHECK(gc.interval() == std::chrono::minutes(15));
  o.grace = std::chrono::seconds(2);
  CHECK(BlobCollector(service, blobs, log, o).interval() == std::chrono::seconds(1));
}

TEST_CASE("blob gc: the sweep thread removes an old unreferenced blob on its own", "[assets]") {
  World w;
  auto& [dir, queue, blobs, service, log] = w;
  BlobCollectorOptions o;
  o.grace = std::chrono::seconds(1);
  o.interval = std::chrono::milliseconds(50);
  BlobCollector gc(service, blobs, log, o);
  const std::string orphan = store(blobs, "orphan");
  const std::string kept = store(blobs, "kept");
  queue->submit(sceneNaming({kept}), 0, "path", "{}");
  age(blobs, orphan);
  age(blobs, kept);
  gc.start();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (blobs.contains(orphan) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  gc.stop();
  CHECK(!blobs.contains(orphan));
  CHECK(blobs.contains(kept));
}
