#include "server/jobs/redis/RedisDenoise.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>

#include "renderer/core/Error.h"
#include "renderer/denoise/Denoiser.h"

namespace lucent::server {

FarmDenoised denoiseFrame(const Film& film, bool final) {
  FarmDenoised out;
  Denoiser dn;
  out.error = final ? dn.denoise(film, out.image) : dn.preview(film, out.image);
  return out;
}

namespace {
Film readFilm(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw Error("spool: no film " + path + " to denoise");
  const std::streamoff size = in.tellg();
  in.seekg(0);
  std::string bytes(std::size_t(std::max<std::streamoff>(0, size)), '\0');
  if (size < 0 || !in.read(bytes.data(), size)) throw Error("spool: cannot read " + path);
  return Film::deserialize(bytes);
}
}  // namespace

FarmDenoised denoiseTiledFrame(const TileGrid& grid, std::uint64_t spp,
                               const std::function<std::string(int tile, std::uint64_t spp)>& filmPath) {
  FarmDenoised out;
  out.image = Image::make(grid.width, grid.height);
  const int halo = Denoiser::reach();
  const int cols = grid.columns();
  Denoiser dn;
  // The tile films of three tile rows at most (a window reaches into its neighbours only: the halo is
  // smaller than a tile, or the window takes in further rows, which are then loaded too).
  std::map<int, Film> loaded;
  Film window;
  Image denoised;
  double sum = 0.0;
  std::size_t pixels = 0;
  for (int t = 0; t < grid.count(); ++t) {
    const Tile r = grid.rect(t);
    const Tile w{std::max(0, r.x0 - halo), std::max(0, r.y0 - halo), std::min(grid.width, r.x1 + halo),
                 std::min(grid.height, r.y1 + halo)};
    const int firstRow = w.y0 / grid.tile, lastRow = (w.y1 - 1) / grid.tile;
    for (auto it = loaded.begin(); it != loaded.end();)
      it = it->first / cols < firstRow ? loaded.erase(it) : std::next(it);
    const Film* centre = nullptr;
    for (int row = firstRow; row <= lastRow; ++row)
      for (int col = w.x0 / grid.tile; col <= (w.x1 - 1) / grid.tile; ++col) {
        const int u = row * cols + col;
        auto it = loaded.find(u);
        if (it == loaded.end()) it = loaded.emplace(u, readFilm(filmPath(u, spp))).first;
        if (u == t) centre = &it->second;
      }
    if (!centre) throw Error("denoise: tile " + std::to_string(t) + " has no film");
    if (window.width() != w.x1 - w.x0 || window.height() != w.y1 - w.y0) {
      window = Film(w.x1 - w.x0, w.y1 - w.y0);
      if (centre->keepsVariance()) window.keepSampleVariance();
      if (centre->keepsFeatures()) window.keepFeatures();
    }
    for (int row = firstRow; row <= lastRow; ++row)
      for (int col = w.x0 / grid.tile; col <= (w.x1 - 1) / grid.tile; ++col) {
        const int u = row * cols + col;
        const Tile ur = grid.rect(u);
        const int x0 = std::max(ur.x0, w.x0), x1 = std::min(ur.x1, w.x1), y0 = std::max(ur.y0, w.y0),
                  y1 = std::min(ur.y1, w.y1);
        window.paste(loaded.at(u), x0 - ur.x0, y0 - ur.y0, x1 - x0, y1 - y0, x0 - w.x0, y0 - w.y0);
      }
    // The error model of the tile itself (its folded octaves describe its pixels' convergence).
    window.adoptFolds(*centre);
    const Tile inner{r.x0 - w.x0, r.y0 - w.y0, r.x1 - w.x0, r.y1 - w.y0};
    const double e = dn.denoise(window, denoised, &inner);
    for (int y = r.y0; y < r.y1; ++y)
      std::memcpy(&out.image.rgb[3 * (std::size_t(y) * std::size_t(grid.width) + std::size_t(r.x0))],
                  &denoised.rgb[3 * (std::size_t(y - w.y0) * std::size_t(window.width()) + std::size_t(r.x0 - w.x0))],
                  3 * std::size_t(r.x1 - r.x0) * sizeof(float));
    const std::size_t n = std::size_t(r.x1 - r.x0) * std::size_t(r.y1 - r.y0);
    if (std::isfinite(e)) sum += e * e * double(n), pixels += n;
  }
  out.error = pixels ? std::sqrt(sum / double(pixels)) : -1.0;
  return out;
}

std::string encodeDenoisedFrame(const Image& image) {
  std::string out(8, '\0');
  const std::int32_t wh[2] = {image.width, image.height};
  std::memcpy(out.data(), wh, 8);
  out += RedisPassScheduler::encodeTilePixels(image.rgb);
  return out;
}

Image decodeDenoisedFrame(const std::string& bytes) {
  if (bytes.size() < 8) throw Error("denoised frame: truncated");
  std::int32_t wh[2];
  std::memcpy(wh, bytes.data(), 8);
  Image img;
  img.width = wh[0], img.height = wh[1];
  img.rgb = RedisPassScheduler::decodeTilePixels(bytes.substr(8));
  if (wh[0] <= 0 || wh[1] <= 0 || img.rgb.size() != 3 * std::size_t(wh[0]) * std::size_t(wh[1]))
    throw Error("denoised frame: inconsistent size");
  return img;
}

}  // namespace lucent::server
