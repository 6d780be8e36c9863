#include "renderer/image/ImageIO.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <array>
#include <type_traits>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "renderer/core/Error.h"
#include "renderer/core/Half.h"
#include "renderer/core/Limits.h"

namespace lucent {

namespace {

namespace fs = std::filesystem;

std::string lowerExtension(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext;
}

void checkImage(const Image& image) {
  if (image.width <= 0 || image.height <= 0 || image.rgb.size() != 3 * image.pixelCount())
    throw Error("image: invalid size " + std::to_string(image.width) + "x" + std::to_string(image.height));
}

// Converts the first channels of n pixels of an interleaved float buffer to linear RGB (3 floats a pixel).
void toLinearRgbInto(const std::vector<float>& data, std::size_t n, int nch, bool srgb, float* rgbOut) {
  for (std::size_t i = 0; i < n; ++i) {
    const float* p = &data[i * std::size_t(nch)];
    float rgb[3];
    if (nch < 3) {
      rgb[0] = rgb[1] = rgb[2] = p[0];
    } else {
      rgb[0] = p[0], rgb[1] = p[1], rgb[2] = p[2];
    }
    for (int c = 0; c < 3; ++c) rgbOut[3 * i + c] = srgb ? srgbToLinear(rgb[c]) : rgb[c];
  }
}

Image toLinearRgb(const std::vector<float>& data, int w, int h, int nch, bool srgb) {
  Image img = Image::make(w, h);
  toLinearRgbInto(data, img.pixelCount(), nch, srgb, img.rgb.data());
  return img;
}

// Decides whether stored values are sRGB-encoded: the file's oiio:ColorSpace attribute when it names
// one, else integer formats are sRGB and float formats linear (what PNG/JPEG and EXR/HDR mean).
bool isSrgbEncoded(const OIIO::ImageSpec& spec) {
  std::string cs = spec.get_string_attribute("oiio:ColorSpace");
  std::transform(cs.begin(), cs.end(), cs.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (cs == "srgb" || cs == "srgb_texture" || cs == "srgb_rec709_scene") return true;
  if (cs == "linear" || cs == "scene_linear" || cs == "lin_rec709" || cs == "linear rec.709 (srgb)" ||
      cs == "lin_srgb" || cs == "raw")
    return false;
  return !spec.format.is_floating_point();
}

// Throws unless the opened file is a flat 2D image within the texel limits.
void checkFlatImage(const OIIO::ImageSpec& spec, const std::string& what) {
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0 || spec.depth > 1 || spec.deep)
    throw Error(what + ": not a flat 2D image");
  // A small compressed file can declare a huge image (decompression bomb): bound the texels too.
  if (spec.width > limits::kMaxTextureDimension || spec.height > limits::kMaxTextureDimension ||
      std::int64_t(spec.width) * spec.height > limits::kMaxPixels)
    throw Error(what + ": image " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                " exceeds the limits (" + std::to_string(limits::kMaxTextureDimension) + " per side, " +
                std::to_string(limits::kMaxPixels) + " texels)");
}

// alpha: -1 colour; else the AlphaSource read into every channel.
Image readFromInput(OIIO::ImageInput& in, const std::string& what, bool data, int alpha = -1) {
  const OIIO::ImageSpec& spec = in.spec();
  checkFlatImage(spec, what);
  const int nch = std::min(spec.nchannels, 4);
  std::vector<float> texels(std::size_t(spec.width) * spec.height * nch);
  if (!in.read_image(0, 0, 0, nch, OIIO::TypeDesc::FLOAT, texels.data()))
    throw Error(what + ": " + in.geterror());
  if (alpha >= 0) {
    // Coverage: alpha is linear in every format (PNG, glTF). The alpha channel is the last of 2 or 4.
    Image img = Image::make(spec.width, spec.height);
    const bool hasAlpha = nch == 2 || nch == 4;
    for (std::size_t i = 0; i < img.pixelCount(); ++i) {
      const float* p = &texels[i * std::size_t(nch)];
      float a = 1.f;
      if (hasAlpha) a = p[nch - 1];
      else if (AlphaSource(alpha) == AlphaSource::AlphaOrGrey) a = nch >= 3 ? (p[0] + p[1] + p[2]) / 3.f : p[0];
      img.rgb[3 * i] = img.rgb[3 * i + 1] = img.rgb[3 * i + 2] = a;
    }
    return img;
  }
  // Grey or grey+alpha files: the first channel is replicated (toLinearRgb); alpha is dropped.
  return toLinearRgb(texels, spec.width, spec.height, nch, !data && isSrgbEncoded(spec));
}

std::string formatExtension(ImageFormat format) { return format == ImageFormat::Png ? ".png" : ".exr"; }

}  // namespace

float srgbToLinear(float v) {
  if (v <= 0.04045f) return v / 12.92f;
  return std::pow((v + 0.055f) / 1.055f, 2.4f);
}

float linearToSrgb(float v) {
  if (v <= 0.0031308f) return 12.92f * v;
  return 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
}

ImageFormat formatFromPath(const fs::path& path) {
  const std::string ext = lowerExtension(path);
  if (ext == ".png") return ImageFormat::Png;
  if (ext == ".exr") return ImageFormat::Exr;
  throw SceneError("", "unknown image format '" + path.extension().string() + "' of " + path.string() +
                           " (use .png or .exr)");
}

namespace {
// Rows are converted and handed to the writer this many at a time: a 4K frame never exists as one float
// buffer on the way out (100 MB at 3840x2160), only as strips of ~3 MB.
constexpr int kStripRows = 64;

// Writes the rows of `rows` through `out` (opened on `name`: a file, or a memory proxy's nominal name).
void writeThrough(OIIO::ImageOutput& out, const std::string& name, int width, int height, const RowSource& rows,
                  ImageFormat format, const ExtraChannels& extra = {}) {
  const bool png = format == ImageFormat::Png;
  const int nx = png ? 0 : int(extra.names.size());
  OIIO::ImageSpec spec(width, height, 3 + nx, png ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::FLOAT);
  if (nx > 0) {
    spec.channelnames = {"R", "G", "B"};
    for (const std::string& n : extra.names) spec.channelnames.push_back(n);
  }
  spec.attribute("oiio:ColorSpace", png ? "sRGB" : "Linear");
  if (!png) spec.attribute("compression", "zip");
  const char* what = png ? "image encode (png): " : "image encode (exr): ";
  if (!out.open(name, spec)) throw Error(what + out.geterror());
  const int strip = std::min(kStripRows, height);
  std::vector<float> rgb(3 * std::size_t(width) * std::size_t(strip));
  std::vector<unsigned char> px(png ? rgb.size() : 0);
  std::vector<float> more(std::size_t(nx) * std::size_t(width) * std::size_t(strip));
  std::vector<float> all(nx > 0 ? std::size_t(3 + nx) * std::size_t(width) * std::size_t(strip) : 0);
  for (int y0 = 0; y0 < height; y0 += strip) {
    const int y1 = std::min(height, y0 + strip);
    const std::size_t n = 3 * std::size_t(width) * std::size_t(y1 - y0);
    rows(y0, y1, rgb.data());
    bool ok = false;
    if (png) {
      for (std::size_t i = 0; i < n; ++i) {
        // NaN clamps to 0 (std::clamp would pass it through and the cast would be undefined).
        const float v = rgb[i] > 0.f ? std::min(rgb[i], 1.f) : 0.f;
        px[i] = static_cast<unsigned char>(std::lround(linearToSrgb(v) * 255.f));
      }
      ok = out.write_scanlines(y0, y1, 0, OIIO::TypeDesc::UINT8, px.data());
    } else if (nx > 0) {
      extra.rows(y0, y1, more.data());
      const std::size_t pixels = std::size_t(width) * std::size_t(y1 - y0);
      for (std::size_t i = 0; i < pixels; ++i) {
        float* o = &all[i * std::size_t(3 + nx)];
        std::memcpy(o, &rgb[3 * i], 3 * sizeof(float));
        std::memcpy(o + 3, &more[i * std::size_t(nx)], std::size_t(nx) * sizeof(float));
      }
      ok = out.write_scanlines(y0, y1, 0, OIIO::TypeDesc::FLOAT, all.data());
    } else {
      ok = out.write_scanlines(y0, y1, 0, OIIO::TypeDesc::FLOAT, rgb.data());
    }
    if (!ok) throw Error(what + out.geterror());
  }
  if (!out.close()) throw Error(what + out.geterror());
}

RowSource rowsOf(const Image& image) {
  return [&image](int y0, int y1, float* rgb) {
    const std::size_t row = 3 * std::size_t(image.width);
    std::memcpy(rgb, image.rgb.data() + row * std::size_t(y0), row * std::size_t(y1 - y0) * sizeof(float));
  };
}
}  // namespace

std::string encodeImage(const Image& image, ImageFormat format) { return encodeImage(image, format, {}); }

std::string encodeImage(const Image& image, ImageFormat format, const ExtraChannels& extra) {
  checkImage(image);
  std::vector<unsigned char> bytes;
  OIIO::Filesystem::IOVecOutput proxy(bytes);
  auto out = OIIO::ImageOutput::create("image" + formatExtension(format), &proxy);
  if (!out) throw Error("image encode: no writer for " + formatExtension(format) + ": " + OIIO::geterror());
  writeThrough(*out, "image" + formatExtension(format), image.width, image.height, rowsOf(image), format, extra);
  return std::string(bytes.begin(), bytes.end());
}

void writeImageAtomic(const fs::path& path, const Image& image) {
  writeImageAtomic(path, image, formatFromPath(path));
}

void writeImageAtomic(const fs::path& path, const Image& image, ImageFormat format) {
  checkImage(image);
  writeImageAtomic(path, image.width, image.height, rowsOf(image), format);
}

namespace {
// The writers' output: a file descriptor, every write checked. OIIO's own file output does not pass on
// every failed write (a PNG on a full disk came out short, yet "written"), so the first errno is kept
// here and decides, whatever the writer says.
class FdOutput final : public OIIO::Filesystem::IOProxy {
public:
  FdOutput(int fd, const std::string& name) : IOProxy(name, Write), fd_(fd) {}
  const char* proxytype() const override { return "lucent-fd"; }
  bool seek(int64_t offset) override {
    if (offset < 0) return false;
    m_pos = offset;
    return true;
  }
  size_t write(const void* buf, size_t size) override {
    const size_t n = pwrite(buf, size, m_pos);
    m_pos += int64_t(n);
    return n;
  }
  size_t pwrite(const void* buf, size_t size, int64_t offset) override {
    size_t done = 0;
    while (done < size) {
      const ssize_t n = ::pwrite(fd_, static_cast<const char*>(buf) + done, size - done, off_t(offset + int64_t(done)));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        if (error_ == 0) error_ = n < 0 ? errno : ENOSPC;  // a zero-byte write: the device took nothing
        break;
      }
      done += size_t(n);
    }
    end_ = std::max(end_, offset + int64_t(done));
    return done;
  }
  size_t read(void*, size_t) override { return 0; }
  size_t pread(void*, size_t, int64_t) override { return 0; }
  size_t size() const override { return size_t(end_); }
  int error() const { return error_; }
  int64_t end() const { return end_; }

private:
  int fd_;
  int error_ = 0;
  int64_t end_ = 0;
};

[[noreturn]] void throwIo(int err, const std::string& what, const fs::path& path) {
  throw IoError(err, what + " " + path.string() + ": " + std::strerror(err));
}
}  // namespace

void writeImageAtomic(const fs::path& path, int width, int height, const RowSource& rows, ImageFormat format) {
  writeImageAtomic(path, width, height, rows, format, {});
}

void writeImageAtomic(const fs::path& path, int width, int height, const RowSource& rows, ImageFormat format,
                      const ExtraChannels& extra) {
  if (width <= 0 || height <= 0)
    throw Error("image: invalid size " + std::to_string(width) + "x" + std::to_string(height));
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  // A hidden name in the same folder, so rename() stays on one file system. (Built by append: GCC 12
  // warns falsely on "." + std::string.)
  std::string name(".");
  name += path.filename().string();
  name += ".tmp.XXXXXX";
  std::string tmpl = (dir / name).string();
  const int fd = ::mkstemp(tmpl.data());
  if (fd < 0) throwIo(errno, "cannot create a temporary file next to", path);
  ::fchmod(fd, 0644);  // mkstemp creates 0600; images are meant to be shared
  // Removes the temporary file on every way out but the rename.
  struct Temp {
    int fd;
    const std::string& name;
    bool keep = false;
    ~Temp() {
      if (fd >= 0) ::close(fd);
      if (!keep) ::unlink(name.c_str());
    }
  } temp{fd, tmpl};
  // The writer streams to the file itself: no encoded copy in memory (a 4K EXR is ~50 MB, and an
  // in-memory encode held it two or three times over).
  FdOutput proxy(fd, tmpl);
  try {
    auto out = OIIO::ImageOutput::create("image" + formatExtension(format), &proxy);
    if (!out) throw Error("image encode: no writer for " + formatExtension(format) + ": " + OIIO::geterror());
    writeThrough(*out, "image" + formatExtension(format), width, height, rows, format, extra);
  } catch (const Error&) {
    if (proxy.error() != 0) throwIo(proxy.error(), "cannot write", path);
    throw;
  }
  if (proxy.error() != 0) throwIo(proxy.error(), "cannot write", path);
  if (::fsync(fd) != 0) throwIo(errno, "cannot fsync", path);
  // What the writer handed over is what the file holds (no short file is ever renamed into place).
  struct stat st {};
  if (::fstat(fd, &st) != 0) throwIo(errno, "cannot stat", path);
  if (st.st_size != off_t(proxy.end()) || st.st_size == 0) throwIo(EIO, "short file for", path);
  const int closeRc = ::close(temp.fd);
  temp.fd = -1;
  if (closeRc != 0) throwIo(errno, "cannot close", path);
  if (::rename(tmpl.c_str(), path.c_str()) != 0) throwIo(errno, "cannot rename onto", path);
  temp.keep = true;
  // Make the rename itself durable. (Some file systems refuse fsync on a folder: EINVAL is no failure.)
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    const int rc = ::fsync(dfd);
    const int err = errno;
    ::close(dfd);
    if (rc != 0 && err != EINVAL && err != EROFS) throwIo(err, "cannot fsync the folder of", path);
  }
}

namespace {
// An image format's usual extension, by a file's first bytes (its magic number); nullptr if not known.
const char* formatByMagic(const char* head, std::size_t n) {
  const auto starts = [&](const char* magic, std::size_t m) { return n >= m && std::memcmp(head, magic, m) == 0; };
  if (starts("\x89PNG", 4)) return "png";
  if (starts("\xff\xd8\xff", 3)) return "jpg";
  if (starts("\x76\x2f\x31\x01", 4)) return "exr";
  if (starts("#?RADIANCE", 10) || starts("#?RGBE", 6)) return "hdr";
  if (starts("II*\0", 4) || starts("MM\0*", 4)) return "tif";
  if (starts("GIF87a", 6) || starts("GIF89a", 6)) return "gif";
  if (starts("RIFF", 4) && n >= 12 && std::memcmp(head + 8, "WEBP", 4) == 0) return "webp";
  if (starts("8BPS", 4)) return "psd";
  if (starts("DDS ", 4)) return "dds";
  if (starts("BM", 2)) return "bmp";
  return nullptr;
}

// Opens an image file with the reader its bytes, else its logical name, else its path say.
std::unique_ptr<OIIO::ImageInput> openImageFile(const fs::path& path, std::string_view name, const std::string& what) {
  char head[16] = {};
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error("cannot read " + what + ": cannot open it");
  f.read(head, sizeof head);
  const auto n = static_cast<std::size_t>(f.gcount());
  f.close();
  std::string format;
  if (const char* magic = formatByMagic(head, n)) format = magic;
  else if (!name.empty()) format = fs::path(name).extension().string();  // TGA has no magic number
  if (!format.empty()) {
    if (format[0] == '.') format.erase(0, 1);
    if (auto in = OIIO::ImageInput::create(format)) {
      OIIO::ImageSpec spec;
      if (!in->open(path.string(), spec)) throw Error("cannot read " + what + ": " + in->geterror());
      return in;
    }
  }
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) throw Error("cannot read " + what + ": " + OIIO::geterror());
  return in;
}

// An image input opened on a file (size-limited) or on in-memory bytes (format by magic number).
struct OpenedInput {
  std::unique_ptr<OIIO::Filesystem::IOMemReader> proxy;
  std::unique_ptr<OIIO::ImageInput> in;
  std::string what;
};

OpenedInput openFile(const fs::path& path, std::string_view name) {
  OpenedInput o;
  o.what = "image " + (name.empty() ? path.string() : std::string(name));
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) throw Error("cannot read " + o.what + ": " + ec.message());
  if (size > limits::kMaxAssetBytes)
    throw Error(o.what + " is larger than " + std::to_string(limits::kMaxAssetBytes) + " bytes");
  o.in = openImageFile(path, name, o.what);
  return o;
}

OpenedInput openBytes(const std::string& bytes) {
  // Identify the format by its magic number: the reader is chosen by a file name's extension.
  const char* format = formatByMagic(bytes.data(), bytes.size());
  if (!format) throw Error("decode image: unknown format");
  OpenedInput o;
  o.proxy = std::make_unique<OIIO::Filesystem::IOMemReader>(bytes.data(), bytes.size());
  o.in = OIIO::ImageInput::open(std::string("x.") + format, nullptr, o.proxy.get());
  if (!o.in) throw Error(std::string("decode image: ") + OIIO::geterror());
  o.what = "decode image";
  return o;
}

Image readFile(const fs::path& path, bool data, int alpha, std::string_view name) {
  OpenedInput o = openFile(path, name);
  Image img = readFromInput(*o.in, o.what, data, alpha);
  o.in->close();
  return img;
}

Image decodeBytes(const std::string& bytes, bool data, int alpha) {
  OpenedInput o = openBytes(bytes);
  Image img = readFromInput(*o.in, o.what, data, alpha);
  o.in->close();
  return img;
}
}  // namespace

namespace {
// The output size of shrinkImage and its rows, filled from source rows handed over one output row at a
// time: rows(y0, y1) returns rows [y0, y1) of the source (3 floats a pixel, row-major).
Image shrinkRows(int width, int height, int size, const std::function<const float*(int y0, int y1)>& rows) {
  const int longest = std::max(width, height);
  const int w = longest <= size ? width : std::max(1, static_cast<int>(std::lround(double(width) * size / longest)));
  const int h = longest <= size ? height : std::max(1, static_cast<int>(std::lround(double(height) * size / longest)));
  Image out = Image::make(w, h);
  for (int y = 0; y < h; ++y) {
    const int y0 = static_cast<int>(std::int64_t(y) * height / h);
    const int y1 = std::max(y0 + 1, static_cast<int>(std::int64_t(y + 1) * height / h));
    const float* strip = rows(y0, y1);
    for (int x = 0; x < w; ++x) {
      const int x0 = static_cast<int>(std::int64_t(x) * width / w);
      const int x1 = std::max(x0 + 1, static_cast<int>(std::int64_t(x + 1) * width / w));
      double sum[3] = {0, 0, 0};
      for (int sy = 0; sy < y1 - y0; ++sy)
        for (int sx = x0; sx < x1; ++sx) {
          const float* px = &strip[3 * (std::size_t(sy) * std::size_t(width) + std::size_t(sx))];
          for (int c = 0; c < 3; ++c) sum[c] += px[c];
        }
      const double n = double(x1 - x0) * double(y1 - y0);
      float* o = &out.rgb[3 * (std::size_t(y) * std::size_t(w) + std::size_t(x))];
      for (int c = 0; c < 3; ++c) o[c] = static_cast<float>(sum[c] / n);
    }
  }
  return out;
}
}  // namespace

Image shrinkImage(const Image& image, int size) {
  checkImage(image);
  if (std::max(image.width, image.height) <= size) return image;
  return shrinkRows(image.width, image.height, size,
                    [&](int y0, int) { return &image.rgb[3 * std::size_t(y0) * std::size_t(image.width)]; });
}

Image readImageShrunk(const fs::path& path, int size) {
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) throw Error("cannot read image " + path.string() + ": " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  const std::string what = "image " + path.string();
  checkFlatImage(spec, what);
  const int nch = std::min(spec.nchannels, 4);
  const bool srgb = isSrgbEncoded(spec);
  std::vector<float> texels, strip;  // reused from row to row
  Image out = shrinkRows(spec.width, spec.height, size, [&](int y0, int y1) {
    // Rows arrive in order, each block once: scanlines are read sequentially.
    const std::size_t n = std::size_t(spec.width) * std::size_t(y1 - y0);
    texels.resize(n * std::size_t(nch));
    if (!in->read_scanlines(0, 0, y0 + spec.y, y1 + spec.y, 0, 0, nch, OIIO::TypeDesc::FLOAT, texels.data()))
      throw Error(what + ": " + in->geterror());
    strip.resize(3 * n);
    toLinearRgbInto(texels, n, nch, srgb, strip.data());
    return strip.data();
  });
  in->close();
  return out;
}

namespace {
ImageInfo infoOf(const OIIO::ImageSpec& spec, const std::string& what) {
  checkFlatImage(spec, what);
  ImageInfo info;
  info.width = spec.width;
  info.height = spec.height;
  info.channels = spec.nchannels;
  info.bytes_per_channel = int(spec.format.size());
  for (const OIIO::TypeDesc& t : spec.channelformats) info.bytes_per_channel = std::max(info.bytes_per_channel, int(t.size()));
  return info;
}

bool isEightBit(const OIIO::ImageSpec& spec) {
  if (spec.format != OIIO::TypeDesc::UINT8) return false;
  for (const OIIO::TypeDesc& t : spec.channelformats)
    if (t != OIIO::TypeDesc::UINT8) return false;
  return true;
}

constexpr int kTexelStrip = 64;  // rows read at a time

// Reads rows of the file in strips of kTexelStrip, as `format` (UINT8 or FLOAT), `nch` channels;
// fn(y0, y1, strip) for each.
template <class T, class F>
void forEachStrip(OIIO::ImageInput& in, const std::string& what, int nch, F&& fn) {
  const OIIO::ImageSpec& spec = in.spec();
  std::vector<T> strip(std::size_t(spec.width) * kTexelStrip * std::size_t(nch));
  const OIIO::TypeDesc type = std::is_same_v<T, std::uint8_t> ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::FLOAT;
  for (int y0 = 0; y0 < spec.height; y0 += kTexelStrip) {
    const int y1 = std::min(spec.height, y0 + kTexelStrip);
    if (!in.read_scanlines(0, 0, y0 + spec.y, y1 + spec.y, 0, 0, nch, type, strip.data()))
      throw Error(what + ": " + in.geterror());
    fn(y0, y1, strip.data());
  }
}

std::uint16_t toHalf(float v, const std::string& what) {
  if (!std::isfinite(v)) throw Error(what + ": texture: image contains non-finite texels");
  return floatToHalf(v);
}

TexelImage readTexelsFrom(OIIO::ImageInput& in, const std::string& what, bool data, std::optional<AlphaSource> alpha,
                          const std::function<void(std::size_t)>& reserve) {
  const OIIO::ImageSpec& spec = in.spec();
  checkFlatImage(spec, what);
  const int nch = std::min(spec.nchannels, 4);
  const bool hasAlpha = nch == 2 || nch == 4;
  const std::size_t n = std::size_t(spec.width) * std::size_t(spec.height), w = std::size_t(spec.width);
  TexelImage out;
  out.width = spec.width;
  out.height = spec.height;
  const auto take = [&](std::size_t bytes) {
    if (reserve) reserve(bytes);
  };
  if (isEightBit(spec) && (!alpha || hasAlpha || *alpha == AlphaSource::Alpha || nch < 3)) {
    // Bytes stay bytes: colour (sRGB or linear codes), or coverage (alpha is linear in every format).
    out.bytes = true;
    out.srgb = !alpha && !data && isSrgbEncoded(spec);
    out.channels = 1;
    take(n);
    out.u8.resize(n);
    bool grey = true;
    forEachStrip<std::uint8_t>(in, what, nch, [&](int y0, int y1, const std::uint8_t* strip) {
      const std::size_t first = std::size_t(y0) * w, count = std::size_t(y1 - y0) * w;
      for (std::size_t i = 0; i < count; ++i) {
        const std::uint8_t* p = strip + i * std::size_t(nch);
        if (alpha) {
          out.u8[first + i] = hasAlpha ? p[nch - 1] : (*alpha == AlphaSource::Alpha ? 255 : p[0]);
          continue;
        }
        if (nch < 3) {
          out.u8[first + i] = p[0];  // grey (alpha dropped)
          continue;
        }
        if (grey && (p[0] != p[1] || p[0] != p[2])) {
          // Colour after all: three channels from here, the grey texels so far spread out.
          grey = false;
          take(2 * n);
          std::vector<std::uint8_t> rgb(3 * n);
          for (std::size_t k = 0; k < first + i; ++k) rgb[3 * k] = rgb[3 * k + 1] = rgb[3 * k + 2] = out.u8[k];
          out.u8 = std::move(rgb);
          out.channels = 3;
        }
        if (grey) {
          out.u8[first + i] = p[0];
        } else {
          std::uint8_t* o = &out.u8[3 * (first + i)];
          o[0] = p[0], o[1] = p[1], o[2] = p[2];
        }
      }
    });
    return out;
  }
  // Everything else as linear halves: 16-bit and float files, and an 8-bit file's grey mean as coverage.
  const bool srgb = !alpha && !data && isSrgbEncoded(spec);
  out.channels = (alpha || nch < 3) ? 1 : 3;
  take(n * std::size_t(out.channels) * 2);
  out.f16.resize(n * std::size_t(out.channels));
  forEachStrip<float>(in, what, nch, [&](int y0, int y1, const float* strip) {
    const std::size_t first = std::size_t(y0) * w, count = std::size_t(y1 - y0) * w;
    for (std::size_t i = 0; i < count; ++i) {
      const float* p = strip + i * std::size_t(nch);
      if (alpha) {
        const float a = hasAlpha ? p[nch - 1]
                        : *alpha == AlphaSource::Alpha ? 1.f
                        : nch >= 3 ? (p[0] + p[1] + p[2]) / 3.f
                                   : p[0];
        out.f16[first + i] = toHalf(a, what);
      } else if (out.channels == 1) {
        out.f16[first + i] = toHalf(srgb ? srgbToLinear(p[0]) : p[0], what);
      } else {
        for (int c = 0; c < 3; ++c) out.f16[3 * (first + i) + std::size_t(c)] = toHalf(srgb ? srgbToLinear(p[c]) : p[c], what);
      }
    }
  });
  return out;
}

std::array<float, 256> makeByteTable(bool srgb) {
  std::array<std::uint8_t, 256> codes{};
  for (int i = 0; i < 256; ++i) codes[std::size_t(i)] = std::uint8_t(i);
  std::array<float, 256> t{};
  // OIIO's own conversion, so that a byte texel decodes to what a FLOAT read of the file gave.
  OIIO::convert_pixel_values(OIIO::TypeDesc::UINT8, codes.data(), OIIO::TypeDesc::FLOAT, t.data(), 256);
  if (srgb)
    for (float& v : t) v = srgbToLinear(v);
  return t;
}
}  // namespace

ImageInfo readImageInfo(const fs::path& path, std::string_view name) {
  OpenedInput o = openFile(path, name);
  return infoOf(o.in->spec(), o.what);
}

ImageInfo decodeImageInfo(const std::string& bytes) {
  OpenedInput o = openBytes(bytes);
  return infoOf(o.in->spec(), o.what);
}

TexelImage readTexels(const fs::path& path, bool data, std::optional<AlphaSource> alpha,
                      const std::function<void(std::size_t)>& reserve, std::string_view name) {
  OpenedInput o = openFile(path, name);
  TexelImage t = readTexelsFrom(*o.in, o.what, data, alpha, reserve);
  o.in->close();
  return t;
}

TexelImage decodeTexels(const std::string& bytes, bool data, std::optional<AlphaSource> alpha,
                        const std::function<void(std::size_t)>& reserve) {
  OpenedInput o = openBytes(bytes);
  TexelImage t = readTexelsFrom(*o.in, o.what, data, alpha, reserve);
  o.in->close();
  return t;
}

const float* byteTable() {
  static const std::array<float, 256> t = makeByteTable(false);
  return t.data();
}

const float* srgbByteTable() {
  static const std::array<float, 256> t = makeByteTable(true);
  return t.data();
}

Image readImage(const fs::path& path, bool data, std::string_view name) { return readFile(path, data, -1, name); }
Image decodeImage(const std::string& bytes, bool data) { return decodeBytes(bytes, data, -1); }
Image readAlpha(const fs::path& path, AlphaSource source, std::string_view name) {
  return readFile(path, true, int(source), name);
}
Image decodeAlpha(const std::string& bytes, AlphaSource source) { return decodeBytes(bytes, true, int(source)); }

}  // namespace lucent

namespace lucent {

std::vector<std::string> imageChannelNames(const fs::path& path) {
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) throw Error("cannot read image " + path.string() + ": " + OIIO::geterror());
  std::vector<std::string> names = in->spec().channelnames;
  in->close();
  return names;
}

std::vector<float> readImageChannels(const fs::path& path, const std::vector<std::string>& wanted) {
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) throw Error("cannot read image " + path.string() + ": " + OIIO::geterror());
  const OIIO::ImageSpec spec = in->spec();
  std::vector<float> all(std::size_t(spec.width) * std::size_t(spec.height) * std::size_t(spec.nchannels));
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, all.data()))
    throw Error("cannot read image " + path.string() + ": " + in->geterror());
  in->close();
  std::vector<int> index;
  for (const std::string& w : wanted) {
    const auto it = std::find(spec.channelnames.begin(), spec.channelnames.end(), w);
    if (it == spec.channelnames.end()) throw Error("image " + path.string() + " has no channel " + w);
    index.push_back(int(it - spec.channelnames.begin()));
  }
  std::vector<float> out(std::size_t(spec.width) * std::size_t(spec.height) * wanted.size());
  for (std::size_t p = 0; p < std::size_t(spec.width) * std::size_t(spec.height); ++p)
    for (std::size_t k = 0; k < index.size(); ++k)
      out[p * index.size() + k] = all[p * std::size_t(spec.nchannels) + std::size_t(index[k])];
  return out;
}

}  // namespace lucent
