#pragma once
// The blob store's garbage collection (issue 26): a periodic sweep removes the blobs that no kept job
// references and whose last upload or use is older than the grace period. Every job the queue keeps
// (queued, running or ended) holds the blobs its scene's "assets" manifest names; a blob just uploaded
// for a job not yet submitted is protected by its age alone.
//
// No sweep can remove a blob a submission is about to reference: the removal runs with submissions
// paused (JobService::pauseSubmissions), after the references were read again under the pause, so a
// job is either in the references or not yet past its parse.
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_set>

#include "server/api/Api.h"
#include "server/assets/BlobStore.h"
#include "server/jobs/JobService.h"

namespace lucent::server {

struct BlobCollectorOptions {
  std::chrono::seconds grace{24 * 3600};
  // Between sweeps; 0 = a quarter of the grace, between 1 s and 1 h.
  std::chrono::milliseconds interval{0};
};

class BlobCollector {
public:
  BlobCollector(JobService& service, BlobStore& store, Logger& log, BlobCollectorOptions options);
  ~BlobCollector();  // stops the thread
  BlobCollector(const BlobCollector&) = delete;
  BlobCollector& operator=(const BlobCollector&) = delete;

  void start();  // sweeps every interval on its own thread until destroyed
  void stop();
  // One sweep on the calling thread. Removes nothing when the jobs cannot be read (queue unavailable):
  // then the exception propagates.
  BlobStore::Collected sweep();
  std::chrono::milliseconds interval() const { return interval_; }

private:
  // Adds the manifests of the jobs submitted since the last call (all of them the first time).
  void readReferences();

  JobService& service_;
  BlobStore& store_;
  Logger& log_;
  BlobCollectorOptions options_;
  std::chrono::milliseconds interval_;
  std::mutex sweepMutex_;  // one sweep at a time (the thread's and a caller's)
  // Digests named by any job seen so far; jobs are never rewritten, so a job once read stays read. The
  // newest job read: a listing (newest first) stops there.
  std::unordered_set<std::string> referenced_;
  std::string newest_;
  std::mutex stopMutex_;
  std::condition_variable stopCv_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace lucent::server
