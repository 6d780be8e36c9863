#pragma once
// A scene document's top-level "assets" manifest ({"models/car.glb": "sha256:<hex>", ...}, issue 26),
// read without materialising the rest of the document (meshes can be megabytes of numbers). For the
// layers that need the digests before or without parsing the scene: the blob store's garbage
// collection and a farm worker fetching a job's blobs. Entries that are not a name and a
// "sha256:<64 lowercase hex>" are skipped: the scene parser is the one that reports them.
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace lucent::server {

std::map<std::string, std::string> sceneManifest(std::string_view scene);  // name -> 64 hex
std::vector<std::string> sceneManifestDigests(std::string_view scene);   // distinct, sorted

}  // namespace lucent::server
