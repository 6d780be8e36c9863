#include "renderer/core/Parallel.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <mutex>
#include <thread>

namespace lucent {

int resolveThreadCount(int threads) {
  if (threads > 0) return threads;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

bool parallelTiles(int width, int height, int threads, const StopToken& stop, Counters& counters,
                   const std::function<void(const Tile&, Counters&)>& fn, int tileSize) {
  if (width <= 0 || height <= 0) return true;
  const int tx = (width + tileSize - 1) / tileSize;
  const int ty = (height + tileSize - 1) / tileSize;
  const int n = tx * ty;
  std::atomic<bool> stopped{false};
  std::atomic<int> done{0};
  std::mutex mergeMutex;
  auto runTile = [&](int i) {
    if (stopped.load(std::memory_order_relaxed) || stop.stopRequested()) {
      stopped.store(true, std::memory_order_relaxed);
      return;
    }
    const int bx = i % tx, by = i / tx;
    const Tile tile{bx * tileSize, by * tileSize, std::min(width, (bx + 1) * tileSize),
                    std::min(height, (by + 1) * tileSize)};
    Counters local;
    fn(tile, local);
    std::lock_guard<std::mutex> lock(mergeMutex);
    counters += local;
    done.fetch_add(1, std::memory_order_relaxed);
  };
  const int nthreads = resolveThreadCount(threads);
  if (nthreads == 1) {
    // No arena: keeps single-threaded runs free of scheduler overhead and easy to profile.
    for (int i = 0; i < n; ++i) runTile(i);
  } else {
    tbb::task_arena arena(nthreads);
    arena.execute([&] {
      // simple_partitioner with grain 1: one task per tile, so the cancel check runs between tiles.
      tbb::parallel_for(
          tbb::blocked_range<int>(0, n, 1),
          [&](const tbb::blocked_range<int>& r) {
            for (int i = r.begin(); i != r.end(); ++i) runTile(i);
          },
          tbb::simple_partitioner());
    });
  }
  return done.load() == n;
}

void parallelFor(int n, int threads, const std::function<void(int)>& fn) {
  const int nthreads = resolveThreadCount(threads);
  if (nthreads == 1 || n <= 1) {
    for (int i = 0; i < n; ++i) fn(i);
    return;
  }
  tbb::task_arena arena(nthreads);
  arena.execute([&] {
    tbb::parallel_for(0, n, [&](int i) { fn(i); });
  });
}

}  // namespace lucent
