#pragma once
// Flat-array mesh adjacency shared by Loop subdivision and QEM simplification. Built in O(F) with
// counting sorts (no hash maps), so it scales to meshes of tens of millions of triangles.
#include <cstdint>
#include <vector>

#include "renderer/core/Math.h"
#include "renderer/geometry/TriangleMesh.h"

namespace lucent {

// Undirected edges of an indexed triangle list. Corner c (0..3F-1) of face c/3 starts the edge
// (indices[c], indices[next(c)]) whose id is cornerEdge[c].
struct EdgeTable {
  std::vector<std::uint32_t> edgeV0, edgeV1;  // endpoints, edgeV0 < edgeV1
  std::vector<std::uint32_t> cornerEdge;      // 3 per face
  std::vector<std::uint32_t> faceCount;       // faces using the edge: 1 boundary, 2 manifold, >2 non-manifold
  std::size_t edgeCount() const { return edgeV0.size(); }
};

// `vertexCount` bounds the indices (throws Error for an out-of-range index).
EdgeTable buildEdgeTable(const std::vector<std::uint32_t>& indices, std::size_t vertexCount);

// Maps every vertex to the smallest index with bitwise the same position, so attribute seams (a vertex
// split only because its uv or normal differs) do not cut the surface apart topologically.
std::vector<std::uint32_t> weldByPosition(const std::vector<Vec3>& positions);

// Area-weighted vertex normals. Vertices at the same position share their sums when their `hint`
// normals agree (within ~30 degrees) or when there are no hints: seams stay invisible while hard
// edges authored as split normals stay hard. Faces of zero area contribute nothing; a vertex whose
// sum vanishes gets the normal of its largest face (or +z if it has none).
std::vector<Vec3> computeVertexNormals(const std::vector<Vec3>& positions, const std::vector<std::uint32_t>& indices,
                                       const std::vector<Vec3>* hints = nullptr);

// Edge-sharing check used by the tests and by debug checks: number of edges with faceCount != 2.
std::size_t countOpenOrNonManifoldEdges(const std::vector<std::uint32_t>& indices, std::size_t vertexCount);

}  // namespace lucent
