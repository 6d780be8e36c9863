#pragma once
// Affine transforms for scene objects, independent of any file format. Composition is done in double
// precision so that long transform lists and large translations do not lose the float mantissa before
// the final (single) rounding to the mesh's float positions.
#include <array>
#include <optional>

#include <glm/mat4x4.hpp>

#include "renderer/core/Math.h"
#include "renderer/geometry/TriangleMesh.h"

namespace lucent {

using DMat4 = glm::dmat4;

// Elementary transforms (column-vector convention: p' = M * p).
DMat4 translation(const DVec3& t);
DMat4 scaling(const DVec3& s);
DMat4 rotation(const DVec3& axis, double degrees);  // right-handed about a (non-zero) axis
// A matrix written row by row (as in the scene document), converted to glm's column-major storage.
DMat4 fromRowMajor(const std::array<double, 16>& rows);

// "Apply `next` after `current`": the matrix of a transform list applied in order is
// then(...then(then(I, T1), T2)..., Tn) = Tn * ... * T2 * T1.
inline DMat4 then(const DMat4& current, const DMat4& next) { return next * current; }

// True when the bottom row is (0, 0, 0, 1) (no projective part).
bool isAffine(const DMat4& m, double tolerance = 1e-12);
// Determinant of the upper-left 3x3 (the linear part).
double linearDeterminant(const DMat4& m);

// If the linear part is a similarity (rotation or reflection times one scale factor s > 0) within a
// relative tolerance, returns s; otherwise (non-uniform scale or shear) nullopt.
std::optional<double> uniformScaleFactor(const DMat4& m, double relTolerance = 1e-5);

Vec3 transformPoint(const DMat4& m, const Vec3& p);
Vec3 transformVector(const DMat4& m, const Vec3& v);
// Normal transform: the inverse transpose of the linear part, renormalized; a zero normal stays zero.
Vec3 transformNormal(const glm::dmat3& inverseTranspose, const Vec3& n);
glm::dmat3 normalMatrix(const DMat4& m);

// Transforms positions and normals in place. When the transform mirrors (negative determinant) the
// triangle winding is reversed, so the winding-derived geometric normal keeps agreeing with the
// transformed shading normals (as pbrt does with SwapsHandedness()).
void transformMesh(TriangleMesh& mesh, const DMat4& m);

}  // namespace lucent
