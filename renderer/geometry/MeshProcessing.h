#pragma once
// Geometry processing used by the scene's mesh modifiers (CONTRACT §2) and the `curve` shape extension.
#include <vector>

#include "renderer/core/Math.h"
#include "renderer/geometry/TriangleMesh.h"

namespace lucent {

// Loop subdivision, `levels` times: edge points 3/8-1/8, vertex points with Warren's beta, boundary
// creases (Hoppe et al. 1994); uvs carried along, normals recomputed when the input had normals.
TriangleMesh loopSubdivide(const TriangleMesh& mesh, int levels);

// Garland-Heckbert QEM edge collapse until round(keep * triangles) remain (keep in (0, 1]).
TriangleMesh simplifyQem(const TriangleMesh& mesh, float keep);

// A tube of `width` around a Bezier curve of any degree (de Casteljau), `segments` along, `sides` around.
TriangleMesh curveToMesh(const std::vector<Vec3>& controlPoints, float width, int segments, int sides = 8);

// Removes triangles with repeated indices, non-finite vertices or zero area; returns how many were dropped.
std::size_t dropDegenerateTriangles(TriangleMesh& mesh);

}  // namespace lucent
