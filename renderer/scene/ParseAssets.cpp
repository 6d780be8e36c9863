// The scene parser's "assets" manifest: {"relative/name": "sha256:<hex>"}, the files a server holds for
// the scene as content-addressed blobs. With it every file reference resolves through the manifest only;
// without it, through the scene's folder (ParseOptions::base_dir) as before.
#include "renderer/scene/Parser.h"

namespace lucent::parse {

namespace {

// "sha256:" and 64 lowercase hex digits: the digest alone, or "" if the value is not one.
std::string digestOf(const std::string& v) {
  constexpr std::string_view kPrefix = "sha256:";
  if (v.size() != kPrefix.size() + 64 || v.compare(0, kPrefix.size(), kPrefix) != 0) return "";
  for (std::size_t i = kPrefix.size(); i < v.size(); ++i)
    if (!((v[i] >= '0' && v[i] <= '9') || (v[i] >= 'a' && v[i] <= 'f'))) return "";
  return v.substr(kPrefix.size());
}

}  // namespace

void Parser::parseAssets(const json* j) {
  if (!j) {
    files_ = std::make_unique<FolderResolver>(opt_.base_dir);
    files_->on_locate = opt_.on_file;
    return;
  }
  const std::string ptr = "/assets";
  if (!j->is_object())
    fail(ptr, "expected an object of file names to \"sha256:<hex>\" digests, got " + typeName(*j));
  if (j->size() > lim_.max_asset_files)
    fail(ptr,
         "the manifest names " + std::to_string(j->size()) + " files; the limit is " +
             std::to_string(lim_.max_asset_files),
         Kind::TooLarge);
  // Reading the files needs somewhere they are stored; validating the document alone does not.
  if (opt_.load_assets && !opt_.blob_path)
    fail(ptr, "this renderer reads files from a folder and has no blob store: a scene with \"assets\" is rendered "
              "by a server that holds its files (lucent submit uploads them; without \"assets\" files resolve in "
              "the scene's folder)");
  std::map<std::string, fs::path> files;
  std::vector<std::string> missing;
  std::uint64_t total = 0;
  for (const auto& [key, value] : j->items()) {
    const std::string kptr = at(ptr, key);
    std::string name;
    try {
      name = manifestName(key);
    } catch (const SceneError& e) {
      fail(kptr, std::string("bad asset name: ") + e.what());
    }
    if (files.count(name)) fail(kptr, "names the same file as another entry ('" + name + "')");
    const std::string& text = readString(value, kptr);
    const std::string digest = digestOf(text);
    if (digest.empty()) {
      std::size_t n = std::min<std::size_t>(text.size(), 80);
      while (n > 0 && n < text.size() && (static_cast<unsigned char>(text[n]) & 0xC0) == 0x80) --n;  // whole characters
      fail(kptr, "expected \"sha256:\" and 64 lowercase hex digits, got '" + text.substr(0, n) +
                     (n < text.size() ? "...'" : "'"));
    }
    desc_.assets[name] = digest;
    fs::path path;
    if (opt_.blob_path) {
      const auto stored = opt_.blob_path(digest);
      if (!stored) {
        missing.push_back(name);
        continue;
      }
      path = *stored;
      std::error_code ec;
      const auto size = fs::file_size(path, ec);
      if (ec) fail(kptr, "the stored blob " + digest + " cannot be read: " + ec.message());
      if (size > limits::kMaxAssetBytes)
        fail(kptr, "the file has " + std::to_string(size) + " bytes; the limit is " +
                       std::to_string(limits::kMaxAssetBytes), Kind::TooLarge);
      total += size;
    }
    files.emplace(std::move(name), std::move(path));
  }
  if (!missing.empty()) {
    std::string list;
    for (std::size_t i = 0; i < missing.size() && i < 10; ++i) list += (i ? ", " : "") + missing[i];
    if (missing.size() > 10) list += " and " + std::to_string(missing.size() - 10) + " more";
    const std::string message = std::to_string(missing.size()) + " of the scene's files are not stored here: " + list +
                                " (upload them with PUT /v1/blobs/{sha256})";
    throw SceneError(ptr, message, std::move(missing));
  }
  if (total > lim_.max_asset_bytes)
    fail(ptr,
         "the manifest's files have " + std::to_string(total) + " bytes in all; the limit is " +
             std::to_string(lim_.max_asset_bytes),
         Kind::TooLarge);
  files_ = std::make_unique<ManifestResolver>(std::move(files));
  files_->on_locate = opt_.on_file;
}

}  // namespace lucent::parse
