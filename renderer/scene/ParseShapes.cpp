// The scene parser's shapes: meshes, spheres and curves, their transforms and modifiers, and the
// triangle budget.
#include "renderer/scene/Parser.h"

namespace lucent::parse {

void Parser::addTriangles(std::size_t n, const std::string& ptr) {
  if (n > lim_.max_triangles || triangles_ > lim_.max_triangles - n)
    fail(ptr, "the scene would have more than " + std::to_string(lim_.max_triangles) + " triangles", Kind::TooLarge);
  triangles_ += n;
}

// A flat list of coordinates, 3 per point, each finite and within the coordinate limit.
std::vector<Vec3> Parser::readPoints(const json& j, const std::string& ptr, const char* what) {
  readArray(j, ptr);
  if (j.size() % 3 != 0)
    fail(ptr, std::string(what) + " has " + std::to_string(j.size()) + " numbers, not a multiple of 3");
  if (j.size() / 3 > UINT32_MAX) fail(ptr, "too many vertices", Kind::TooLarge);
  std::vector<Vec3> out(j.size() / 3);
  for (std::size_t i = 0; i < j.size(); ++i) {
    const json& v = j[i];
    if (!v.is_number()) fail(at(ptr, i), "expected a number, got " + typeName(v));
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail(at(ptr, i), "coordinate is not finite");
    if (std::abs(d) > limits::kMaxCoordinate)
      fail(at(ptr, i), "coordinate " + fmt(d) + " exceeds the limit of " + fmt(limits::kMaxCoordinate));
    out[i / 3][static_cast<int>(i % 3)] = static_cast<float>(d);
  }
  return out;
}

DMat4 Parser::parseTransform(const json* j, const std::string& ptr) {
  DMat4 m(1.0);
  if (!j) return m;
  readArray(*j, ptr);
  for (std::size_t i = 0; i < j->size(); ++i) {
    const std::string sptr = at(ptr, i);
    Obj o((*j)[i], sptr, "transform step");
    o.allow({"translate", "scale", "rotate", "matrix"});
    if ((*j)[i].size() != 1)
      fail(sptr, "a transform step has exactly one of translate, scale, rotate, matrix (got " +
                     std::to_string((*j)[i].size()) + " fields)");
    if (const json* t = o.find("translate")) {
      const DVec3 v = readDVec3(*t, o.ptr("translate"));
      for (int k = 0; k < 3; ++k)
        if (std::abs(v[k]) > limits::kMaxCoordinate)
          fail(at(o.ptr("translate"), std::size_t(k)), "translation exceeds the coordinate limit");
      m = then(m, translation(v));
    } else if (const json* s = o.find("scale")) {
      const DVec3 v = readDVec3(*s, o.ptr("scale"));
      for (int k = 0; k < 3; ++k)
        if (v[k] == 0.0) fail(at(o.ptr("scale"), std::size_t(k)), "a scale of 0 collapses the shape");
      m = then(m, scaling(v));
    } else if (const json* r = o.find("rotate")) {
      Obj ro(*r, o.ptr("rotate"), "rotation");
      ro.allow({"axis", "degrees"});
      const DVec3 axis = readDVec3(ro.require("axis"), ro.ptr("axis"));
      if (!(glm::length(axis) > 1e-12)) fail(ro.ptr("axis"), "the rotation axis must be a non-zero vector");
      const double deg = readNumber(ro.require("degrees"), ro.ptr("degrees"));
      m = then(m, rotation(axis, deg));
    } else if (const json* mm = o.find("matrix")) {
      const std::string mp = o.ptr("matrix");
      readArray(*mm, mp);
      if (mm->size() != 16) fail(mp, "a matrix has 16 numbers (row-major), got " + std::to_string(mm->size()));
      std::array<double, 16> a{};
      for (std::size_t k = 0; k < 16; ++k) a[k] = readNumber((*mm)[k], at(mp, k));
      const DMat4 step = fromRowMajor(a);
      if (!isAffine(step)) fail(mp, "the last row of the matrix must be [0, 0, 0, 1] (no projective transforms)");
      if (!(std::abs(linearDeterminant(step)) > 1e-300)) fail(mp, "the matrix is singular (it collapses the shape)");
      m = then(m, step);
    }
  }
  const double det = linearDeterminant(m);
  if (!std::isfinite(det) || det == 0.0) fail(ptr, "the composed transform is singular or not finite");
  return m;
}

MeshModifiers Parser::parseModifiers(const Obj& o) {
  MeshModifiers mods;
  if (o.has("subdivide")) {
    const std::int64_t n = readInteger(o.require("subdivide"), o.ptr("subdivide"));
    if (n < 0) fail(o.ptr("subdivide"), "subdivide must be >= 0, got " + std::to_string(n));
    if (n > limits::kMaxSubdivide)
      fail(o.ptr("subdivide"),
           "subdivide " + std::to_string(n) + " exceeds the limit of " + std::to_string(limits::kMaxSubdivide) +
               " levels",
           Kind::TooLarge);
    mods.subdivide = static_cast<int>(n);
  }
  if (o.has("simplify")) {
    mods.simplify = readFloat(o.require("simplify"), o.ptr("simplify"));
    mods.simplifyGiven = true;
    if (!(mods.simplify > 0.f && mods.simplify <= 1.f))
      fail(o.ptr("simplify"), "simplify keeps a fraction of the triangles in (0, 1], got " + fmt(mods.simplify));
  }
  return mods;
}

// Runs the modifiers in object space (simplify first, so subdivision refines the simplified mesh and
// the intermediate never exceeds the final size), then the transform; accounts the triangles.
void Parser::finishMesh(TriangleMesh& mesh, const MeshModifiers& mods, const DMat4& m, const Obj& o) {
  try {
    if (mods.simplifyGiven && mods.simplify < 1.f) mesh = simplifyQem(mesh, mods.simplify);
  } catch (const SceneError&) {
    throw;
  } catch (const Error& e) {
    fail(o.ptr("simplify"), std::string("simplification failed: ") + e.what());
  }
  if (mods.subdivide > 0) {
    const std::size_t factor = std::size_t(1) << (2 * mods.subdivide);
    const std::size_t predicted = mesh.triangleCount() * factor;
    if (mesh.triangleCount() > lim_.max_triangles / factor || triangles_ + predicted > lim_.max_triangles)
      fail(o.ptr("subdivide"),
           "subdividing " + std::to_string(mods.subdivide) + " levels would exceed the limit of " +
               std::to_string(lim_.max_triangles) + " triangles",
           Kind::TooLarge);
    try {
      mesh = loopSubdivide(mesh, mods.subdivide);
    } catch (const SceneError&) {
      throw;
    } catch (const Error& e) {
      fail(o.ptr("subdivide"), std::string("subdivision failed: ") + e.what());
    }
  }
  addTriangles(mesh.triangleCount(), o.ptr());
  transformMesh(mesh, m);
  for (const auto& p : mesh.positions)
    if (!isFinite(p) || maxComponent(glm::abs(p)) > float(limits::kMaxCoordinate))
      fail(o.has("transform") ? o.ptr("transform") : o.ptr(),
           "the transformed shape has coordinates beyond the limit of " + fmt(limits::kMaxCoordinate));
  // An extreme (but invertible) scale can overflow the inverse transpose.
  for (const auto& n : mesh.normals)
    if (!isFinite(n))
      fail(o.has("transform") ? o.ptr("transform") : o.ptr(), "the transform makes the shape's normals non-finite");
}

// Checks a mesh coming from a file (the importer already bounds-checked indices).
void Parser::checkImportedMesh(TriangleMesh& mesh, const std::string& filePtr) {
  for (const auto& p : mesh.positions)
    if (!isFinite(p) || maxComponent(glm::abs(p)) > float(limits::kMaxCoordinate))
      fail(filePtr, "the file has a vertex with a non-finite or out-of-range coordinate");
  for (auto& n : mesh.normals) {
    if (!isFinite(n)) fail(filePtr, "the file has a non-finite normal");
    // Files do not promise unit normals. A zero one is kept zero, as in JSON meshes: the triangles
    // using it shade with their geometric normal (docs/scene-format.md).
    n = unitOrZero(n);
  }
  for (const auto& t : mesh.uvs)
    if (!std::isfinite(t.x) || !std::isfinite(t.y)) fail(filePtr, "the file has a non-finite texture coordinate");
  for (auto i : mesh.indices)
    if (i >= mesh.positions.size()) fail(filePtr, "the file has a face index out of range");
  if ((!mesh.normals.empty() && mesh.normals.size() != mesh.positions.size()) ||
      (!mesh.uvs.empty() && mesh.uvs.size() != mesh.positions.size()) ||
      (!mesh.tangents.empty() && mesh.tangents.size() != mesh.positions.size()) ||
      (!mesh.colors.empty() && mesh.colors.size() != mesh.positions.size()))
    fail(filePtr, "the file's normals, tangents, colours or texture coordinates do not match its vertices");
  // A tangent that names no direction makes its triangles take one from their uvs (shading/NormalMap.h).
  for (auto& t : mesh.tangents)
    if (!isFinite(Vec3(t))) t = Vec4(0.f, 0.f, 0.f, t.w < 0.f ? -1.f : 1.f);
}

void Parser::parseShapes(const json& j, const std::string& ptr) {
  readArray(j, ptr);
  if (j.size() > static_cast<std::size_t>(limits::kMaxShapes))
    fail(ptr, std::to_string(j.size()) + " shapes exceed the limit of " + std::to_string(limits::kMaxShapes),
         Kind::TooLarge);
  for (std::size_t i = 0; i < j.size(); ++i) parseShape(j[i], at(ptr, i));
  if (desc_.shapes.size() > static_cast<std::size_t>(limits::kMaxShapes))
    fail(ptr, "the imported files make more than " + std::to_string(limits::kMaxShapes) + " shapes", Kind::TooLarge);
}

void Parser::parseShape(const json& j, const std::string& ptr) {
  Obj o(j, ptr, "shape");
  static const std::string kTypes = "mesh, sphere, obj, gltf, curve";
  if (!j.contains("type")) fail(at(ptr, "type"), "missing required field 'type' in shape; valid types: " + kTypes);
  const std::string& type = readString(j["type"], at(ptr, "type"));
  if (type == "mesh") {
    o.allow({"type", "positions", "indices", "normals", "uvs", "material", "transform", "subdivide", "simplify"});
    parseMesh(o);
  } else if (type == "sphere") {
    o.allow({"type", "center", "radius", "material", "transform"});
    parseSphere(o);
  } else if (type == "obj" || type == "gltf") {
    o.allow({"type", "file", "material", "transform", "subdivide", "simplify"});
    parseImported(o, type == "gltf");
  } else if (type == "curve") {
    o.allow({"type", "control_points", "width", "segments", "sides", "material", "transform"});
    parseCurve(o);
  } else {
    fail(at(ptr, "type"), "unknown shape type '" + type + "'; valid: " + kTypes);
  }
}

void Parser::parseMesh(const Obj& o) {
  ShapeDesc s;
  s.type = ShapeType::Mesh;
  s.pointer = o.ptr();
  s.material = lookupMaterial(o.require("material"), o.ptr("material"));
  TriangleMesh& mesh = s.mesh;
  mesh.positions = readPoints(o.require("positions"), o.ptr("positions"), "positions");
  const std::size_t nv = mesh.positions.size();

  const json& idx = readArray(o.require("indices"), o.ptr("indices"));
  const std::string iptr = o.ptr("indices");
  if (idx.size() % 3 != 0) fail(iptr, "indices has " + std::to_string(idx.size()) + " entries, not a multiple of 3");
  if (idx.empty()) fail(iptr, "a mesh needs at least one triangle");
  if (idx.size() / 3 > lim_.max_triangles || triangles_ + idx.size() / 3 > lim_.max_triangles)
    fail(iptr, "the scene would have more than " + std::to_string(lim_.max_triangles) + " triangles", Kind::TooLarge);
  mesh.indices.resize(idx.size());
  for (std::size_t i = 0; i < idx.size(); ++i) {
    const std::int64_t k = readInteger(idx[i], at(iptr, i));
    if (k < 0 || static_cast<std::uint64_t>(k) >= nv)
      fail(at(iptr, i),
           "index " + std::to_string(k) + " is out of range: the mesh has " + std::to_string(nv) + " vertices");
    mesh.indices[i] = static_cast<std::uint32_t>(k);
  }

  if (const json* n = o.find("normals")) {
    mesh.normals = readPoints(*n, o.ptr("normals"), "normals");
    if (mesh.normals.size() != nv)
      fail(o.ptr("normals"), "normals has " + std::to_string(n->size()) + " numbers; expected 3 per vertex (" +
                                 std::to_string(3 * nv) + ")");
    // A zero-length normal is accepted and kept zero: it names no direction, so every mode shades the
    // triangles using it with their geometric normal (docs/scene-format.md). The others are renormalized.
    for (Vec3& nrm : mesh.normals) nrm = unitOrZero(nrm);
  }
  if (const json* t = o.find("uvs")) {
    const std::string tptr = o.ptr("uvs");
    readArray(*t, tptr);
    if (t->size() != 2 * nv)
      fail(tptr, "uvs has " + std::to_string(t->size()) + " numbers; expected 2 per vertex (" +
                     std::to_string(2 * nv) + ")");
    mesh.uvs.resize(nv);
    for (std::size_t i = 0; i < t->size(); ++i) {
      const float v = readFloat((*t)[i], at(tptr, i));
      mesh.uvs[i / 2][static_cast<int>(i % 2)] = v;
    }
  }
  const MeshModifiers mods = parseModifiers(o);
  const DMat4 m = parseTransform(o.find("transform"), o.ptr("transform"));
  finishMesh(mesh, mods, m, o);
  desc_.shapes.push_back(std::move(s));
}

void Parser::parseSphere(const Obj& o) {
  ShapeDesc s;
  s.type = ShapeType::Sphere;
  s.pointer = o.ptr();
  s.material = lookupMaterial(o.require("material"), o.ptr("material"));
  s.center = readVec3(o.require("center"), o.ptr("center"));
  s.radius = readFloat(o.require("radius"), o.ptr("radius"));
  // Zero is accepted (a point: skipped at build and counted in degenerate_primitives); negative is not.
  if (!(s.radius >= 0.f)) fail(o.ptr("radius"), "radius must be >= 0, got " + fmt(s.radius));
  if (s.radius > float(limits::kMaxCoordinate)) fail(o.ptr("radius"), "radius exceeds the coordinate limit");
  if (o.has("transform")) {
    const DMat4 m = parseTransform(o.find("transform"), o.ptr("transform"));
    // Spheres stay exact (not tessellated), so only similarity transforms are representable.
    const auto scale = uniformScaleFactor(m);
    if (!scale)
      fail(o.ptr("transform"),
           "a sphere's transform must scale uniformly (a non-uniform scale or shear would make "
           "an ellipsoid; use a mesh for that)");
    s.center = transformPoint(m, s.center);
    s.radius = static_cast<float>(double(s.radius) * *scale);
    if (!isFinite(s.center) || maxComponent(glm::abs(s.center)) > float(limits::kMaxCoordinate) ||
        !std::isfinite(s.radius) || !(s.radius >= 0.f) || s.radius > float(limits::kMaxCoordinate))
      fail(o.ptr("transform"), "the transformed sphere is beyond the coordinate limit");
  }
  desc_.shapes.push_back(std::move(s));
}

void Parser::parseCurve(const Obj& o) {
  ShapeDesc s;
  s.type = ShapeType::Mesh;
  s.pointer = o.ptr();
  s.material = lookupMaterial(o.require("material"), o.ptr("material"));
  const std::vector<Vec3> cps = readPoints(o.require("control_points"), o.ptr("control_points"), "control_points");
  if (cps.size() < 2) fail(o.ptr("control_points"), "a curve needs at least 2 control points");
  if (cps.size() > 64) fail(o.ptr("control_points"), "a curve has at most 64 control points (one Bezier segment)");
  const float width = readFloat(o.require("width"), o.ptr("width"));
  if (!(width > 0.f)) fail(o.ptr("width"), "width must be > 0, got " + fmt(width));
  const int segments = boundedInt(o, "segments", 32, 1, 100000, true);
  const int sides = boundedInt(o, "sides", 8, 3, 256, true);
  const DMat4 m = parseTransform(o.find("transform"), o.ptr("transform"));
  // Check the budget before building: 2 triangles per quad of the tube.
  const std::size_t predicted = std::size_t(segments) * std::size_t(sides) * 2;
  if (triangles_ + predicted > lim_.max_triangles)
    fail(o.ptr("segments"),
         "the curve would exceed the limit of " + std::to_string(lim_.max_triangles) + " triangles", Kind::TooLarge);
  try {
    s.mesh = curveToMesh(cps, width, segments, sides);
  } catch (const SceneError&) {
    throw;
  } catch (const Error& e) {
    fail(o.ptr(), std::string("cannot build the curve: ") + e.what());
  }
  finishMesh(s.mesh, MeshModifiers{}, m, o);
  desc_.shapes.push_back(std::move(s));
}

}  // namespace lucent::parse
