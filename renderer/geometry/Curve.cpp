// The `curve` shape: a tube around a Bezier curve, framed with rotation-minimizing frames.
#include <cmath>
#include <string>

#include "renderer/core/Error.h"
#include "renderer/geometry/Bezier.h"
#include "renderer/geometry/Frame.h"
#include "renderer/geometry/MeshProcessing.h"

namespace lucent {

namespace {

// Any unit vector perpendicular to unit t; the result is continuous enough for a start frame.
Vec3 anyPerpendicular(const Vec3& t) { return Frame::fromNormal(t).s; }

// r with its component along unit t removed, normalized; falls back to any perpendicular when r is
// (nearly) parallel to t.
Vec3 orthonormalize(const Vec3& r, const Vec3& t) {
  const Vec3 p = r - glm::dot(r, t) * t;
  const float len = glm::length(p);
  return len > 1e-6f ? p / len : anyPerpendicular(t);
}

}  // namespace

TriangleMesh curveToMesh(const std::vector<Vec3>& cp, float width, int segments, int sides) {
  constexpr int kMaxSegments = 1 << 20, kMaxSides = 4096;
  if (cp.size() < 2) throw Error("curve: needs at least 2 control points, got " + std::to_string(cp.size()));
  for (const Vec3& p : cp)
    if (!isFinite(p)) throw Error("curve: control points must be finite");
  if (!(width > 0.f) || !std::isfinite(width)) throw Error("curve: width must be positive and finite");
  if (segments < 1 || segments > kMaxSegments)
    throw Error("curve: segments must be in [1, " + std::to_string(kMaxSegments) + "], got " + std::to_string(segments));
  if (sides < 3 || sides > kMaxSides)
    throw Error("curve: sides must be in [3, " + std::to_string(kMaxSides) + "], got " + std::to_string(sides));

  const std::size_t rings = std::size_t(segments) + 1;
  std::vector<Vec3> centre(rings), tan(rings), ref(rings);
  float extent = 0.f;
  for (const Vec3& p : cp) extent = std::max(extent, maxComponent(glm::abs(p - cp[0])));
  if (!(extent > 0.f)) throw Error("curve: all control points coincide (the curve has no length)");
  const std::vector<Vec3> hodograph = bezier::derivative(cp);  // once, not per sample
  for (std::size_t i = 0; i < rings; ++i) {
    const float t = float(i) / float(segments);
    centre[i] = bezier::evaluate(cp, t);
    const Vec3 d = bezier::evaluate(hodograph, t);
    const float len = glm::length(d);
    // Where the first derivative vanishes (repeated control points) the general routine takes the
    // limit direction from higher derivatives.
    tan[i] = len > 1e-6f * extent ? d / len : bezier::tangent(cp, t);
    if (glm::dot(tan[i], tan[i]) == 0.f) throw Error("curve: the tangent vanishes at t = " + std::to_string(t));
  }

  // Rotation-minimizing frames by double reflection (Wang, Juettler, Zheng, Liu 2008): reflect the
  // frame through the bisector plane of the chord, then through the plane that maps the reflected
  // tangent onto the next tangent. Fourth-order accurate, no twist, no Frenet flips on straight parts.
  ref[0] = anyPerpendicular(tan[0]);
  for (std::size_t i = 0; i + 1 < rings; ++i) {
    const Vec3 v1 = centre[i + 1] - centre[i];
    const float c1 = glm::dot(v1, v1);
    Vec3 r;
    if (!(c1 > 0.f)) {
      r = ref[i];  // coincident samples: the chord defines no reflection, keep the frame
    } else {
      const Vec3 rL = ref[i] - (2.f / c1) * glm::dot(v1, ref[i]) * v1;
      const Vec3 tL = tan[i] - (2.f / c1) * glm::dot(v1, tan[i]) * v1;
      const Vec3 v2 = tan[i + 1] - tL;
      const float c2 = glm::dot(v2, v2);
      r = c2 > 0.f ? rL - (2.f / c2) * glm::dot(v2, rL) * v2 : rL;
    }
    ref[i + 1] = orthonormalize(r, tan[i + 1]);  // absorbs float drift over many segments
  }

  const float radius = 0.5f * width;
  const std::size_t ringVerts = std::size_t(sides) + 1;  // seam vertex duplicated so v wraps 0..1
  TriangleMesh m;
  const std::size_t bodyVerts = rings * ringVerts;
  const std::size_t capVerts = 2 * (1 + std::size_t(sides));
  m.positions.reserve(bodyVerts + capVerts);
  m.normals.reserve(bodyVerts + capVerts);
  m.uvs.reserve(bodyVerts + capVerts);
  std::vector<float> cosT(ringVerts), sinT(ringVerts);
  for (std::size_t j = 0; j < ringVerts; ++j) {
    const float a = 2.f * kPi * float(j % std::size_t(sides)) / float(sides);
    cosT[j] = std::cos(a);
    sinT[j] = std::sin(a);
  }
  for (std::size_t i = 0; i < rings; ++i) {
    const Vec3 s = glm::cross(tan[i], ref[i]);
    for (std::size_t j = 0; j < ringVerts; ++j) {
      const Vec3 dir = cosT[j] * ref[i] + sinT[j] * s;
      m.positions.push_back(centre[i] + radius * dir);
      m.normals.push_back(dir);
      m.uvs.emplace_back(float(i) / float(segments), float(j) / float(sides));  // u along, v around
    }
  }
  m.indices.reserve(6 * std::size_t(segments) * std::size_t(sides) + 6 * std::size_t(sides));
  for (std::size_t i = 0; i + 1 < rings; ++i) {
    for (std::size_t j = 0; j < std::size_t(sides); ++j) {
      // Outward winding: (r, s, t) is right-handed, so ring-then-along is counter-clockwise outside.
      const auto a = std::uint32_t(i * ringVerts + j), b = std::uint32_t((i + 1) * ringVerts + j);
      const auto c = a + 1, d = b + 1;
      m.indices.insert(m.indices.end(), {a, c, b, c, d, b});
    }
  }
  // Flat end caps so the tube is closed (a path tracer sees no hollow ends).
  for (int end = 0; end < 2; ++end) {
    const std::size_t i = end == 0 ? 0 : rings - 1;
    const Vec3 n = end == 0 ? -tan[i] : tan[i];
    const Vec3 s = glm::cross(tan[i], ref[i]);
    const auto centreIdx = std::uint32_t(m.positions.size());
    m.positions.push_back(centre[i]);
    m.normals.push_back(n);
    m.uvs.emplace_back(0.5f, 0.5f);
    for (std::size_t j = 0; j < std::size_t(sides); ++j) {
      const Vec3 dir = cosT[j] * ref[i] + sinT[j] * s;
      m.positions.push_back(centre[i] + radius * dir);
      m.normals.push_back(n);
      m.uvs.emplace_back(0.5f + 0.5f * cosT[j], 0.5f + 0.5f * sinT[j]);
    }
    for (std::size_t j = 0; j < std::size_t(sides); ++j) {
      const auto p = centreIdx + 1 + std::uint32_t(j), q = centreIdx + 1 + std::uint32_t((j + 1) % std::size_t(sides));
      if (end == 0)
        m.indices.insert(m.indices.end(), {centreIdx, q, p});
      else
        m.indices.insert(m.indices.end(), {centreIdx, p, q});
    }
  }
  return m;
}

}  // namespace lucent
