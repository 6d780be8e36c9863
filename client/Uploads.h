#pragma once
// `lucent submit`'s uploads (CONTRACT §6): the files a scene references are hashed, the server is asked
// which blobs it lacks (POST /v1/blobs/missing), only those are sent (PUT /v1/blobs/{sha256}, streamed
// from the file), and the scene goes with its "assets" manifest. A progress bar on a terminal for
// uploads of 4 MiB and more.
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "client/RemoteClient.h"
#include "renderer/scene/SceneParser.h"

namespace lucent::cli {

struct UploadReport {
  std::size_t files = 0, uploaded = 0;  // referenced; sent (the others were on the server already)
  std::uint64_t bytes = 0, uploaded_bytes = 0;
};

// A file of the scene with its digest.
struct HashedFile {
  std::string name;
  std::filesystem::path path;
  std::string digest;
  std::uint64_t size = 0;
};

std::vector<HashedFile> hashFiles(const std::vector<SceneFile>& files);

// Sends what the server lacks of `files`; throws as fail() does (an upload's error at /assets/<name>).
UploadReport uploadMissing(Remote& r, const std::vector<HashedFile>& files);
// Sends these files whatever the server says it has (after a 424 names them).
void uploadFiles(Remote& r, const std::vector<HashedFile>& files, UploadReport& report);

// The scene text with a top-level "assets" member naming each file's digest, inserted after the opening
// brace so the rest of the document stays byte for byte as written.
std::string withAssets(const std::string& scene, const std::vector<HashedFile>& files);

// POSTs the file as the request body with this content type, streamed (with the progress bar).
httplib::Result postFile(Remote& r, const std::string& path, const std::filesystem::path& file,
                         const std::string& contentType);

// RFC 6901 token of a manifest name (for /assets/<name> pointers).
std::string pointerToken(const std::string& name);

}  // namespace lucent::cli
