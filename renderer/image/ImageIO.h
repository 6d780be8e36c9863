#pragma once
// Image files through OpenImageIO (included only in ImageIO.cpp). EXR: linear float RGB; PNG: 8-bit sRGB
// of values clamped to [0, 1] (CONTRACT §3).
#include <filesystem>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "renderer/image/Film.h"

namespace lucent {

enum class ImageFormat { Png, Exr };

ImageFormat formatFromPath(const std::filesystem::path& path);  // throws SceneError("", ...) if unknown
std::string encodeImage(const Image& image, ImageFormat format);  // file bytes
// Writes to a temp file in the same folder, fsyncs and renames, so a crash never leaves a torn file.
void writeImageAtomic(const std::filesystem::path& path, const Image& image);
void writeImageAtomic(const std::filesystem::path& path, const Image& image, ImageFormat format);
// Rows of an image made on demand: fills rows [y0, y1) into rgb (3 floats a pixel, row-major).
using RowSource = std::function<void(int y0, int y1, float* rgb)>;
// The same, strip by strip, for frames too big to hold twice (a film resolves its rows as they are
// written: Film::resolveRows).
void writeImageAtomic(const std::filesystem::path& path, int width, int height, const RowSource& rows,
                      ImageFormat format);
// Channels beyond the colour, for EXR files: `names` in OpenEXR's layer.channel form ("albedo.R"),
// filled row by row like the colour (names.size() floats a pixel, interleaved). PNG files ignore them.
struct ExtraChannels {
  std::vector<std::string> names;
  std::function<void(int y0, int y1, float* data)> rows;
  bool empty() const { return names.empty(); }
};
void writeImageAtomic(const std::filesystem::path& path, int width, int height, const RowSource& rows,
                      ImageFormat format, const ExtraChannels& extra);
std::string encodeImage(const Image& image, ImageFormat format, const ExtraChannels& extra);
// The named channels of an image file (all of them, OIIO's order), with the float data of the ones in
// `wanted` (interleaved in the order given; a missing name throws Error). For tests and tools.
std::vector<std::string> imageChannelNames(const std::filesystem::path& path);
std::vector<float> readImageChannels(const std::filesystem::path& path, const std::vector<std::string>& wanted);

// Reads any OIIO format as linear RGB float. Integer files and files whose oiio:ColorSpace says sRGB are
// decoded from sRGB; float files (EXR, HDR) and files tagged linear are taken as they are. Grey images
// are replicated to RGB, alpha dropped. Throws Error (unreadable, too large, not an image).
// `data`: the file holds data rather than colour (glTF metallic-roughness, normal maps): never decoded
// from sRGB, whatever its format.
// The format is told by the file's first bytes (PNG, JPEG, EXR, HDR, TIFF, BMP, GIF, WebP, PSD, DDS), else by
// the extension of `name` (the file's logical name: a stored blob's path has no extension), else by the
// path's. `name` also names the file in messages.
Image readImage(const std::filesystem::path& path, bool data = false, std::string_view name = {});
// The same from in-memory file bytes (e.g. encodeImage's output).
Image decodeImage(const std::string& bytes, bool data = false);
// Coverage instead of colour: the file's alpha channel replicated to RGB, linear. Without an alpha
// channel: 1 (`Alpha`, glTF base colour), or the grey value, i.e. the mean of its colour channels
// (`AlphaOrGrey`, as MTL map_d files are written).
enum class AlphaSource { Alpha, AlphaOrGrey };
Image readAlpha(const std::filesystem::path& path, AlphaSource source, std::string_view name = {});
Image decodeAlpha(const std::string& bytes, AlphaSource source);

// Box filter (in linear light) to at most `size` pixels on the longer side, never enlarged: output pixel
// (x, y) is the mean of the source block [x*W/w, (x+1)*W/w) x [y*H/h, (y+1)*H/h) (at least one pixel).
Image shrinkImage(const Image& image, int size);
// The same of an image file's colour (as readImage decodes it), read strip by strip: a 3840x2160 file
// never exists as a whole float image (100 MB) on the way. Bit for bit shrinkImage(readImage(path), size).
Image readImageShrunk(const std::filesystem::path& path, int size);

// What an image file's header says, without decoding its pixels (OIIO opens the file and reads its
// spec only): the memory estimate of a job (render/MemoryEstimate.h) is made from these.
struct ImageInfo {
  int width = 0, height = 0;
  int channels = 0;           // in the file
  int bytes_per_channel = 1;  // 1 (8-bit), 2 (16-bit, half), 4 (float, 32-bit)
};
// `name`: the file's logical name, as for readImage.
ImageInfo readImageInfo(const std::filesystem::path& path, std::string_view name = {});  // throws Error (unreadable, over the limits)
ImageInfo decodeImageInfo(const std::string& bytes);         // the same of in-memory file bytes

// Texels for compact texture storage (shading/Texture.h): 8-bit files stay bytes, every other format
// linear halves (16-bit integer files lose nothing visible: 11 significant bits). channels: 1 (a grey file, a grey RGB file, or coverage) or 3.
struct TexelImage {
  int width = 0, height = 0, channels = 0;
  bool bytes = false;  // the texels are in u8; else in f16 (linear halves, core/Half.h)
  bool srgb = false;   // u8 holds sRGB codes (decoded through srgbByteTable()); else linear codes (byteTable())
  std::vector<std::uint8_t> u8;
  std::vector<std::uint16_t> f16;
};
// The decoding of readImage / readAlpha (`alpha`: nullopt = colour), read strip by strip into the
// compact form: a 4096x4096 8-bit file never exists as floats (200 MB) on the way. An RGB file whose
// channels are equal everywhere is kept as one channel. `reserve` is called with the bytes the texels
// will take, from the opened file's own header, before they are allocated (a job's memory budget:
// it throws to stop the load).
TexelImage readTexels(const std::filesystem::path& path, bool data, std::optional<AlphaSource> alpha,
                      const std::function<void(std::size_t bytes)>& reserve = {}, std::string_view name = {});
TexelImage decodeTexels(const std::string& bytes, bool data, std::optional<AlphaSource> alpha,
                        const std::function<void(std::size_t bytes)>& reserve = {});
// The float each 8-bit code decodes to: linear (exactly as OIIO converts UINT8 to FLOAT) and sRGB
// (srgbToLinear of that), so texels kept as bytes look up bit for bit what a float decode gave.
const float* byteTable();
const float* srgbByteTable();

// Exact piecewise sRGB transfer functions (IEC 61966-2-1).
float srgbToLinear(float v);
float linearToSrgb(float v);

}  // namespace lucent
