#include "renderer/trace/TraceScene.h"

#include "renderer/core/MemoryBudget.h"

#include <embree3/rtcore.h>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <mutex>
#include <string>
#include <vector>

#include "renderer/core/Error.h"
#include "renderer/core/Timer.h"
#include "renderer/core/Rng.h"
#include "renderer/geometry/Degenerate.h"
#include "renderer/shading/Materials.h"

namespace lucent {

Vec2 sphereUv(const Vec3& n) {
  float u = std::atan2(n.z, n.x) * kInv2Pi;
  if (u < 0.f) u += 1.f;
  const float v = std::acos(std::clamp(n.y, -1.f, 1.f)) * kInvPi;
  return {std::min(u, kOneMinusEpsilon), v};
}

Vec3 offsetRayOrigin(const Vec3& p, const Vec3& n) {
  // Constants of Wächter & Binder: below |p| = 1/32 float ulps get too small, so a fixed offset of
  // 1/65536 is used there; elsewhere 256 ulps (integer steps of the float's bit pattern).
  constexpr float kOrigin = 1.f / 32.f;
  constexpr float kFloatScale = 1.f / 65536.f;
  constexpr float kIntScale = 256.f;
  Vec3 out;
  for (int k = 0; k < 3; ++k) {
    const auto ofi = static_cast<std::int32_t>(kIntScale * n[k]);
    const auto bits = std::bit_cast<std::int32_t>(p[k]);
    const float pi = std::bit_cast<float>(bits + (p[k] < 0.f ? -ofi : ofi));
    out[k] = std::fabs(p[k]) < kOrigin ? p[k] + kFloatScale * n[k] : pi;
  }
  return out;
}

Ray spawnRay(const Hit& hit, const Vec3& dir) {
  const Vec3 n = glm::dot(hit.ng, dir) >= 0.f ? hit.ng : -hit.ng;
  Ray r;
  r.o = offsetRayOrigin(hit.p, n, hit.pError);
  r.d = dir;
  r.tmin = 0.f;
  r.tmax = kInfinity;
  return r;
}


Ray spawnShadowRay(const Hit& hit, const Vec3& dir, float dist) {
  const Vec3 n = glm::dot(hit.ng, dir) >= 0.f ? hit.ng : -hit.ng;
  const Vec3 o = offsetRayOrigin(hit.p, n, hit.pError);
  // dist is measured from hit.p; the offset origin is already dot(o - p, dir) along the way, and a ray
  // that ignored that would overshoot the target by the offset (and hit the target's own surface).
  return shadowRayFrom(o, dir, std::isfinite(dist) ? dist - glm::dot(o - hit.p, dir) : dist);
}

namespace {

struct TriData {
  std::uint32_t i0, i1, i2;
  std::uint32_t prim;  // index in the SceneDesc mesh (degenerates removed from the Embree buffer)
  Vec3 ng;             // unit geometric normal, counter-clockwise winding
  // The mesh has vertex normals and none of this triangle's is zero (a zero one, accepted input, makes
  // the whole triangle shade with its geometric normal, as in the rasterizer): decided once at build.
  bool smooth = false;
};

struct MeshData {
  const TriangleMesh* mesh = nullptr;
  std::vector<TriData> tris;
  float outwardSign = 0.f;  // closed, consistently wound mesh: +-1 turns the winding normal outward; else 0
  bool uvs = false;         // the mesh has one uv per vertex (decided once, not per hit)
  // Alpha-tested material (the filter functions' user data).
  const MaterialSet* alpha = nullptr;
  int material = 0;
  bool blend = false;
};

// Embree filter for meshes of alpha-tested materials, on closest-hit and any-hit queries alike: a
// candidate hit where the material does not cover the surface is rejected, so the ray goes on to
// what lies behind (camera and bounce rays see through a cut-out, shadow rays pass it). Blend: the
// hit is kept with probability alpha, decided by a hash of the ray and the triangle, so one ray always
// decides the same way and different rays (samples) independently.
void alphaFilter(const RTCFilterFunctionNArguments* args) {
  const auto& md = *static_cast<const MeshData*>(args->geometryUserPtr);
  const TriangleMesh& mesh = *md.mesh;
  const bool uvs = mesh.hasUvs() && mesh.uvs.size() == mesh.positions.size();
  const unsigned N = args->N;
  for (unsigned i = 0; i < N; ++i) {
    if (args->valid[i] != -1) continue;
    const TriData& t = md.tris[RTCHitN_primID(args->hit, N, i)];
    const float b1 = RTCHitN_u(args->hit, N, i), b2 = RTCHitN_v(args->hit, N, i);
    const Vec2 uv = uvs ? (1.f - b1 - b2) * mesh.uvs[t.i0] + b1 * mesh.uvs[t.i1] + b2 * mesh.uvs[t.i2] : Vec2(0.f);
    float u = 0.f;
    if (md.blend) {
      const auto bits = [](float f) { return std::uint64_t(std::bit_cast<std::uint32_t>(f)); };
      const std::uint64_t h = hashValues(bits(RTCRayN_org_x(args->ray, N, i)) | bits(RTCRayN_org_y(args->ray, N, i)) << 32,
                                         bits(RTCRayN_org_z(args->ray, N, i)) | bits(RTCRayN_dir_x(args->ray, N, i)) << 32,
                                         bits(RTCRayN_dir_y(args->ray, N, i)) | bits(RTCRayN_dir_z(args->ray, N, i)) << 32,
                                         std::uint64_t(t.prim));
      u = float(h >> 40) * 0x1p-24f;
    }
    if (!md.alpha->covered(md.material, uv, u)) args->valid[i] = 0;
  }
}

// Above this many triangles closedness is not checked (the edge list would cost 24 bytes per
// triangle); such meshes count as open, so escapes from them are not counted.
constexpr std::size_t kMaxClosedCheckTriangles = 2'000'000;

// +-1 if the kept triangles form a closed, consistently oriented 2-manifold (every directed edge once and
// its reverse once), with the sign of its volume; 0 otherwise.
float closedOutwardSign(const TriangleMesh& mesh, const std::vector<TriData>& tris) {
  if (tris.empty() || tris.size() > kMaxClosedCheckTriangles) return 0.f;
  std::vector<std::uint64_t> edges;
  edges.reserve(3 * tris.size());
  double volume = 0.0;
  for (const TriData& t : tris) {
    const std::uint32_t v[3] = {t.i0, t.i1, t.i2};
    for (int k = 0; k < 3; ++k) edges.push_back((std::uint64_t(v[k]) << 32) | v[(k + 1) % 3]);
    volume += glm::dot(glm::dvec3(mesh.positions[t.i0]),
                       glm::cross(glm::dvec3(mesh.positions[t.i1]), glm::dvec3(mesh.positions[t.i2])));
  }
  std::sort(edges.begin(), edges.end());
  for (std::size_t i = 0; i < edges.size(); ++i) {
    if (i + 1 < edges.size() && edges[i + 1] == edges[i]) return 0.f;  // a directed edge twice
    const std::uint64_t rev = (edges[i] << 32) | (edges[i] >> 32);
    if (!std::binary_search(edges.begin(), edges.end(), rev)) return 0.f;  // a boundary edge
  }
  if (!(volume != 0.0) || !std::isfinite(volume)) return 0.f;
  return volume > 0.0 ? 1.f : -1.f;
}

struct SphereData {
  Vec3 c{0.f};
  float r = 1.f;
  unsigned geomID = 0;
};

// Ray-sphere intersection robust to far-away and tangent rays ("Precision Improvements for Ray/Sphere
// Intersection", Ray Tracing Gems ch. 7): the discriminant from the distance of the closest approach
// instead of b^2 - 4ac, and the nearer root as c/q to avoid cancellation. Distances along the unit
// direction, converted back to the ray's parameter.
inline int intersectSphere(const SphereData& s, const Vec3& o, const Vec3& d, float t[2]) {
  const float dl = glm::length(d);
  if (!(dl > 0.f)) return 0;
  const Vec3 dn = d / dl;
  const Vec3 f = o - s.c;
  const float b = -glm::dot(f, dn);
  const Vec3 l = f + b * dn;
  const float ll = glm::length(l);
  const float disc = (s.r - ll) * (s.r + ll);
  if (disc < 0.f) return 0;
  const float cc = (glm::length(f) - s.r) * (glm::length(f) + s.r);
  const float q = b + std::copysign(std::sqrt(disc), b);
  float t0 = q != 0.f ? cc / q : 0.f, t1 = q;
  if (t0 > t1) std::swap(t0, t1);
  t[0] = t0 / dl;
  t[1] = t1 / dl;
  return 2;
}

void sphereBounds(const RTCBoundsFunctionArguments* args) {
  const auto& s = *static_cast<const SphereData*>(args->geometryUserPtr);
  RTCBounds* b = args->bounds_o;
  b->lower_x = s.c.x - s.r, b->lower_y = s.c.y - s.r, b->lower_z = s.c.z - s.r;
  b->upper_x = s.c.x + s.r, b->upper_y = s.c.y + s.r, b->upper_z = s.c.z + s.r;
}

// Ray i of an Embree ray packet against the sphere: the nearest root inside [tnear, tfar), with the
// ray's origin and direction (shared by the intersect and occluded callbacks).
std::optional<float> nearestSphereRoot(const SphereData& s, RTCRayN* ray, unsigned N, unsigned i, Vec3& o, Vec3& d) {
  o = Vec3(RTCRayN_org_x(ray, N, i), RTCRayN_org_y(ray, N, i), RTCRayN_org_z(ray, N, i));
  d = Vec3(RTCRayN_dir_x(ray, N, i), RTCRayN_dir_y(ray, N, i), RTCRayN_dir_z(ray, N, i));
  const float tnear = RTCRayN_tnear(ray, N, i), tfar = RTCRayN_tfar(ray, N, i);
  float t[2];
  if (!intersectSphere(s, o, d, t)) return std::nullopt;
  for (float tc : t)
    if (tc >= tnear && tc < tfar) return tc;
  return std::nullopt;
}

void sphereIntersect(const RTCIntersectFunctionNArguments* args) {
  const auto& s = *static_cast<const SphereData*>(args->geometryUserPtr);
  const unsigned N = args->N;
  RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, N);
  RTCHitN* hit = RTCRayHitN_HitN(args->rayhit, N);
  for (unsigned i = 0; i < N; ++i) {
    if (args->valid[i] != -1) continue;
    Vec3 o, d;
    const std::optional<float> tc = nearestSphereRoot(s, ray, N, i, o, d);
    if (!tc) continue;
    RTCRayN_tfar(ray, N, i) = *tc;
    const Vec3 ng = o + *tc * d - s.c;
    RTCHitN_Ng_x(hit, N, i) = ng.x;
    RTCHitN_Ng_y(hit, N, i) = ng.y;
    RTCHitN_Ng_z(hit, N, i) = ng.z;
    RTCHitN_u(hit, N, i) = 0.f;
    RTCHitN_v(hit, N, i) = 0.f;
    RTCHitN_primID(hit, N, i) = args->primID;
    RTCHitN_geomID(hit, N, i) = args->geomID;
    RTCHitN_instID(hit, N, i, 0) = args->context->instID[0];
  }
}

void sphereOccluded(const RTCOccludedFunctionNArguments* args) {
  const auto& s = *static_cast<const SphereData*>(args->geometryUserPtr);
  const unsigned N = args->N;
  for (unsigned i = 0; i < N; ++i) {
    if (args->valid[i] != -1) continue;
    Vec3 o, d;
    if (nearestSphereRoot(s, args->ray, N, i, o, d)) RTCRayN_tfar(args->ray, N, i) = -kInfinity;  // "occluded"
  }
}

// Every ray of every query passes here (4.5 per path on the Cornell box): with SSE2 the seven finite
// tests and the three direction tests are two compares of four lanes each, a third of the scalar
// version's instructions; the answer is the same. A NaN tmax fails tmin <= tmax.
inline bool validRay(const Ray& r) {
#if defined(__SSE2__)
  static_assert(sizeof(Ray) == 8 * sizeof(float) && offsetof(Ray, d) == 3 * sizeof(float) &&
                offsetof(Ray, tmin) == 6 * sizeof(float) && offsetof(Ray, tmax) == 7 * sizeof(float));
  const __m128 lo = _mm_loadu_ps(&r.o.x);  // o.x o.y o.z d.x
  const __m128 hi = _mm_loadu_ps(&r.d.y);  // d.y d.z tmin tmax
  const __m128 absMask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
  const __m128 maxFinite = _mm_set1_ps(std::numeric_limits<float>::max());
  // |x| <= FLT_MAX is false for an infinity and for a NaN.
  const int finiteLo = _mm_movemask_ps(_mm_cmple_ps(_mm_and_ps(lo, absMask), maxFinite));
  const int finiteHi = _mm_movemask_ps(_mm_cmple_ps(_mm_and_ps(hi, absMask), maxFinite)) & 7;  // not tmax
  const __m128 zero = _mm_setzero_ps();
  const int dirNonZero = (_mm_movemask_ps(_mm_cmpneq_ps(lo, zero)) & 8) | (_mm_movemask_ps(_mm_cmpneq_ps(hi, zero)) & 3);
  return finiteLo == 15 && finiteHi == 7 && r.tmin <= r.tmax && r.tmin >= 0.f && dirNonZero != 0;
#else
  return isFinite(r.o) && isFinite(r.d) && std::isfinite(r.tmin) && r.tmin <= r.tmax && r.tmin >= 0.f &&
         (r.d.x != 0.f || r.d.y != 0.f || r.d.z != 0.f);
#endif
}

}  // namespace

namespace {
std::atomic<int> gForcedPacketWidth{0};
}  // namespace

void TraceScene::forcePacketWidth(int width) {
  if (width != 0 && width != 1 && width != 4 && width != 8 && width != 16)
    throw Error("TraceScene::forcePacketWidth: width must be 0, 1, 4, 8 or 16");
  gForcedPacketWidth.store(width, std::memory_order_relaxed);
}

struct TraceScene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<MeshData> meshes;      // by shape index (empty for spheres)
  std::vector<SphereData> spheres;   // by shape index (unused for meshes)
  std::vector<int> materials;        // by shape index
  std::vector<ShapeType> types;      // by shape index
  double buildSeconds = 0;
  std::uint64_t degenerate = 0;
  std::size_t prims = 0;
  std::atomic<std::int64_t> bytes{0};
  std::atomic<std::int64_t> peakBytes{0};
  MemoryBudget* budget = nullptr;
  std::atomic<bool> overBudget{false};
  std::mutex errorMutex;
  std::string error;
  int packetWidth = 4;  // the widest ray packet the device traces natively (see intersectPacket); 1: none
  Vec3 center{0.f};
  float radius = 0.f;

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  void check(const char* what) {
    const RTCError e = rtcGetDeviceError(device);
    if (e != RTC_ERROR_NONE) {
      std::lock_guard<std::mutex> lock(errorMutex);
      throw Error(std::string("Embree ") + what + ": " + (error.empty() ? "error " + std::to_string(int(e)) : error));
    }
  }
};

TraceScene::TraceScene(const SceneDesc& desc, const MaterialSet* alpha, MemoryBudget* budget)
    : impl_(std::make_unique<Impl>()) {
  Timer timer;
  Impl& m = *impl_;
  m.budget = budget;
  m.device = rtcNewDevice(nullptr);
  if (!m.device) throw Error("Embree: cannot create device (error " + std::to_string(int(rtcGetDeviceError(nullptr))) + ")");
  rtcSetDeviceErrorFunction(
      m.device,
      [](void* user, RTCError, const char* str) {
        auto* impl = static_cast<Impl*>(user);
        std::lock_guard<std::mutex> lock(impl->errorMutex);
        impl->error = str ? str : "unknown";
      },
      impl_.get());
  rtcSetDeviceMemoryMonitorFunction(
      m.device,
      [](void* user, ssize_t bytes, bool) {
        auto* impl = static_cast<Impl*>(user);
        if (impl->budget) {
          // Refused past the job's budget: Embree cancels the build (RTC_ERROR_OUT_OF_MEMORY).
          if (bytes > 0 && !impl->budget->tryCharge(std::uint64_t(bytes))) {
            impl->overBudget = true;
            return false;
          }
          if (bytes < 0) impl->budget->release(std::uint64_t(-bytes));
        }
        const std::int64_t now = impl->bytes.fetch_add(bytes) + bytes;
        std::int64_t peak = impl->peakBytes.load();
        while (now > peak && !impl->peakBytes.compare_exchange_weak(peak, now)) {
        }
        return true;
      },
      impl_.get());

  m.packetWidth = rtcGetDeviceProperty(m.device, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) ? 16
                  : rtcGetDeviceProperty(m.device, RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED)  ? 8
                                                                                                : 4;
  if (const int forced = gForcedPacketWidth.load(std::memory_order_relaxed)) m.packetWidth = forced;
  m.scene = rtcNewScene(m.device);
  rtcSetSceneFlags(m.scene, RTC_SCENE_FLAG_ROBUST);
  const std::size_t triCount = desc.triangleCount();
  rtcSetSceneBuildQuality(m.scene, triCount < 2'000'000 ? RTC_BUILD_QUALITY_HIGH : RTC_BUILD_QUALITY_MEDIUM);

  const std::size_t n = desc.shapes.size();
  m.meshes.resize(n);
  m.spheres.resize(n);
  m.materials.resize(n);
  m.types.resize(n);
  Vec3 lo(kInfinity), hi(-kInfinity);
  for (std::size_t si = 0; si < n; ++si) {
    const ShapeDesc& shape = desc.shapes[si];
    m.materials[si] = shape.material;
    m.types[si] = shape.type;
    if (shape.type == ShapeType::Sphere) {
      SphereData& s = m.spheres[si];
      s.c = shape.center;
      s.r = shape.radius;
      s.geomID = static_cast<unsigned>(si);
      if (isDegenerateSphere(s.c, s.r)) {
        ++m.degenerate;
        continue;
      }
      lo = glm::min(lo, s.c - Vec3(s.r));
      hi = glm::max(hi, s.c + Vec3(s.r));
      RTCGeometry g = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_USER);
      rtcSetGeometryUserPrimitiveCount(g, 1);
      rtcSetGeometryUserData(g, &s);
      rtcSetGeometryBoundsFunction(g, sphereBounds, &s);
      rtcSetGeometryIntersectFunction(g, sphereIntersect);
      rtcSetGeometryOccludedFunction(g, sphereOccluded);
      rtcCommitGeometry(g);
      rtcAttachGeometryByID(m.scene, g, static_cast<unsigned>(si));
      rtcReleaseGeometry(g);
      ++m.prims;
      continue;
    }
    const TriangleMesh& mesh = shape.mesh;
    MeshData& md = m.meshes[si];
    md.mesh = &mesh;
    md.uvs = mesh.hasUvs() && mesh.uvs.size() == mesh.positions.size();
    const bool hasNormals = mesh.hasNormals() && mesh.normals.size() == mesh.positions.size();
    const std::size_t nv = mesh.positions.size();
    const std::size_t nt = mesh.triangleCount();
    if (budget) budget->charge(nt * sizeof(TriData), "the triangle records of " + shape.pointer);
    md.tris.reserve(nt);
    for (std::size_t t = 0; t < nt; ++t) {
      const std::optional<Vec3> ng = triangleNormal(mesh, t);  // the shared definition (geometry/Degenerate.h)
      if (!ng) {
        ++m.degenerate;
        continue;
      }
      const std::uint32_t a = mesh.indices[3 * t], b = mesh.indices[3 * t + 1], c = mesh.indices[3 * t + 2];
      const Vec3 &p0 = mesh.positions[a], &p1 = mesh.positions[b], &p2 = mesh.positions[c];
      const bool smooth = hasNormals && mesh.normals[a] != Vec3(0.f) && mesh.normals[b] != Vec3(0.f) &&
                          mesh.normals[c] != Vec3(0.f);
      md.tris.push_back({a, b, c, static_cast<std::uint32_t>(t), *ng, smooth});
      lo = glm::min(lo, glm::min(p0, glm::min(p1, p2)));
      hi = glm::max(hi, glm::max(p0, glm::max(p1, p2)));
    }
    if (md.tris.empty()) continue;
    md.outwardSign = closedOutwardSign(mesh, md.tris);
    const bool validMaterial = shape.material >= 0 && std::size_t(shape.material) < desc.materials.size();
    const MaterialDesc* mat = validMaterial ? &desc.materials[std::size_t(shape.material)] : nullptr;
    md.material = shape.material;
    RTCGeometry g = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
    auto* ib = static_cast<std::uint32_t*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(std::uint32_t), md.tris.size()));
    if (!vb || !ib) {
      rtcReleaseGeometry(g);
      m.check("buffer allocation");
      throw Error("Embree: buffer allocation failed");
    }
    for (std::size_t v = 0; v < nv; ++v) {
      // Unused (e.g. non-finite) vertices are referenced by no kept triangle; zero them so Embree never
      // sees a NaN even in bounds it does not use.
      const Vec3 p = isUsableVertex(mesh.positions[v]) ? mesh.positions[v] : Vec3(0.f);
      vb[3 * v] = p.x, vb[3 * v + 1] = p.y, vb[3 * v + 2] = p.z;
    }
    for (std::size_t t = 0; t < md.tris.size(); ++t) {
      ib[3 * t] = md.tris[t].i0, ib[3 * t + 1] = md.tris[t].i1, ib[3 * t + 2] = md.tris[t].i2;
    }
    if (alpha && mat && mat->isAlphaTested()) {
      // A cut-out is not closed: a ray through a hole into it and out again escaped nothing.
      md.outwardSign = 0.f;
      md.alpha = alpha;
      md.blend = mat->alpha_mode == AlphaMode::Blend;
      rtcSetGeometryUserData(g, &md);
      rtcSetGeometryIntersectFilterFunction(g, alphaFilter);
      rtcSetGeometryOccludedFilterFunction(g, alphaFilter);
    }
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(m.scene, g, static_cast<unsigned>(si));
    rtcReleaseGeometry(g);
    m.prims += md.tris.size();
  }
  const auto overBudget = [&] {
    if (m.overBudget)
      throw SceneError("", "over the memory budget: the BVH of " + std::to_string(m.prims) + " primitives needs more than the " +
                               formatBytes(budget->limit()) + " the job may use (--max-job-memory), with " +
                               formatBytes(budget->used()) + " already in use",
                       SceneError::Kind::OverMemoryBudget);
  };
  overBudget();
  m.check("geometry setup");
  rtcCommitScene(m.scene);
  overBudget();
  m.check("BVH build");
  if (lo.x <= hi.x) {
    m.center = 0.5f * (lo + hi);
    m.radius = 0.5f * glm::length(hi - lo);
  }
  m.buildSeconds = timer.seconds();
}

TraceScene::~TraceScene() = default;

// The hit record of Embree's answer (geomID, primID, u, v, tfar) for `ray`, written over h (every field);
// shared by intersect() and the packet queries, which build it in place.
void TraceScene::hitRecord(const Ray& ray, float tfar, unsigned geomID, unsigned primID, float u, float v,
                           Hit& h) const {
  const Impl& m = *impl_;
  const unsigned si = geomID;
  h.t = tfar;
  h.shape = static_cast<int>(si);
  h.material = m.materials[si];
  if (m.types[si] == ShapeType::Sphere) {
    const SphereData& s = m.spheres[si];
    Vec3 n = ray.at(h.t) - s.c;
    const float len = glm::length(n);
    n = len > 0.f ? n / len : Vec3(0, 1, 0);
    h.p = s.c + s.r * n;  // re-projected onto the surface
    // Broadcast to every coordinate: Embree's and our intersection tests mix the coordinates, so a
    // coordinate that is exact (e.g. y of a y = 0 plane) still needs an offset at the scale of the others.
    h.pError = Vec3(gammaBound(5) * (maxComponent(absComponents(s.c)) + s.r));
    h.closedOutward = n;
    h.ng = h.ns = n;
    h.uv = sphereUv(n);
    h.prim = 0;
    return;
  }
  const MeshData& md = m.meshes[si];
  const TriData& tri = md.tris[primID];
  const TriangleMesh& mesh = *md.mesh;
  const float b1 = u, b2 = v, b0 = 1.f - b1 - b2;
  h.prim = static_cast<int>(tri.prim);
  h.p = b0 * mesh.positions[tri.i0] + b1 * mesh.positions[tri.i1] + b2 * mesh.positions[tri.i2];
  // pbrt's bound for the barycentric interpolation, gamma(7) (|b0 p0| + |b1 p1| + |b2 p2|), broadcast to
  // every coordinate (as for spheres above).
  h.pError = Vec3(gammaBound(7) * maxComponent(std::fabs(b0) * absComponents(mesh.positions[tri.i0]) +
                                               std::fabs(b1) * absComponents(mesh.positions[tri.i1]) +
                                               std::fabs(b2) * absComponents(mesh.positions[tri.i2])));
  h.closedOutward = md.outwardSign * tri.ng;
  h.ng = tri.ng;
  if (tri.smooth) {
    const Vec3 ns = b0 * mesh.normals[tri.i0] + b1 * mesh.normals[tri.i1] + b2 * mesh.normals[tri.i2];
    const float len = glm::length(ns);
    // A NaN vertex normal (only from scenes built in code) falls back through the interpolation.
    if (len > 0.f && std::isfinite(len)) {
      h.ns = ns / len;
      if (glm::dot(h.ng, h.ns) < 0.f) h.ng = -h.ng;  // the normals say which side is outside
    } else {
      h.ns = h.ng;
    }
  } else {
    h.ns = h.ng;
  }
  h.uv = md.uvs ? b0 * mesh.uvs[tri.i0] + b1 * mesh.uvs[tri.i1] + b2 * mesh.uvs[tri.i2] : Vec2(0.f);
}

std::optional<Hit> TraceScene::intersect(const Ray& ray) const {
  if (!validRay(ray)) return std::nullopt;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  alignas(16) RTCRayHit rh;
  rh.ray.org_x = ray.o.x, rh.ray.org_y = ray.o.y, rh.ray.org_z = ray.o.z;
  rh.ray.dir_x = ray.d.x, rh.ray.dir_y = ray.d.y, rh.ray.dir_z = ray.d.z;
  rh.ray.tnear = ray.tmin;
  rh.ray.tfar = ray.tmax;
  rh.ray.time = 0.f;
  rh.ray.mask = 0xffffffffu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::nullopt;
  Hit h;
  hitRecord(ray, rh.ray.tfar, rh.hit.geomID, rh.hit.primID, rh.hit.u, rh.hit.v, h);
  return h;
}

namespace {

// Writes rays[0, n), n >= 1, into the first n lanes of a packet and switches the lanes past n off (valid
// 0), as well as lanes whose ray fails validRay. The packet is one of the thread's PacketBuffers: its
// constant fields (time, mask, id, flags) were set once, and a lane past n keeps the ray some earlier
// query left there (or the inert one it started with), which Embree neither reads into an active lane's
// answer nor writes. A bounce or shadow packet of a few live paths then costs its own lanes only, not
// all 16.
template <int W, typename RayW>
bool fillPacket(const Ray* rays, int n, RayW& r, int* valid) {
  int any = 0;
  int i = 0;
#if defined(__SSE2__)
  // Four rays at a time: a ray is eight floats (validRay's layout), so two 4x4 transposes give the
  // packet's lanes, and validRay's tests run on four lanes at once (the same tests, lane by lane).
  const __m128 absMask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
  const __m128 maxFinite = _mm_set1_ps(std::numeric_limits<float>::max());
  const __m128 zero = _mm_setzero_ps();
  const auto finite = [&](__m128 v) { return _mm_cmple_ps(_mm_and_ps(v, absMask), maxFinite); };
  for (; i + 4 <= n; i += 4) {
    __m128 ox = _mm_loadu_ps(&rays[i].o.x), oy = _mm_loadu_ps(&rays[i + 1].o.x), oz = _mm_loadu_ps(&rays[i + 2].o.x),
           dx = _mm_loadu_ps(&rays[i + 3].o.x);
    __m128 dy = _mm_loadu_ps(&rays[i].d.y), dz = _mm_loadu_ps(&rays[i + 1].d.y), tmin = _mm_loadu_ps(&rays[i + 2].d.y),
           tmax = _mm_loadu_ps(&rays[i + 3].d.y);
    _MM_TRANSPOSE4_PS(ox, oy, oz, dx);
    _MM_TRANSPOSE4_PS(dy, dz, tmin, tmax);
    _mm_store_ps(r.org_x + i, ox), _mm_store_ps(r.org_y + i, oy), _mm_store_ps(r.org_z + i, oz);
    _mm_store_ps(r.dir_x + i, dx), _mm_store_ps(r.dir_y + i, dy), _mm_store_ps(r.dir_z + i, dz);
    _mm_store_ps(r.tnear + i, tmin), _mm_store_ps(r.tfar + i, tmax);
    const __m128 fin = _mm_and_ps(_mm_and_ps(_mm_and_ps(finite(ox), finite(oy)), _mm_and_ps(finite(oz), finite(dx))),
                                  _mm_and_ps(_mm_and_ps(finite(dy), finite(dz)), finite(tmin)));
    const __m128 interval = _mm_and_ps(_mm_cmple_ps(tmin, tmax), _mm_cmpge_ps(tmin, zero));
    const __m128 dir = _mm_or_ps(_mm_cmpneq_ps(dx, zero), _mm_or_ps(_mm_cmpneq_ps(dy, zero), _mm_cmpneq_ps(dz, zero)));
    const __m128 on = _mm_and_ps(fin, _mm_and_ps(interval, dir));
    _mm_store_si128(reinterpret_cast<__m128i*>(valid + i), _mm_castps_si128(on));
    any |= _mm_movemask_ps(on);
  }
#endif
  for (; i < n; ++i) {
    const Ray& ray = rays[i];
    const int on = validRay(ray);
    valid[i] = -on;
    any |= on;
    r.org_x[i] = ray.o.x, r.org_y[i] = ray.o.y, r.org_z[i] = ray.o.z;
    r.dir_x[i] = ray.d.x, r.dir_y[i] = ray.d.y, r.dir_z[i] = ray.d.z;
    r.tnear[i] = ray.tmin;
    r.tfar[i] = ray.tmax;
  }
  for (int k = n; k < W; ++k) valid[k] = 0;
  return any != 0;
}

// Every field of every lane set once (an inert ray: origin 0, direction +z, empty interval), so that no
// lane ever holds an uninitialized value.
template <int W, typename RayW>
void initPacket(RayW& r) {
  for (int i = 0; i < W; ++i) {
    r.org_x[i] = r.org_y[i] = r.org_z[i] = 0.f;
    r.dir_x[i] = r.dir_y[i] = 0.f;
    r.dir_z[i] = 1.f;
    r.tnear[i] = 0.f;
    r.tfar[i] = 0.f;
    r.time[i] = 0.f;
    r.mask[i] = 0xffffffffu;
    r.id[i] = static_cast<unsigned>(i);
    r.flags[i] = 0;
  }
}

template <int W> struct PacketTypes;
template <> struct PacketTypes<4> {
  using RayHit = RTCRayHit4;
  using Ray = RTCRay4;
  static void intersect(const int* v, RTCScene s, RTCIntersectContext* c, RayHit* r) { rtcIntersect4(v, s, c, r); }
  static void occluded(const int* v, RTCScene s, RTCIntersectContext* c, Ray* r) { rtcOccluded4(v, s, c, r); }
};
template <> struct PacketTypes<8> {
  using RayHit = RTCRayHit8;
  using Ray = RTCRay8;
  static void intersect(const int* v, RTCScene s, RTCIntersectContext* c, RayHit* r) { rtcIntersect8(v, s, c, r); }
  static void occluded(const int* v, RTCScene s, RTCIntersectContext* c, Ray* r) { rtcOccluded8(v, s, c, r); }
};
template <> struct PacketTypes<16> {
  using RayHit = RTCRayHit16;
  using Ray = RTCRay16;
  static void intersect(const int* v, RTCScene s, RTCIntersectContext* c, RayHit* r) { rtcIntersect16(v, s, c, r); }
  static void occluded(const int* v, RTCScene s, RTCIntersectContext* c, Ray* r) { rtcOccluded16(v, s, c, r); }
};

// The packets a thread's queries of width W fill (see fillPacket): one for closest hits, one for
// occlusion. The queries never nest (filter functions trace nothing), so one of each per thread does.
template <int W>
struct PacketBuffers {
  alignas(64) typename PacketTypes<W>::RayHit rh;
  alignas(64) typename PacketTypes<W>::Ray r;
  PacketBuffers() {
    initPacket<W>(rh.ray);
    initPacket<W>(r);
    for (int i = 0; i < W; ++i) {
      rh.hit.Ng_x[i] = rh.hit.Ng_y[i] = rh.hit.Ng_z[i] = rh.hit.u[i] = rh.hit.v[i] = 0.f;
      rh.hit.geomID[i] = rh.hit.primID[i] = rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
    }
  }
};
template <int W>
PacketBuffers<W>& packetBuffers() {
  thread_local PacketBuffers<W> buffers;
  return buffers;
}

}  // namespace

// The packet queries run Embree's W-wide packet kernel, W the widest the device runs natively (16 with
// AVX-512, 8 with AVX2, else 4), over the rays in chunks of W. Within a chunk a lane's answer depends on
// its own ray only: the hybrid traversal finishes a lane alone with the same per-lane arithmetic (test
// packet_lanes_independent), so neither the other lanes nor their number change it. W is fixed per
// device, so every ray of a job meets the same kernel.
template <int W>
void TraceScene::intersectChunk(const Ray* rays, int n, std::optional<Hit>* hits, bool coherent) const {
  using P = PacketTypes<W>;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  if (coherent) ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  typename P::RayHit& rh = packetBuffers<W>().rh;
  alignas(64) int valid[W];
  const bool any = fillPacket<W>(rays, n, rh.ray, valid);
  for (int i = 0; i < n; ++i) {
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
  }
  if (any) P::intersect(valid, impl_->scene, &ctx, &rh);
  for (int i = 0; i < n; ++i) {
    if (valid[i] == 0 || rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) {
      hits[i].reset();
      continue;
    }
    hitRecord(rays[i], rh.ray.tfar[i], rh.hit.geomID[i], rh.hit.primID[i], rh.hit.u[i], rh.hit.v[i],
              hits[i] ? *hits[i] : hits[i].emplace());
  }
}

template <int W>
void TraceScene::occludedChunk(const Ray* rays, int n, bool* occluded) const {
  using P = PacketTypes<W>;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  typename P::Ray& r = packetBuffers<W>().r;
  alignas(64) int valid[W];
  if (fillPacket<W>(rays, n, r, valid)) P::occluded(valid, impl_->scene, &ctx, &r);
  for (int i = 0; i < n; ++i) occluded[i] = valid[i] != 0 && r.tfar[i] == -kInfinity;
}

void TraceScene::intersectPacket(const Ray* rays, int n, std::optional<Hit>* hits, bool coherent) const {
  const int w = impl_->packetWidth;
  if (w == 1) {
    for (int i = 0; i < n; ++i) hits[i] = intersect(rays[i]);
    return;
  }
  for (int b = 0; b < n; b += w) {
    const int m = std::min(w, n - b);
    if (w == 16) intersectChunk<16>(rays + b, m, hits + b, coherent);
    else if (w == 8) intersectChunk<8>(rays + b, m, hits + b, coherent);
    else intersectChunk<4>(rays + b, m, hits + b, coherent);
  }
}

void TraceScene::occludedPacket(const Ray* rays, int n, bool* occluded) const {
  const int w = impl_->packetWidth;
  if (w == 1) {
    for (int i = 0; i < n; ++i) occluded[i] = this->occluded(rays[i]);
    return;
  }
  for (int b = 0; b < n; b += w) {
    const int m = std::min(w, n - b);
    if (w == 16) occludedChunk<16>(rays + b, m, occluded + b);
    else if (w == 8) occludedChunk<8>(rays + b, m, occluded + b);
    else occludedChunk<4>(rays + b, m, occluded + b);
  }
}

bool TraceScene::occluded(const Ray& ray) const {
  if (!validRay(ray)) return false;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  alignas(16) RTCRay r;
  r.org_x = ray.o.x, r.org_y = ray.o.y, r.org_z = ray.o.z;
  r.dir_x = ray.d.x, r.dir_y = ray.d.y, r.dir_z = ray.d.z;
  r.tnear = ray.tmin;
  r.tfar = ray.tmax;
  r.time = 0.f;
  r.mask = 0xffffffffu;
  r.id = 0;
  r.flags = 0;
  rtcOccluded1(impl_->scene, &ctx, &r);
  return r.tfar == -kInfinity;
}

int TraceScene::packetWidth() const { return impl_->packetWidth; }
double TraceScene::buildSeconds() const { return impl_->buildSeconds; }
std::size_t TraceScene::memoryBytes() const { return static_cast<std::size_t>(std::max<std::int64_t>(0, impl_->peakBytes.load())); }
std::uint64_t TraceScene::degeneratePrimitives() const { return impl_->degenerate; }
std::size_t TraceScene::primitiveCount() const { return impl_->prims; }
Vec3 TraceScene::boundsCenter() const { return impl_->center; }
float TraceScene::boundsRadius() const { return impl_->radius; }

}  // namespace lucent
