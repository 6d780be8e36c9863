// The "assets" manifest (renderer/scene/ParseAssets.cpp, renderer/geometry/AssetResolver.cpp): every file
// a scene and its files reference resolves through the manifest to stored blobs (paths without an
// extension), sceneFiles() lists exactly those files, and bad names, absent blobs and glTF URIs that
// point anywhere else are errors at their pointers.
#include <catch2/catch.hpp>

#include <map>
#include <set>

#include "SceneTestUtil.h"
#include "renderer/geometry/AssetResolver.h"

using namespace lucent;
using lucent::test::TempDir;
using Kind = SceneError::Kind;

namespace {

namespace fs = std::filesystem;

const fs::path kGltf = lucent::test::sourceDir() / "tests" / "data" / "gltf";

// A scene folder with a glTF (+ .bin + PNG), an OBJ (+ MTL + a texture one folder up) and a document
// texture; the scene references them as `files` does.
struct SceneFolder {
  TempDir dir;
  fs::path root = dir.path() / "root";
  SceneFolder() {
    fs::create_directories(root / "models");
    fs::create_directories(root / "textures");
    for (const char* f : {"quad.gltf", "quad.bin", "quad_basecolor.png"}) fs::copy_file(kGltf / f, root / "models" / f);
    const fs::path scenes = lucent::test::scenesDir();
    fs::copy_file(scenes / "models" / "crate.obj", root / "models" / "crate.obj");
    fs::copy_file(scenes / "models" / "crate.mtl", root / "models" / "crate.mtl");
    fs::copy_file(scenes / "textures" / "wood.png", root / "textures" / "wood.png");
  }
};

std::string sceneDoc(const std::string& assets = "") {
  return R"({)" + (assets.empty() ? std::string() : "\"assets\": " + assets + ", ") + R"(
    "materials": {"grey": {"type": "diffuse"}, "wood": {"type": "diffuse", "albedo": {"file": "textures/wood.png"}}},
    "shapes": [
      {"type": "gltf", "file": "models/quad.gltf"},
      {"type": "obj", "file": "models/crate.obj", "material": "grey"},
      {"type": "sphere", "center": [0, 0, -3], "radius": 0.5, "material": "wood"}]})";
}

// A blob store: blobs/<digest>, no extension; digests made up (the parser trusts the store to verify).
struct BlobStore {
  fs::path dir;
  std::map<std::string, std::string> manifest;  // name -> digest
  std::set<std::string> absent;                 // digests blob_path does not find
  std::string add(const std::string& name, const fs::path& file) {
    char hex[65];
    std::snprintf(hex, sizeof hex, "%064zx", manifest.size() + 0xabc0);
    fs::create_directories(dir);
    fs::copy_file(file, dir / hex);
    manifest[name] = hex;
    return hex;
  }
  std::string json() const {
    std::string s = "{";
    for (const auto& [name, digest] : manifest) s += (s.size() > 1 ? ", \"" : "\"") + name + "\": \"sha256:" + digest + "\"";
    return s + "}";
  }
  ParseOptions options() const {
    ParseOptions o;
    o.blob_path = [this](std::string_view digest) -> std::optional<fs::path> {
      if (absent.count(std::string(digest)) || !fs::exists(dir / std::string(digest))) return std::nullopt;
      return dir / std::string(digest);
    };
    return o;
  }
};

SceneError parseError(const std::string& doc, const ParseOptions& o) {
  try {
    (void)parseScene(doc, o);
  } catch (const SceneError& e) {
    return e;
  }
  FAIL("no error");
  return SceneError("", "");
}

}  // namespace

TEST_CASE("assets: sceneFiles lists every file the scene and its files reference", "[scene][assets]") {
  SceneFolder f;
  const fs::path scene = f.root / "scene.json";
  std::ofstream(scene) << sceneDoc();
  std::vector<std::string> names;
  for (const SceneFile& s : sceneFiles(scene)) {
    names.push_back(s.name);
    CHECK(fs::equivalent(s.path, f.root / s.name));
  }
  // The MTL's map_Kd is "../textures/wood.png" from models/: the same file as the document's texture.
  CHECK(names == std::vector<std::string>{"models/crate.mtl", "models/crate.obj", "models/quad.bin", "models/quad.gltf",
                                          "models/quad_basecolor.png", "textures/wood.png"});
}

TEST_CASE("assets: a manifest of extensionless blobs parses to the folder's scene", "[scene][assets]") {
  SceneFolder f;
  std::ofstream(f.root / "scene.json") << sceneDoc();
  const SceneDesc fromFolder = loadSceneFile(f.root / "scene.json");
  BlobStore store{f.dir.path() / "blobs"};
  for (const SceneFile& s : sceneFiles(f.root / "scene.json")) store.add(s.name, s.path);
  const SceneDesc d = parseScene(sceneDoc(store.json()), store.options());
  REQUIRE(d.shapes.size() == fromFolder.shapes.size());
  CHECK(d.triangleCount() == fromFolder.triangleCount());
  CHECK(d.assets == store.manifest);
  REQUIRE(d.materials.size() == fromFolder.materials.size());
  std::set<std::string> textures;
  for (const MaterialDesc& m : d.materials) {
    if (m.albedo.kind != ColorDesc::Kind::Image) continue;
    textures.insert(m.albedo.name);
    CHECK(m.albedo.file.parent_path() == store.dir);  // read from the store, by the name's digest
    CHECK(m.albedo.file.filename() == store.manifest.at(m.albedo.name));
  }
  CHECK(textures == std::set<std::string>{"models/quad_basecolor.png", "textures/wood.png"});
}

TEST_CASE("assets: a file missing from the manifest is an error at the pointer that needs it", "[scene][assets]") {
  SceneFolder f;
  std::ofstream(f.root / "scene.json") << sceneDoc();
  const auto files = sceneFiles(f.root / "scene.json");
  // Each nested file left out in turn: the shape whose file needs it is at fault, with the name.
  const std::map<std::string, std::string> pointerOf = {{"models/quad.gltf", "/shapes/0/file"},
                                                        {"models/quad.bin", "/shapes/0/file"},
                                                        {"models/quad_basecolor.png", "/shapes/0/file"},
                                                        {"models/crate.obj", "/shapes/1/file"},
                                                        {"models/crate.mtl", "/shapes/1/file"}};
  for (const auto& [left, pointer] : pointerOf) {
    INFO(left);
    BlobStore store{f.dir.path() / ("blobs-" + std::to_string(std::hash<std::string>{}(left)))};
    for (const SceneFile& s : files)
      if (s.name != left) store.add(s.name, s.path);
    const SceneError e = parseError(sceneDoc(store.json()), store.options());
    CHECK(e.kind() == Kind::Invalid);
    CHECK(e.pointer() == pointer);
    CHECK_THAT(e.what(), Catch::Contains("'" + left + "' is not in the scene's assets"));
  }
}

TEST_CASE("assets: blobs not stored are one MissingAssets error naming all of them", "[scene][assets]") {
  SceneFolder f;
  std::ofstream(f.root / "scene.json") << sceneDoc();
  BlobStore store{f.dir.path() / "blobs"};
  for (const SceneFile& s : sceneFiles(f.root / "scene.json")) store.add(s.name, s.path);
  store.absent = {store.manifest.at("models/quad.bin"), store.manifest.at("textures/wood.png"),
                  store.manifest.at("models/crate.mtl")};
  const SceneError e = parseError(sceneDoc(store.json()), store.options());
  CHECK(e.kind() == Kind::MissingAssets);
  CHECK(e.pointer() == "/assets");
  CHECK(e.missing() == std::vector<std::string>{"models/crate.mtl", "models/quad.bin", "textures/wood.png"});
  CHECK_THAT(e.what(), Catch::Contains("3 of the scene's files are not stored here"));
  // Without a blob store at all, a scene with a manifest cannot be read (validated alone, it can).
  CHECK(parseError(sceneDoc(store.json()), ParseOptions{}).pointer() == "/assets");
  ParseOptions validateOnly;
  validateOnly.load_assets = false;
  CHECK(parseScene(sceneDoc(store.json()), validateOnly).assets.size() == store.manifest.size());
}

TEST_CASE("assets: bad names, digests and sizes are errors at /assets", "[scene][assets]") {
  const std::string digest = "\"sha256:" + std::string(64, 'a') + "\"";
  ParseOptions o;
  o.load_assets = false;
  for (const std::string name : {"..", "../x", "a/../b", "/x", "\\\\x", "C:x", "c:/x", "a\\u0000b", "", ".", "a\\nb"}) {
    INFO(name);
    const SceneError e = parseError("{\"assets\": {\"" + name + "\": " + digest + "}}", o);
    CHECK(e.kind() == Kind::Invalid);
    CHECK(e.pointer().rfind("/assets/", 0) == 0);
  }
  CHECK(parseError("{\"assets\": {\"x\": " + digest + "}, \"shapes\": [], \"assets\": {}}", o).kind() == Kind::Invalid);
  // "./x" is read first (keys are sorted) and is the same file as "x".
  CHECK(parseError("{\"assets\": {\"x\": " + digest + ", \"./x\": " + digest + "}}", o).pointer() == "/assets/x");
  for (const std::string& value :
       {"\"sha256:" + std::string(64, 'A') + "\"", "\"sha256:" + std::string(63, 'a') + "\"", std::string("\"md5:abc\""),
        "\"" + std::string(64, 'a') + "\"", std::string("42")}) {
    INFO(value);
    const SceneError e = parseError("{\"assets\": {\"x.png\": " + value + "}}", o);
    CHECK(e.pointer() == "/assets/x.png");
    CHECK(e.kind() == Kind::Invalid);
  }
  // A name of 1025 bytes, too many files, too many bytes.
  CHECK(parseError("{\"assets\": {\"" + std::string(1025, 'n') + "\": " + digest + "}}", o).kind() == Kind::Invalid);
  o.limits.max_asset_files = 2;
  CHECK(parseError("{\"assets\": {\"a\": " + digest + ", \"b\": " + digest + ", \"c\": " + digest + "}}", o).kind() ==
        Kind::TooLarge);
  TempDir dir;
  const fs::path blob = dir.write("blob", std::string(100, 'x'));
  ParseOptions stored;
  stored.limits.max_asset_bytes = 150;
  stored.blob_path = [&](std::string_view) -> std::optional<fs::path> { return blob; };
  const SceneError e = parseError("{\"assets\": {\"a\": " + digest + ", \"b\": " + digest + "}}", stored);
  CHECK(e.kind() == Kind::TooLarge);
  CHECK(e.pointer() == "/assets");
}

TEST_CASE("assets: glTF URIs resolve to data: and relative names only", "[scene][assets]") {
  TempDir dir;
  const fs::path root = dir.path() / "root";
  dir.write("secret.bin", std::string(48, '\0'));
  const std::string tri = R"("scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
      "bufferViews":[{"buffer":0,"byteLength":36}],"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}])";
  auto gltf = [&](const std::string& bufferUri, const std::string& imageUri = "") {
    return R"({"asset":{"version":"2.0"},)" + tri + R"(,"buffers":[{"byteLength":48,"uri":")" + bufferUri + "\"}]" +
           (imageUri.empty() ? "" : R"(,"images":[{"uri":")" + imageUri + "\"}]") + "}";
  };
  const std::string doc =
      R"({"materials": {"m": {"type": "diffuse"}}, "shapes": [{"type": "gltf", "file": "m/model.gltf", "material": "m"}]})";
  dir.write("root/m/ok.bin", std::string(48, '\0'));
  dir.write("root/m/model.gltf", gltf("ok.bin"));
  CHECK(lucent::test::parseIn(doc, root).triangleCount() == 1);
  for (const std::string bad : {"file:///etc/passwd", "http://example.com/a.bin", "HTTPS://x/a.bin", "../../secret.bin",
                                "/etc/passwd", "%2e%2e/%2e%2e/secret.bin", "C:/x.bin", "\\\\\\\\server\\\\x.bin"}) {
    for (bool asImage : {false, true}) {
      INFO(bad << (asImage ? " (image)" : " (buffer)"));
      dir.write("root/m/model.gltf", asImage ? gltf("ok.bin", bad) : gltf(bad));
      const SceneError e = parseError(doc, [&] {
        ParseOptions o;
        o.base_dir = root;
        return o;
      }());
      CHECK(e.pointer() == "/shapes/0/file");
      CHECK(e.kind() == Kind::Invalid);
    }
  }
  // A data: URI over the cap is too large, at the shape's file.
  const std::string zeros = "data:application/octet-stream;base64," + std::string(64, 'A');
  dir.write("root/m/model.gltf", gltf(zeros));
  CHECK(lucent::test::parseIn(doc, root).triangleCount() == 1);
  ParseLimits lim;
  lim.max_data_uri_bytes = 64;
  try {
    (void)lucent::test::parseIn(doc, root, true, lim);
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.kind() == Kind::TooLarge);
    CHECK(e.pointer() == "/shapes/0/file");
  }
}

TEST_CASE("assets: malformed buffer views fail before tinygltf reads them", "[scene][assets]") {
  TempDir dir;
  // An image in a buffer view past its buffer's end: tinygltf takes &buffer.data[byteOffset] of it.
  for (const std::string view : {R"({"buffer":0,"byteOffset":4096,"byteLength":4})", R"({"buffer":0,"byteLength":4096})",
                                 R"({"buffer":0,"byteOffset":18446744073709551615,"byteLength":2})",
                                 R"({"buffer":3,"byteLength":4})", R"({"buffer":0,"byteOffset":-1,"byteLength":4})"}) {
    INFO(view);
    dir.write("m.gltf", R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":4,"uri":"data:application/octet-stream;base64,AAAAAA=="}],
                "bufferViews":[)" + view + R"(],"images":[{"bufferView":0,"mimeType":"image/png"}]})");
    const SceneError e = parseError(R"({"shapes": [{"type": "gltf", "file": "m.gltf"}]})", [&] {
      ParseOptions o;
      o.base_dir = dir.path();
      return o;
    }());
    CHECK(e.pointer() == "/shapes/0/file");
    CHECK_THAT(e.what(), Catch::Contains("bufferView") || Catch::Contains("buffer "));
  }
}

TEST_CASE("assets: names join and normalize like paths inside the root", "[scene][assets]") {
  CHECK(assetName("", "a/./b//c.png") == "a/b/c.png");
  CHECK(assetName("models/car.obj", "car.mtl") == "models/car.mtl");
  CHECK(assetName("models/car.obj", "../tex/a.png") == "tex/a.png");
  CHECK(assetName("car.obj", "tex\\a.png") == "tex\\a.png");  // a literal backslash: ObjImport decides
  CHECK_THROWS_AS(assetName("models/car.obj", "../../a.png"), SceneError);
  CHECK(manifestName("./models//car.glb") == "models/car.glb");
  CHECK_THROWS_AS(manifestName("models/../car.glb"), SceneError);
}
