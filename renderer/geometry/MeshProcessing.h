#pragma once
// Geometry processing used by the scene's mesh modifiers (CONTRACT §2) and the `curve` shape extension.
#include <vector>

#include "renderer/core/Math.h"
#include "renderer/geometry/TriangleMesh.h"

namespace lucent {

// Loop subdivision, `levels` times: edge points 3/8-1/8, vertex points with Warren's beta, boundary
// creases (Hoppe et al. 1994); uvs carried along, normals recomputed when the input had normals.
// Per level V' = V + E, F' = 4F. Topology is taken on bitwise-welded positions, so uv seams do not crack.
// Throws Error for levels outside [0, limits::kMaxSubdivide], a result over limits::kMaxTriangles, or
// malformed input (index out of range, attribute counts differing from the position count).
TriangleMesh loopSubdivide(const TriangleMesh& mesh, int levels);

// Garland-Heckbert QEM edge collapse until round(keep * triangles) remain (keep in (0, 1]).
// A closed mesh (two faces per collapse) may end one face above an odd target; fewer collapses happen
// if no valid one is left. Boundaries are preserved; vertices sharing a position (seams) never move;
// the result is manifold where the input was. Throws Error for keep outside (0, 1] or malformed input.
TriangleMesh simplifyQem(const TriangleMesh& mesh, float keep);

// A tube of `width` around a Bezier curve of any degree (de Casteljau), `segments` along, `sides` around.
// `width` is the diameter. Rotation-minimizing frames (double reflection), outward normals, uvs (u along,
// v around), flat end caps: 2 * segments * sides + 2 * sides triangles. Throws Error for fewer than 2 or
// non-finite control points, all points coincident, width <= 0, segments < 1 or sides < 3.
TriangleMesh curveToMesh(const std::vector<Vec3>& controlPoints, float width, int segments, int sides = 8);

// Removes triangles with repeated indices, non-finite vertices or zero area; returns how many were dropped.
// Vertices beyond limits::kMaxCoordinate count as non-finite; zero area is relative to the longest edge
// (|e1 x e2| <= 1e-7 * longest^2). Vertices are kept. Throws Error for an out-of-range index.
std::size_t dropDegenerateTriangles(TriangleMesh& mesh);

}  // namespace lucent
