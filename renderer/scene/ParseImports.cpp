// The scene parser's imported shapes: OBJ and glTF files, with the lights and cameras glTF files place.
#include "renderer/scene/Parser.h"

namespace lucent::parse {

void Parser::parseImported(const Obj& o, bool gltf) {
  const std::string filePtr = o.ptr("file");
  const FileRef file = resolveFile(o.require("file"), filePtr, opt_.load_assets);
  // OBJ: "material" is required as the fallback for faces without usemtl; glTF: optional.
  int fallback = -1;
  if (const json* mat = gltf ? o.find("material") : &o.require("material"))
    fallback = lookupMaterial(*mat, o.ptr("material"));
  const MeshModifiers mods = parseModifiers(o);
  const DMat4 m = parseTransform(o.find("transform"), o.ptr("transform"));
  if (!opt_.load_assets) return;

  ImportedScene imported;
  try {
    imported = gltf ? importGltf(*files_, file.name, lim_.max_data_uri_bytes) : importObj(*files_, file.name);
  } catch (const SceneError& e) {
    // A file the model references that does not resolve (or is over a limit).
    fail(filePtr, e.what(), e.kind());
  } catch (const std::exception& e) {
    // The importers report bad files as Error, but third-party loaders may also throw std exceptions
    // (length_error, bad_alloc on absurd counts); either way the file is at fault.
    fail(filePtr, std::string("cannot import: ") + e.what());
  }
  for (std::string& w : imported.warnings) desc_.warnings.push_back({filePtr, std::move(w)});
  std::map<int, int> materialMap;  // imported index -> scene index, appended on first use
  std::size_t added = 0;
  for (auto& im : imported.meshes) {
    if (im.mesh.triangleCount() == 0) continue;
    checkImportedMesh(im.mesh, filePtr);
    ShapeDesc s;
    s.type = ShapeType::Mesh;
    s.pointer = o.ptr();
    if (im.material >= 0 && im.material < static_cast<int>(imported.materials.size())) {
      auto it = materialMap.find(im.material);
      if (it == materialMap.end())
        it = materialMap
                 .emplace(im.material,
                          importMaterial(imported.materials[std::size_t(im.material)], im.material, o.ptr(), filePtr))
                 .first;
      s.material = it->second;
    } else {
      if (fallback < 0)
        fail(o.ptr("material"), "the file has meshes without a material, so the shape needs a fallback 'material'");
      s.material = fallback;
    }
    s.mesh = std::move(im.mesh);
    finishMesh(s.mesh, mods, m, o);
    desc_.shapes.push_back(std::move(s));
    ++added;
  }
  addImportedLights(imported.lights, m, filePtr);
  if (!imported.cameras.empty()) {
    for (ImportedCamera& c : imported.cameras) {
      // The shape's transform moves the camera with the model; its scale scales the projection's
      // distances (near, far, the orthographic height), as the node's own scale does.
      const glm::dmat3 linear(m);
      c.position = glm::dvec3(m * glm::dvec4(c.position, 1.0));
      const glm::dvec3 f = linear * c.forward, u = linear * c.up;
      c.scale *= glm::length(f);
      c.forward = glm::normalize(f);
      c.up = glm::normalize(u);
    }
    gltfCameras_[o.ptr()] = std::move(imported.cameras);
  }
  if (added == 0 && imported.lights.empty() && !gltfCameras_.count(o.ptr()))
    fail(filePtr, "the file contains no triangles");
}

// KHR_lights_punctual lights of a glTF shape, in its file's world space, to scene lights: moved by the
// shape's transform, and from photometric to Lucent's radiometric units by the candela's definition
// (683 lm/W): I [W/sr] = colour x intensity [cd] / 683, E [W/m^2] = colour x intensity [lux] / 683 (so
// Blender's exporter, which writes P/(4 pi) x 683 cd for a P-watt point light, round-trips to P/(4 pi)
// W/sr). `range` is not honoured: said in a warning.
void Parser::addImportedLights(const std::vector<ImportedLight>& lights, const DMat4& m, const std::string& filePtr) {
  if (desc_.lights.size() + lights.size() > static_cast<std::size_t>(limits::kMaxLights))
    fail(filePtr, "the file's lights exceed the limit of " + std::to_string(limits::kMaxLights) + " lights",
         Kind::TooLarge);
  constexpr float kLumensPerWatt = 683.f;
  const glm::dmat3 linear(m);
  for (const ImportedLight& il : lights) {
    LightDesc l;
    const DVec3 p = DVec3(m * glm::dvec4(il.position, 1.0));
    const DVec3 d = linear * il.direction;
    if (!isFinite(Vec3(p)) || maxComponent(glm::abs(p)) > limits::kMaxCoordinate)
      fail(filePtr, il.who + ": the light's position is beyond the coordinate limit");
    if (!(glm::length(d) > 0.0) || !std::isfinite(glm::length(d)))
      fail(filePtr, il.who + ": the shape's transform collapses the light's direction");
    l.position = Vec3(p);
    l.direction = Vec3(glm::normalize(d));
    const Color value = il.intensity / kLumensPerWatt;
    if (!isFinite(value)) fail(filePtr, il.who + "/intensity: does not fit a float");
    switch (il.type) {
      case ImportedLight::Type::Point:
        l.type = LightType::Point;
        l.intensity = value;
        break;
      case ImportedLight::Type::Spot:
        l.type = LightType::Spot;
        l.intensity = value;
        l.inner_angle = float(il.inner_cone);
        l.outer_angle = std::min(float(il.outer_cone), float(glm::radians(90.0)));
        break;
      case ImportedLight::Type::Directional:
        l.type = LightType::Directional;
        l.irradiance = value;
        break;
    }
    if (il.range > 0.0 && il.type != ImportedLight::Type::Directional)
      desc_.warnings.push_back({filePtr, il.who + "/range: " + fmt(float(il.range)) +
                                             " ignored (Lucent's lights fall off as 1/d^2 with no cutoff)"});
    desc_.lights.push_back(l);
  }
}

// `"camera": {"type": "gltf", "shape": I, "camera": N}`: camera N of the glTF file of /shapes/I, as the
// first node of its default scene that uses it places it (and the shape's transform moves it).
void Parser::resolveGltfCamera(const json* shapes) {
  for (const auto& [shapePtr, cams] : gltfCameras_) {
    const bool used = gltfCamera_.given && shapePtr == "/shapes/" + std::to_string(gltfCamera_.shape);
    if (!used || cams.size() > 1)
      desc_.warnings.push_back({shapePtr + "/file", "/cameras: " + std::to_string(cams.size() - (used ? 1 : 0)) +
                                                        " camera(s) ignored (the document's camera is used; "
                                                        "{\"type\": \"gltf\", \"shape\": I, \"camera\": N} "
                                                        "selects one)"});
  }
  if (!gltfCamera_.given) return;
  const std::string& ptr = gltfCamera_.ptr;
  const std::string shapePtr = at(ptr, "shape"), camPtr = at(ptr, "camera");
  const std::int64_t si = gltfCamera_.shape;
  if (!shapes || !shapes->is_array() || si < 0 || static_cast<std::size_t>(si) >= shapes->size())
    fail(shapePtr, "shape " + std::to_string(si) + " does not exist (the scene has " +
                       std::to_string(shapes && shapes->is_array() ? shapes->size() : 0) + " shapes)");
  const json& sj = (*shapes)[static_cast<std::size_t>(si)];
  if (!(sj.is_object() && sj.contains("type") && sj["type"] == "gltf"))
    fail(shapePtr, "shape " + std::to_string(si) + " is not a gltf shape");
  if (!opt_.load_assets) return;  // the file is read where the assets are (the worker)
  const auto it = gltfCameras_.find("/shapes/" + std::to_string(si));
  const ImportedCamera* cam = nullptr;
  if (it != gltfCameras_.end())
    for (const ImportedCamera& c : it->second)
      if (c.index == gltfCamera_.camera) cam = &c;
  if (!cam) {
    std::string placed;
    if (it != gltfCameras_.end())
      for (const ImportedCamera& c : it->second) placed += (placed.empty() ? "" : ", ") + std::to_string(c.index);
    fail(camPtr, "the glTF file of /shapes/" + std::to_string(si) + " places no camera " +
                     std::to_string(gltfCamera_.camera) + " in its default scene (cameras placed by its nodes: " +
                     (placed.empty() ? "none" : placed) + ")");
  }
  CameraDesc c;  // Lucent's defaults for whatever the file leaves open
  const double filmAspect = double(desc_.film.width) / double(desc_.film.height);
  auto warn = [&](const std::string& what) { desc_.warnings.push_back({camPtr, cam->who + what}); };
  if (cam->orthographic) {
    c.type = CameraType::Orthographic;
    if (!(cam->ymag > 0.0) || !(cam->xmag > 0.0) || !std::isfinite(cam->xmag + cam->ymag))
      fail(camPtr, cam->who + ": xmag and ymag must be > 0, got " + fmt(float(cam->xmag)) + ", " + fmt(float(cam->ymag)));
    c.height = float(2.0 * cam->ymag * cam->scale);
    if (std::abs(cam->xmag / cam->ymag / filmAspect - 1.0) > 1e-3)
      warn("/orthographic: xmag / ymag = " + fmt(float(cam->xmag / cam->ymag)) + " differs from the film's aspect " +
           fmt(float(filmAspect)) + "; the film's is used with the height 2 ymag");
  } else {
    c.type = CameraType::Perspective;
    const double deg = glm::degrees(cam->yfov);
    if (!(deg > 0.0 && deg < 180.0))
      fail(camPtr, cam->who + "/perspective/yfov: must be in (0, pi) radians, got " + fmt(float(cam->yfov)));
    c.fov_y = float(deg);
    if (cam->aspect > 0.0 && std::abs(cam->aspect / filmAspect - 1.0) > 1e-3)
      warn("/perspective/aspectRatio: " + fmt(float(cam->aspect)) + " differs from the film's aspect " +
           fmt(float(filmAspect)) + "; the film's is used with the vertical field of view yfov");
  }
  if (cam->znear > 0.0) {
    c.near = float(cam->znear * cam->scale);
    c.near_given = true;
  } else if (!cam->orthographic) {
    fail(camPtr, cam->who + "/perspective/znear: must be > 0, got " + fmt(float(cam->znear)));
  }
  if (cam->zfar > 0.0) {
    c.far = float(cam->zfar * cam->scale);
    c.far_given = true;
    if (!(c.far > (c.near_given ? c.near : 0.f)))
      fail(camPtr, cam->who + ": zfar (" + fmt(float(cam->zfar)) + ") must be greater than znear (" +
                       fmt(float(cam->znear)) + ")");
  }
  if (!(c.near > 0.f) || !std::isfinite(c.near) || !(c.far > c.near) || !std::isfinite(c.far) ||
      !std::isfinite(c.height) || !(c.height > 0.f))
    fail(camPtr, cam->who + ": its near/far/height do not fit a float after the transforms");
  c.position = Vec3(cam->position);
  c.look_at = Vec3(cam->position + cam->forward);
  c.up = Vec3(cam->up);
  if (!isFinite(c.position) || maxComponent(glm::abs(DVec3(c.position))) > limits::kMaxCoordinate)
    fail(camPtr, cam->who + ": the camera's position is beyond the coordinate limit");
  if (glm::length(glm::cross(cam->forward, cam->up)) < 1e-6 || glm::length(DVec3(c.look_at) - DVec3(c.position)) <= 0.0)
    fail(camPtr, cam->who + ": its node transform makes the view and up directions parallel (or the view "
                            "direction vanishes at this position's precision)");
  desc_.camera = c;
}

}  // namespace lucent::parse
