#include "renderer/geometry/GltfFiles.h"

#include <cctype>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <system_error>

#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"
#include "renderer/geometry/AssetResolver.h"

namespace lucent {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

[[noreturn]] void malformed(const std::string& name, const std::string& what) { throw Error("glTF " + name + ": " + what); }

[[noreturn]] void refused(const std::string& name, const std::string& what,
                          SceneError::Kind kind = SceneError::Kind::Invalid) {
  throw SceneError("", "glTF " + name + ": " + what, kind);
}

std::uint32_t le32(const char* p) {
  unsigned char b[4];
  std::memcpy(b, p, 4);
  return std::uint32_t(b[0]) | std::uint32_t(b[1]) << 8 | std::uint32_t(b[2]) << 16 | std::uint32_t(b[3]) << 24;
}

// tinygltf's own decoding of a URI (its dlib::urldecode, which also turns '+' into ' ' and reads a bad
// hex digit as 0): the key under which its callbacks ask for the file.
std::string tinygltfDecoded(const std::string& s) {
  auto hex = [](unsigned char c) -> unsigned char {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return 0;
  };
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+') {
      out += ' ';
    } else if (s[i] == '%' && s.size() > i + 2) {
      out += char((hex(static_cast<unsigned char>(s[i + 1])) << 4) | hex(static_cast<unsigned char>(s[i + 2])));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

// RFC 3986 percent-decoding (glTF stores URIs encoded, e.g. "my%20file.png"): the file's own name.
std::string percentDecoded(const std::string& s) {
  auto hex = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && hex(s[i + 1]) >= 0 && hex(s[i + 2]) >= 0) {
      out.push_back(char(hex(s[i + 1]) * 16 + hex(s[i + 2])));
      i += 2;
    } else {
      out.push_back(s[i]);
    }
  }
  return out;
}

// The scheme of an absolute URI (RFC 3986 §3.1), "" for a relative reference. A single letter is a
// drive ("C:/x"), which assetName refuses with its own message.
std::string uriScheme(const std::string& uri) {
  if (uri.empty() || !std::isalpha(static_cast<unsigned char>(uri[0]))) return "";
  for (std::size_t i = 1; i < uri.size(); ++i) {
    const auto c = static_cast<unsigned char>(uri[i]);
    if (c == ':') return i >= 2 ? uri.substr(0, i) : "";
    if (!(std::isalnum(c) || c == '+' || c == '-' || c == '.')) return "";
  }
  return "";
}

bool isDataUri(const std::string& uri) {
  if (uri.size() < 5) return false;
  for (std::size_t i = 0; i < 5; ++i)
    if (std::tolower(static_cast<unsigned char>(uri[i])) != "data:"[i]) return false;
  return true;
}

const json* arrayMember(const json& doc, const char* key, const std::string& name) {
  const auto it = doc.find(key);
  if (it == doc.end()) return nullptr;
  if (!it->is_array()) malformed(name, std::string("/") + key + ": not an array");
  return &*it;
}

// A non-negative integer field (the JSON number may be written as 12 or 12.0).
std::uint64_t unsignedField(const json& o, const char* key, const std::string& where, const std::string& name,
                            bool required) {
  const auto it = o.find(key);
  if (it == o.end()) {
    if (required) malformed(name, where + ": '" + key + "' is required");
    return 0;
  }
  if (it->is_number_unsigned()) return it->get<std::uint64_t>();
  if (it->is_number_float()) {
    const double d = it->get<double>();
    if (d >= 0.0 && d <= 9007199254740992.0 && d == double(std::uint64_t(d))) return std::uint64_t(d);
  }
  malformed(name, where + "/" + key + ": must be a non-negative integer");
}

class Scanner {
 public:
  Scanner(const AssetResolver& files, const std::string& name, std::size_t maxDataUri)
      : files_(files), name_(name), maxDataUri_(maxDataUri) {}

  void dataUri(const std::string& uri, const std::string& where) const {
    if (uri.size() > maxDataUri_)
      refused(name_, where + ": a data: URI of " + std::to_string(uri.size()) + " bytes; the limit is " +
                         std::to_string(maxDataUri_) + " (keep large data in a .bin file or a GLB)",
              SceneError::Kind::TooLarge);
  }

  // The logical name of a file the model references by a relative URI.
  std::string fileName(const std::string& uri, const std::string& where) const {
    const std::string scheme = uriScheme(uri);
    if (!scheme.empty())
      refused(name_, where + " '" + uri + "': a URI with scheme '" + scheme +
                         ":' is not read (only data: URIs and file names relative to the model resolve)");
    try {
      return assetName(name_, percentDecoded(uri));
    } catch (const SceneError& e) {
      refused(name_, where + " '" + uri + "': " + e.what(), e.kind());
    }
  }

  fs::path locate(const std::string& file, const std::string& uri, const std::string& where) const {
    try {
      return files_.locate(file);
    } catch (const SceneError& e) {
      refused(name_, where + " '" + uri + "': " + e.what(), e.kind());
    }
  }

 private:
  const AssetResolver& files_;
  const std::string& name_;
  std::size_t maxDataUri_;
};

bool fileExists(const std::string& path, void* user) {
  const auto* f = static_cast<const GltfFiles*>(user);
  return f->buffers.count(path) != 0 || f->imageUris.count(path) != 0;
}

std::string expandFilePath(const std::string& path, void*) { return path; }

bool readWholeFile(std::vector<unsigned char>* out, std::string* err, const std::string& path, void* user) {
  const auto* f = static_cast<const GltfFiles*>(user);
  const auto it = f->buffers.find(path);
  if (it == f->buffers.end()) {
    if (f->imageUris.count(path) == 0) {
      if (err) *err = "not a file of this model";
      return false;
    }
    out->assign(1, 0);  // the placeholder; see GltfFiles::callbacks
    return true;
  }
  std::error_code ec;
  const auto size = fs::file_size(it->second, ec);
  if (ec || size > limits::kMaxAssetBytes) {
    if (err) *err = ec ? ec.message() : "larger than the asset limit";
    return false;
  }
  std::ifstream in(it->second, std::ios::binary);
  out->resize(static_cast<std::size_t>(size));
  in.read(reinterpret_cast<char*>(out->data()), static_cast<std::streamsize>(size));
  if (!in || static_cast<std::uintmax_t>(in.gcount()) != size) {
    if (err) *err = "short read";
    return false;
  }
  return true;
}

bool writeWholeFile(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err = "the glTF importer writes no files";
  return false;
}

}  // namespace

tinygltf::FsCallbacks GltfFiles::callbacks() const {
  tinygltf::FsCallbacks fs{};
  fs.FileExists = &fileExists;
  fs.ExpandFilePath = &expandFilePath;
  fs.ReadWholeFile = &readWholeFile;
  fs.WriteWholeFile = &writeWholeFile;
  fs.user_data = const_cast<GltfFiles*>(this);
  return fs;
}

GltfFiles scanGltfFiles(std::string_view bytes, const AssetResolver& files, const std::string& name,
                        std::size_t maxDataUri) {
  GltfFiles out;
  std::string_view text = bytes;
  if (bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0) {
    out.binary = true;
    if (bytes.size() < 20) malformed(name, "a GLB file has at least 20 bytes, this one " + std::to_string(bytes.size()));
    if (const std::uint32_t version = le32(bytes.data() + 4); version != 2)
      malformed(name, "GLB version " + std::to_string(version) + " is not supported (glTF 2.0 only)");
    const std::uint64_t length = le32(bytes.data() + 8), jsonLength = le32(bytes.data() + 12);
    if (length > bytes.size())
      malformed(name, "the GLB header gives " + std::to_string(length) + " bytes, the file has " + std::to_string(bytes.size()));
    if (le32(bytes.data() + 16) != 0x4E4F534Au) malformed(name, "the first GLB chunk is not JSON");
    if (20 + jsonLength > length) malformed(name, "the GLB's JSON chunk runs past the end of the file");
    text = bytes.substr(20, jsonLength);
  }
  json doc;
  try {
    doc = json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {
    malformed(name, std::string("not a glTF document: ") + e.what());
  }
  if (!doc.is_object()) malformed(name, "the document is not a JSON object");
  if (const auto asset = doc.find("asset"); asset != doc.end() && asset->is_object()) {
    const auto version = asset->find("version");
    if (version != asset->end() && version->is_string() && version->get_ref<const std::string&>().rfind("1.", 0) == 0)
      malformed(name, "glTF " + version->get<std::string>() + " is not supported (glTF 2.0 only)");
  }
  const Scanner scan(files, name, maxDataUri);

  std::vector<std::uint64_t> bufferLength;
  std::uint64_t total = 0;
  if (const json* buffers = arrayMember(doc, "buffers", name)) {
    for (std::size_t i = 0; i < buffers->size(); ++i) {
      const json& b = (*buffers)[i];
      const std::string where = "/buffers/" + std::to_string(i);
      if (!b.is_object()) malformed(name, where + ": not an object");
      const std::uint64_t len = unsignedField(b, "byteLength", where, name, true);
      bufferLength.push_back(len);
      total += std::min<std::uint64_t>(len, limits::kMaxGltfBufferBytes + 1);
      if (total > limits::kMaxGltfBufferBytes)
        refused(name, "its buffers have more than " + std::to_string(limits::kMaxGltfBufferBytes) + " bytes in all",
                SceneError::Kind::TooLarge);
      const auto u = b.find("uri");
      if (u == b.end()) continue;  // GLB: the BIN chunk (tinygltf checks its size)
      if (!u->is_string()) malformed(name, where + "/uri: not a string");
      const std::string& uri = u->get_ref<const std::string&>();
      if (isDataUri(uri)) {
        scan.dataUri(uri, where + "/uri");
        continue;
      }
      const std::string file = scan.fileName(uri, where + "/uri");
      out.buffers[tinygltfDecoded(uri)] = scan.locate(file, uri, where + "/uri");
    }
  }
  // The views images are read from must lie inside their buffers' declared lengths (tinygltf holds
  // exactly that many bytes: a data: URI, an external file and the BIN chunk must have that length)
  // before tinygltf takes the address of a view's first byte. Other views are checked by the importer
  // when an accessor reads them.
  const json* bufferViews = arrayMember(doc, "bufferViews", name);
  const std::size_t views = bufferViews ? bufferViews->size() : 0;
  auto checkImageView = [&](std::uint64_t i, const std::string& imageWhere) {
    if (i >= views) malformed(name, imageWhere + "/bufferView: buffer view " + std::to_string(i) + " does not exist");
    const json& v = (*bufferViews)[std::size_t(i)];
    const std::string where = "/bufferViews/" + std::to_string(i);
    if (!v.is_object()) malformed(name, where + ": not an object");
    const std::uint64_t b = unsignedField(v, "buffer", where, name, true);
    if (b >= bufferLength.size()) malformed(name, where + "/buffer: buffer " + std::to_string(b) + " does not exist");
    const std::uint64_t offset = unsignedField(v, "byteOffset", where, name, false);
    const std::uint64_t length = unsignedField(v, "byteLength", where, name, true);
    if (offset > bufferLength[b] || length > bufferLength[b] - offset)
      malformed(name, where + " (an image's): bytes [" + std::to_string(offset) + ", " + std::to_string(offset) + " + " +
                          std::to_string(length) + ") run past the end of buffer " + std::to_string(b) + " (" +
                          std::to_string(bufferLength[b]) + " bytes)");
  };
  if (const json* images = arrayMember(doc, "images", name)) {
    for (std::size_t i = 0; i < images->size(); ++i) {
      const json& img = (*images)[i];
      const std::string where = "/images/" + std::to_string(i);
      if (!img.is_object()) malformed(name, where + ": not an object");
      out.imageNames.emplace_back();
      if (img.contains("bufferView")) checkImageView(unsignedField(img, "bufferView", where, name, true), where);
      const auto u = img.find("uri");
      if (u == img.end()) continue;
      if (!u->is_string()) malformed(name, where + "/uri: not a string");
      const std::string& uri = u->get_ref<const std::string&>();
      if (isDataUri(uri)) {
        scan.dataUri(uri, where + "/uri");
        continue;
      }
      out.imageNames.back() = scan.fileName(uri, where + "/uri");
      out.imageUris.insert(tinygltfDecoded(uri));
    }
  }
  return out;
}

}  // namespace lucent
