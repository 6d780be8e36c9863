#pragma once
// The tile scheduler: splits the film into fixed tiles and runs them on a TBB arena of `threads`
// workers. The tile grid does not depend on the thread count, and each pixel is owned by one tile, so a
// kernel that is a pure function of (pixel, sample index) gives bitwise-identical results on any number
// of threads. Cancellation is checked between tiles; counters are per tile and merged once per tile.
#include <functional>

#include "renderer/core/Counters.h"
#include "renderer/core/StopToken.h"

namespace lucent {

struct Tile {
  int x0, y0, x1, y1;  // pixel range [x0, x1) x [y0, y1)
};

inline constexpr int kTileSize = 16;

// 0 = all hardware threads.
int resolveThreadCount(int threads);

// Runs fn on every tile of a width x height image. Returns false if `stop` was requested before every
// tile ran (tiles that started still finish). `counters` receives the merged per-tile counters.
bool parallelTiles(int width, int height, int threads, const StopToken& stop, Counters& counters,
                   const std::function<void(const Tile&, Counters&)>& fn, int tileSize = kTileSize);

// Plain parallel loop over [0, n) with the same arena rules (used for preparation work).
void parallelFor(int n, int threads, const std::function<void(int)>& fn);

}  // namespace lucent
