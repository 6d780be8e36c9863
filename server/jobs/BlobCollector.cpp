#include "server/jobs/BlobCollector.h"

#include <algorithm>

#include "server/jobs/SceneManifest.h"

namespace lucent::server {

namespace {

std::chrono::milliseconds sweepInterval(const BlobCollectorOptions& o) {
  if (o.interval.count() > 0) return o.interval;
  const auto quarter = std::chrono::duration_cast<std::chrono::milliseconds>(o.grace) / 4;
  return std::clamp<std::chrono::milliseconds>(quarter, std::chrono::seconds(1), std::chrono::hours(1));
}

}  // namespace

BlobCollector::BlobCollector(JobService& service, BlobStore& store, Logger& log, BlobCollectorOptions options)
    : service_(service), store_(store), log_(log), options_(options), interval_(sweepInterval(options)) {}

BlobCollector::~BlobCollector() { stop(); }

void BlobCollector::start() {
  if (thread_.joinable()) return;
  thread_ = std::thread([this] {
    std::unique_lock lock(stopMutex_);
    while (!stopCv_.wait_for(lock, interval_, [&] { return stopping_; })) {
      lock.unlock();
      try {
        const BlobStore::Collected c = sweep();
        if (c.blobs > 0)
          log_.log(LogLevel::Info, "blob_gc", {},
                   {{"removed", double(c.blobs)}, {"bytes", double(c.bytes)}, {"stored", double(store_.count())}});
      } catch (const std::exception& e) {
        log_.log(LogLevel::Warn, "blob_gc_skipped", {{"error", e.what()}});
      }
      lock.lock();
    }
  });
}

void BlobCollector::stop() {
  {
    std::lock_guard lock(stopMutex_);
    stopping_ = true;
  }
  stopCv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void BlobCollector::readReferences() {
  JobQueue& queue = service_.queue();
  std::string before, newest;
  for (;;) {
    const std::vector<JobRecord> page = queue.list(500, before);
    bool reached = false;
    for (const JobRecord& r : page) {
      if (r.id == newest_) {
        reached = true;
        break;
      }
      if (newest.empty()) newest = r.id;
      // Listings may leave the scene out; the record has it.
      std::string scene = r.scene;
      if (scene.empty()) {
        const auto full = queue.get(r.id);
        if (!full) continue;
        scene = full->scene;
      }
      for (std::string& d : sceneManifestDigests(scene)) referenced_.insert(std::move(d));
    }
    // Only an empty page ends the listing: a queue may leave a vanished record out of a page.
    if (reached || page.empty()) break;
    before = page.back().id;
  }
  if (!newest.empty()) newest_ = newest;
}

BlobStore::Collected BlobCollector::sweep() {
  std::lock_guard one(sweepMutex_);
  // The cutoff before the pause: a blob touched by a submission that ran meanwhile is younger.
  const auto cutoff = std::filesystem::file_time_type::clock::now() - options_.grace;
  readReferences();  // the long read, while submissions run
  const auto paused = service_.pauseSubmissions();
  readReferences();  // only what was submitted meanwhile
  return store_.collect([&](std::string_view d) { return referenced_.count(std::string(d)) > 0; }, cutoff);
}

}  // namespace lucent::server
