#pragma once
// The one definition of a degenerate primitive, shared by every render mode: TraceScene (path, Whitted)
// and the Rasterizer drop exactly these at build time and count each once in
// Counters::degenerate_primitives, so that all modes report the same number for the same scene. They
// are accepted input (docs/scene-format.md): skipped and counted, never an error and never a NaN.
#include <cstddef>
#include <optional>

#include "renderer/core/Math.h"
#include "renderer/geometry/TriangleMesh.h"

namespace lucent {

// A position every stage can use: finite and within limits::kMaxCoordinate in every component (beyond
// it Embree's BVH and the clip-space arithmetic lose all precision long before float overflows).
bool isUsableVertex(const Vec3& p);

// The unit geometric normal of the triangle, normalize((p1 - p0) x (p2 - p0)) (counter-clockwise
// winding), or nullopt if the triangle is degenerate: a vertex that is not usable, or a cross product
// that is zero or not finite (zero-area, collinear, repeated vertices). Computed in double, so a sliver
// whose float cross product underflows still gets its normal, and one whose double one does is dropped.
std::optional<Vec3> triangleNormal(const Vec3& p0, const Vec3& p1, const Vec3& p2);

// Triangle t of `mesh`: additionally degenerate if one of its indices is out of range or two are equal.
std::optional<Vec3> triangleNormal(const TriangleMesh& mesh, std::size_t t);
inline bool isDegenerateTriangle(const TriangleMesh& mesh, std::size_t t) { return !triangleNormal(mesh, t); }

// A vertex normal made unit length, or zero if it has no direction (zero, or a denormal whose float
// length underflows): accepted input, and every mode shades triangles using a zero normal with their
// geometric normal. Components near the float limit are normalized in double (the float length overflows).
Vec3 unitOrZero(const Vec3& n);

// A sphere whose centre is not a usable vertex or whose radius is not finite and > 0 (a zero radius is
// a point: it covers nothing, and its normal (p - c) / r is 0/0).
bool isDegenerateSphere(const Vec3& center, float radius);

}  // namespace lucent
