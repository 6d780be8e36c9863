#pragma once
// The scene parser (SceneParser.h is its interface): one Parser walks a document's DOM and builds the
// SceneDesc. Its members are defined by section: SceneParser.cpp (the document, the JSON lexer's
// limits), ParseSettings.cpp (film, camera, render), ParseFiles.cpp (file paths), ParseMaterials.cpp
// (materials, colours, imported materials), ParseShapes.cpp (meshes, spheres, curves, transforms,
// modifiers), ParseImports.cpp (OBJ/glTF shapes, their lights and cameras), ParseLights.cpp,
// ParseAssets.cpp (the "assets" manifest and the resolver every file reference goes through).
#include <memory>

#include "renderer/geometry/AssetResolver.h"
#include "renderer/scene/JsonRead.h"
#include "renderer/scene/SceneParser.h"

namespace lucent::parse {

struct MeshModifiers {
  int subdivide = 0;
  float simplify = 1.f;
  bool simplifyGiven = false;
};

class Parser {
 public:
  explicit Parser(const ParseOptions& options);
  SceneDesc parse(const json& doc);

  // --- film, camera, render ------------------------------------------------------------------------
  void parseFilm(const json& j, const std::string& ptr);
  int dimension(const Obj& o, std::string_view key, int def);
  void parseCamera(const json& j, const std::string& ptr);
  void parseRender(const json& j, const std::string& ptr, RenderSettings& r);
  int boundedInt(const Obj& o, std::string_view key, int def, int lo, int hi, bool hiIsLimit);

  // --- files and colours ---------------------------------------------------------------------------
  // A file the document or one of its files references: its logical name and where its bytes are.
  struct FileRef {
    std::string name;
    fs::path path;
  };
  void parseAssets(const json* j);
  FileRef resolveFile(const json& j, const std::string& ptr, bool mustExist);
  fs::path locate(const std::string& name, const std::string& ptr, const std::string& context);
  void countTexture(const std::string& name, const std::string& ptr);
  ColorDesc parseColor(const json& j, const std::string& ptr);

  // --- materials -----------------------------------------------------------------------------------
  void parseMaterials(const json& j, const std::string& ptr);
  MaterialDesc parseMaterial(const json& j, const std::string& ptr);
  template <class Bad> ColorDesc importTexture(const ImportedTexture& t, const std::string& filePtr, const Bad& bad);
  int importMaterial(const ImportedMaterial& im, int index, const std::string& shapePtr, const std::string& filePtr);
  int lookupMaterial(const json& j, const std::string& ptr);

  // --- geometry helpers ----------------------------------------------------------------------------
  void addTriangles(std::size_t n, const std::string& ptr);
  std::vector<Vec3> readPoints(const json& j, const std::string& ptr, const char* what);
  DMat4 parseTransform(const json* j, const std::string& ptr);
  MeshModifiers parseModifiers(const Obj& o);
  void finishMesh(TriangleMesh& mesh, const MeshModifiers& mods, const DMat4& m, const Obj& o);
  void checkImportedMesh(TriangleMesh& mesh, const std::string& filePtr);

  // --- shapes --------------------------------------------------------------------------------------
  void parseShapes(const json& j, const std::string& ptr);
  void parseShape(const json& j, const std::string& ptr);
  void parseMesh(const Obj& o);
  void parseSphere(const Obj& o);
  void parseImported(const Obj& o, bool gltf);
  void addImportedLights(const std::vector<ImportedLight>& lights, const DMat4& m, const std::string& filePtr);
  void resolveGltfCamera(const json* shapes);
  void parseCurve(const Obj& o);

  // --- lights --------------------------------------------------------------------------------------
  static Vec3 readDirection(const json& j, const std::string& ptr);
  void parseLights(const json& j, const std::string& ptr);

 private:
  struct GltfCameraRef {
    bool given = false;
    std::int64_t shape = -1, camera = 0;
    std::string ptr;
  };
  GltfCameraRef gltfCamera_;
  std::map<std::string, std::vector<ImportedCamera>> gltfCameras_;  // gltf shape pointer -> its cameras
  const ParseOptions& opt_;
  const ParseLimits& lim_;
  fs::path root_;
  std::unique_ptr<AssetResolver> files_;  // the scene's folder, or its manifest
  SceneDesc desc_;
  std::map<std::string, int> materialIndex_;
  std::set<std::string> textureFiles_;
  std::size_t triangles_ = 0;
};

}  // namespace lucent::parse
