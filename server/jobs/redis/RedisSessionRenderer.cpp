// The production RangeRenderer: one RenderSession per job and worker. Kept in its own translation unit
// so that code using only the scheduler (and its tests) does not pull in the whole renderer.
#include <algorithm>
#include <memory>
#include <stdexcept>

#include "renderer/core/Error.h"
#include "renderer/render/AdaptiveSampling.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "server/assets/BlobCache.h"
#include "server/jobs/SceneManifest.h"
#include "server/jobs/redis/RedisPassWorker.h"

namespace lucent::server {

namespace {

class SessionRangeRenderer : public RangeRenderer {
public:
  SessionRangeRenderer(std::shared_ptr<const SceneDesc> scene, std::shared_ptr<BlobCache::Lease> blobs,
                       std::uint64_t budget)
      : blobs_(std::move(blobs)), session_(std::move(scene), budget) {}

  bool render(std::uint64_t first, std::uint32_t count, const StopToken& stop, Film& out,
              Counters& counters) override {
    // The session's film is reused as the range's scratch film: cleared, filled with exactly this
    // range, copied out. The merge, not the session, accumulates ranges (in range order).
    session_.film().clear();
    bool complete = true;
    if (!preview || count <= kPreviewStep) {
      complete = session_.renderSamples(first, count, stop, counters);
    } else {
      // In pieces, each followed by the preview: samples are pure functions of their index, and an
      // adaptive session tests at the same sample counts however its range is cut (RenderSession::
      // renderSamples), so the film at the end is bitwise the one-piece film.
      for (std::uint32_t done = 0; done < count && complete;) {
        const std::uint32_t n = std::min(kPreviewStep, count - done);
        complete = session_.renderSamples(first + done, n, stop, counters);
        done += n;
        if (complete && done < count) preview(session_.film(), done);
      }
    }
    if (complete) out = session_.film();
    return complete;
  }

  bool renderTile(const Tile& rect, std::uint64_t first, std::uint32_t count, const StopToken& stop, Film& tile,
                  Counters& counters) override {
    return session_.renderRect(rect, first, count, stop, counters, tile);
  }

  Film makeFilm(int width, int height) override { return session_.makeFilm(width, height); }

private:
  static constexpr std::uint32_t kPreviewStep = AdaptiveSampling::kStep;  // samples between previews
  std::shared_ptr<BlobCache::Lease> blobs_;  // the job's blobs stay in the cache while it renders here
  RenderSession session_;
};

// The local copies of the job's blobs (fetched from the API when missing) and the parse options that
// resolve the manifest in them.
std::shared_ptr<BlobCache::Lease> leaseBlobs(const std::string& scene, BlobCache& blobs, ParseOptions& parse) {
  const std::vector<std::string> digests = sceneManifestDigests(scene);
  if (digests.empty()) return nullptr;
  std::shared_ptr<BlobCache::Lease> lease;
  try {
    lease = blobs.acquire(digests);
  } catch (const BlobNotFound& e) {
    // The API does not store a blob the job names (it keeps every blob a job references, so this is
    // no passing state): no worker can render the job.
    std::vector<std::string> names;
    for (const auto& [name, digest] : sceneManifest(scene))
      if (digest == e.digest()) names.push_back(name);
    throw SceneError("/assets", "the API has no blob " + e.digest() + " for the job's assets", std::move(names));
  }
  parse.blob_path = [lease](std::string_view digest) { return lease->path(digest); };
  return lease;
}

}  // namespace

RangeRendererFactory sessionRendererFactory(ParseOptions parse, int threads, std::shared_ptr<BlobCache> blobs) {
  return [parse = std::move(parse), threads, blobs](const std::string& scene) -> std::unique_ptr<RangeRenderer> {
    ParseOptions options = parse;
    std::shared_ptr<BlobCache::Lease> lease;
    if (blobs) {
      lease = leaseBlobs(scene, *blobs, options);
    } else if (!options.blob_path && scene.find("\"assets\"") != std::string::npos &&
               !sceneManifestDigests(scene).empty()) {
      // Not the scene's fault: another worker (one with --api-url) can render it.
      throw std::runtime_error("the job names blobs and this worker has no --api-url to fetch them from");
    }
    auto desc = std::make_shared<SceneDesc>(parseScene(scene, options));
    if (threads > 0) desc->render.threads = threads;
    return std::make_unique<SessionRangeRenderer>(std::move(desc), std::move(lease), parse.limits.max_job_memory);
  };
}

}  // namespace lucent::server
