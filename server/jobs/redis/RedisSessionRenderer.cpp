// The production RangeRenderer: one RenderSession per job and worker. Kept in its own translation unit
// so that code using only the scheduler (and its tests) does not pull in the whole renderer.
#include <memory>

#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "server/jobs/redis/RedisPassWorker.h"

namespace lucent::server {

namespace {

class SessionRangeRenderer : public RangeRenderer {
public:
  SessionRangeRenderer(std::shared_ptr<const SceneDesc> scene, std::uint64_t budget) : session_(std::move(scene), budget) {}

  bool render(std::uint64_t first, std::uint32_t count, const StopToken& stop, Film& out,
              Counters& counters) override {
    // The session's film is reused as the range's scratch film: cleared, filled with exactly this
    // range, copied out. The merge, not the session, accumulates ranges (in range order).
    session_.film().clear();
    const bool complete = session_.renderSamples(first, count, stop, counters);
    if (complete) out = session_.film();
    return complete;
  }

  bool renderTile(const Tile& rect, std::uint64_t first, std::uint32_t count, const StopToken& stop, Film& tile,
                  Counters& counters) override {
    return session_.renderRect(rect, first, count, stop, counters, tile);
  }

private:
  RenderSession session_;
};

}  // namespace

RangeRendererFactory sessionRendererFactory(ParseOptions parse, int threads) {
  return [parse = std::move(parse), threads](const std::string& scene) -> std::unique_ptr<RangeRenderer> {
    auto desc = std::make_shared<SceneDesc>(parseScene(scene, parse));
    if (threads > 0) desc->render.threads = threads;
    return std::make_unique<SessionRangeRenderer>(std::move(desc), parse.limits.max_job_memory);
  };
}

}  // namespace lucent::server
