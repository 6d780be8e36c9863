// Loop subdivision (Loop 1987) with Warren's vertex weights and Hoppe et al. 1994 crease rules.
//
// Topology is taken on positions welded bitwise, so a vertex duplicated only for its uv (a texture
// seam) is smoothed as one point and the seam does not open into a crack; the attribute (output)
// vertices stay split, so uvs on both sides of a seam are kept. V' = V + E and F' = 4 F per level, with
// V and E counted on the input's own indexing.
#include <string>

#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"
#include "renderer/geometry/MeshProcessing.h"
#include "renderer/geometry/MeshTopology.h"

namespace lucent {

namespace {

void validateAttributes(const TriangleMesh& m, const char* what) {
  if (!m.normals.empty() && m.normals.size() != m.positions.size())
    throw Error(std::string(what) + ": normals count differs from positions count");
  if (!m.uvs.empty() && m.uvs.size() != m.positions.size())
    throw Error(std::string(what) + ": uvs count differs from positions count");
  if (m.positions.size() >= 0xffffffffu) throw Error(std::string(what) + ": too many vertices");
}

TriangleMesh subdivideOnce(const TriangleMesh& in) {
  const std::size_t V = in.positions.size(), F = in.triangleCount();
  const std::vector<std::uint32_t>& idx = in.indices;
  const EdgeTable ea = buildEdgeTable(idx, V);  // attribute edges -> new vertices

  // Geometric topology on welded positions; skip the second table when nothing is welded.
  const std::vector<std::uint32_t> rep = weldByPosition(in.positions);
  bool welded = false;
  for (std::size_t v = 0; v < V && !welded; ++v) welded = rep[v] != v;
  std::vector<std::uint32_t> gidxStorage;
  EdgeTable egStorage;
  if (welded) {
    gidxStorage.resize(idx.size());
    for (std::size_t c = 0; c < idx.size(); ++c) gidxStorage[c] = rep[idx[c]];
    egStorage = buildEdgeTable(gidxStorage, V);
  }
  const std::vector<std::uint32_t>& gidx = welded ? gidxStorage : idx;
  const EdgeTable& eg = welded ? egStorage : ea;
  const std::size_t Eg = eg.edgeCount(), Ea = ea.edgeCount();
  const std::vector<Vec3>& P = in.positions;

  // Edge points: 3/8 (a + b) + 1/8 (c + d) for an edge with exactly two faces; every other edge
  // (boundary, non-manifold) is a crease and gets its midpoint, which keeps creases on their curve.
  std::vector<Vec3> oppSum(Eg, Vec3(0.f));
  for (std::size_t c = 0; c < gidx.size(); ++c) {
    const std::size_t f = c / 3, k = c % 3;
    oppSum[eg.cornerEdge[c]] += P[gidx[f * 3 + (k + 2) % 3]];
  }
  std::vector<Vec3> edgePoint(Eg);
  for (std::size_t e = 0; e < Eg; ++e) {
    const Vec3 &a = P[eg.edgeV0[e]], &b = P[eg.edgeV1[e]];
    edgePoint[e] = eg.faceCount[e] == 2 ? 0.375f * (a + b) + 0.125f * oppSum[e] : 0.5f * (a + b);
  }

  // Vertex points. Smooth: (1 - n beta) p + beta sum(neighbours), beta = 3/16 (n = 3) or 3/(8n)
  // (Warren). Exactly two crease edges: 3/4 p + 1/8 (both crease neighbours). Three or more crease
  // edges (a corner, or where creases meet): fixed. One crease edge (a dart): smooth rule.
  std::vector<std::uint32_t> valence(V, 0), creases(V, 0);
  std::vector<Vec3> nbrSum(V, Vec3(0.f)), creaseSum(V, Vec3(0.f));
  for (std::size_t e = 0; e < Eg; ++e) {
    const std::uint32_t a = eg.edgeV0[e], b = eg.edgeV1[e];
    if (a == b) continue;  // edge of a triangle with a repeated index: not a neighbour relation
    ++valence[a], ++valence[b];
    nbrSum[a] += P[b], nbrSum[b] += P[a];
    if (eg.faceCount[e] != 2) {
      ++creases[a], ++creases[b];
      creaseSum[a] += P[b], creaseSum[b] += P[a];
    }
  }
  std::vector<Vec3> vertexPoint(V);
  for (std::size_t v = 0; v < V; ++v) {
    if (rep[v] != v) continue;  // computed once per welded position, copied below
    const Vec3& p = P[v];
    if (creases[v] >= 3 || valence[v] == 0) {
      vertexPoint[v] = p;
    } else if (creases[v] == 2) {
      vertexPoint[v] = 0.75f * p + 0.125f * creaseSum[v];
    } else {
      const float n = float(valence[v]);
      const float beta = valence[v] == 3 ? 3.f / 16.f : 3.f / (8.f * n);
      vertexPoint[v] = (1.f - n * beta) * p + beta * nbrSum[v];
    }
  }

  // Assemble: old vertices keep their slots, edge vertices follow (V + attribute edge id).
  TriangleMesh out;
  out.positions.resize(V + Ea);
  for (std::size_t v = 0; v < V; ++v) out.positions[v] = vertexPoint[rep[v]];
  std::vector<std::uint32_t> attrToGeo(welded ? Ea : 0);
  if (welded)
    for (std::size_t c = 0; c < idx.size(); ++c) attrToGeo[ea.cornerEdge[c]] = eg.cornerEdge[c];
  for (std::size_t e = 0; e < Ea; ++e) out.positions[V + e] = edgePoint[welded ? attrToGeo[e] : e];
  if (in.hasUvs()) {
    out.uvs.resize(V + Ea);
    std::copy(in.uvs.begin(), in.uvs.end(), out.uvs.begin());
    for (std::size_t e = 0; e < Ea; ++e) out.uvs[V + e] = 0.5f * (in.uvs[ea.edgeV0[e]] + in.uvs[ea.edgeV1[e]]);
  }
  out.indices.resize(F * 12);
  for (std::size_t f = 0; f < F; ++f) {
    const std::uint32_t a = idx[3 * f], b = idx[3 * f + 1], c = idx[3 * f + 2];
    const auto mab = std::uint32_t(V + ea.cornerEdge[3 * f]);
    const auto mbc = std::uint32_t(V + ea.cornerEdge[3 * f + 1]);
    const auto mca = std::uint32_t(V + ea.cornerEdge[3 * f + 2]);
    std::uint32_t* o = out.indices.data() + 12 * f;
    // Same orientation as the parent: three corner triangles and the middle one.
    o[0] = a, o[1] = mab, o[2] = mca;
    o[3] = b, o[4] = mbc, o[5] = mab;
    o[6] = c, o[7] = mca, o[8] = mbc;
    o[9] = mab, o[10] = mbc, o[11] = mca;
  }
  return out;
}

}  // namespace

TriangleMesh loopSubdivide(const TriangleMesh& mesh, int levels) {
  if (levels < 0 || levels > limits::kMaxSubdivide)
    throw Error("subdivide: levels must be in [0, " + std::to_string(limits::kMaxSubdivide) + "], got " +
                std::to_string(levels));
  validateAttributes(mesh, "subdivide");
  if (mesh.indices.size() % 3 != 0) throw Error("subdivide: index count is not a multiple of 3");
  if (levels == 0) return mesh;
  const double faces = double(mesh.triangleCount()) * std::pow(4.0, levels);
  if (faces > double(limits::kMaxTriangles))
    throw Error("subdivide: " + std::to_string(levels) + " levels would give " + std::to_string(std::int64_t(faces)) +
                " triangles, over the limit of " + std::to_string(limits::kMaxTriangles));
  TriangleMesh cur = subdivideOnce(mesh);
  for (int l = 1; l < levels; ++l) cur = subdivideOnce(cur);
  // The limit surface is smooth: normals come from the refined geometry, never from the input's
  // (possibly faceted) normals, and are shared across seams.
  if (mesh.hasNormals()) cur.normals = computeVertexNormals(cur.positions, cur.indices);
  return cur;
}

}  // namespace lucent
