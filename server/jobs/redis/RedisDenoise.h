#pragma once
// The farm's denoising (render.denoise on a Redis queue; docs/scale-out.md). The merge that finishes a
// job denoises its final image on that worker, before the job is marked done, from the exact merged
// film: whole-frame jobs from the merged film itself, tiled jobs from their tiles' films in the spool,
// each tile denoised in a window of its neighbours grown by Denoiser::reach() (the frame never exists
// as one film on a worker). Whole-frame jobs also get a denoised preview after every merge.
#include <cstdint>
#include <functional>
#include <string>

#include "renderer/image/Film.h"
#include "server/jobs/redis/RedisPassScheduler.h"

namespace lucent::server {

// NFOR (final) or the preview filter of a whole-frame job's merged film.
FarmDenoised denoiseFrame(const Film& film, bool final);
// The final image of a tiled job whose every tile reached `spp`; filmPath(tile, spp) names a tile's film.
FarmDenoised denoiseTiledFrame(const TileGrid& grid, std::uint64_t spp,
                               const std::function<std::string(int tile, std::uint64_t spp)>& filmPath);

// A denoised frame as Redis keeps it durably (job:<id>:dimgz): the size, then the pixels losslessly
// compressed (RedisPassScheduler::encodeTilePixels).
std::string encodeDenoisedFrame(const Image& image);
Image decodeDenoisedFrame(const std::string& bytes);

}  // namespace lucent::server
