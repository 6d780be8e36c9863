#include "tests/bench/pathtracer/EmbreeRays.h"

#include <embree3/rtcore.h>
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "renderer/core/Error.h"
#include "renderer/core/Rng.h"
#include "renderer/core/Timer.h"
#include "renderer/geometry/Camera.h"
#include "renderer/geometry/Frame.h"
#include "renderer/shading/Bsdf.h"
#include "tests/bench/pathtracer/CpuTime.h"

namespace lucent::bench {

namespace {

struct EmbreeScene {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<Color> albedo;  // by geomID (= shape index)
  EmbreeScene() = default;
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;
  ~EmbreeScene() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

struct EmitterTri {
  Vec3 p0, e1, e2;
  bool twoSided = false;
};

struct RaySet {
  std::vector<Ray> rays;
  // For bounce and shadow rays: the packet each belongs to, (camera packet, depth), packed as
  // packet << 8 | depth. The 16 paths of one camera packet at one depth form one packet of secondary
  // rays, as in Lucent's lockstep kernel (PathTracer::tracePacket).
  std::vector<std::uint64_t> key;
};

void check(RTCDevice device, const char* what) {
  const RTCError e = rtcGetDeviceError(device);
  if (e != RTC_ERROR_NONE) throw Error(std::string("Embree bench: ") + what + " failed (error " + std::to_string(int(e)) + ")");
}

// The same scene flags and build quality as TraceScene, so both trace the same BVH kind.
void build(const SceneDesc& desc, EmbreeScene& es, std::vector<EmitterTri>& emitters, std::vector<float>& emitterCdf) {
  es.device = rtcNewDevice(nullptr);
  if (!es.device) throw Error("Embree bench: cannot create device");
  es.scene = rtcNewScene(es.device);
  rtcSetSceneFlags(es.scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(es.scene, desc.triangleCount() < 2'000'000 ? RTC_BUILD_QUALITY_HIGH : RTC_BUILD_QUALITY_MEDIUM);
  es.albedo.assign(desc.shapes.size(), Color(0.f));
  double area = 0;
  bool any = false;
  for (std::size_t si = 0; si < desc.shapes.size(); ++si) {
    const ShapeDesc& shape = desc.shapes[si];
    if (shape.type != ShapeType::Mesh || shape.mesh.triangleCount() == 0) continue;
    const MaterialDesc& mat = desc.materials[shape.material];
    es.albedo[si] = mat.type == MaterialType::Phong ? mat.kd.value : mat.albedo.value;
    const TriangleMesh& mesh = shape.mesh;
    RTCGeometry g = rtcNewGeometry(es.device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), mesh.positions.size()));
    auto* ib = static_cast<std::uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                   3 * sizeof(std::uint32_t), mesh.triangleCount()));
    check(es.device, "buffer allocation");
    for (std::size_t v = 0; v < mesh.positions.size(); ++v)
      for (int k = 0; k < 3; ++k) vb[3 * v + k] = mesh.positions[v][k];
    std::copy(mesh.indices.begin(), mesh.indices.end(), ib);
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(es.scene, g, static_cast<unsigned>(si));
    rtcReleaseGeometry(g);
    any = true;
    if (!mat.isEmissive()) continue;
    for (std::size_t t = 0; t < mesh.triangleCount(); ++t) {
      const Vec3 p0 = mesh.positions[mesh.indices[3 * t]];
      const EmitterTri tri{p0, mesh.positions[mesh.indices[3 * t + 1]] - p0, mesh.positions[mesh.indices[3 * t + 2]] - p0,
                           mat.two_sided};
      const float a = 0.5f * glm::length(glm::cross(tri.e1, tri.e2));
      if (!(a > 0.f)) continue;
      area += a;
      emitters.push_back(tri);
      emitterCdf.push_back(float(area));
    }
  }
  if (!any) throw Error("Embree bench: the scene has no triangle mesh");
  if (emitters.empty()) throw Error("Embree bench: the scene has no emissive triangle");
  for (float& c : emitterCdf) c = float(c / area);
  emitterCdf.back() = 1.f;
  rtcCommitScene(es.scene);
  check(es.device, "BVH build");
}

void toRtc(const Ray& r, RTCRay& out) {
  out.org_x = r.o.x, out.org_y = r.o.y, out.org_z = r.o.z;
  out.dir_x = r.d.x, out.dir_y = r.d.y, out.dir_z = r.d.z;
  out.tnear = r.tmin;
  out.tfar = r.tmax;
  out.time = 0.f;
  out.mask = 0xffffffffu;
  out.id = 0;
  out.flags = 0;
}

bool intersect1(RTCScene scene, const Ray& r, RTCRayHit& rh) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  toRtc(r, rh.ray);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene, &ctx, &rh);
  return rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
}

// Records camera rays in 4x4 pixel blocks (one packet each), one jittered ray per pixel and pass; then
// walks a diffuse path from each camera hit as Lucent's path tracer does (shadow ray and bounce ray at
// every vertex below max_depth, roulette on the throughput after rr_depth bounces).
void record(const SceneDesc& desc, const EmbreeScene& es, const std::vector<EmitterTri>& emitters,
            const std::vector<float>& emitterCdf, int passes, RaySet& camera, RaySet& bounce, RaySet& shadow) {
  const int w = desc.film.width, h = desc.film.height;
  const Camera cam(desc.camera, w, h);
  Pcg32 rng(12345);
  const int maxDepth = desc.render.max_depth, rrDepth = desc.render.rr_depth;
  for (int pass = 0; pass < passes; ++pass)
    for (int by = 0; by < h; by += 4)
      for (int bx = 0; bx < w; bx += 4)
        for (int y = by; y < std::min(h, by + 4); ++y)
          for (int x = bx; x < std::min(w, bx + 4); ++x)
            camera.rays.push_back(cam.generateRay(float(x) + rng.uniform(), float(y) + rng.uniform()));
  for (std::size_t ci = 0; ci < camera.rays.size(); ++ci) {
    Ray ray = camera.rays[ci];
    const std::uint64_t group = std::uint64_t(ci / 16) << 8;
    Color beta(1.f);
    for (int depth = 0;; ++depth) {
      alignas(16) RTCRayHit rh;
      if (!intersect1(es.scene, ray, rh) || depth == maxDepth) break;
      Vec3 n = glm::normalize(Vec3(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z));
      if (glm::dot(n, ray.d) > 0.f) n = -n;
      const Vec3 p = ray.at(rh.ray.tfar);
      const Vec3 o = p + n * (1e-5f * std::max(1.f, maxComponent(glm::abs(p))));
      // Shadow ray to a point on an emitter chosen by area, when it lies above the surface.
      const std::size_t t = std::min<std::size_t>(
          std::size_t(std::upper_bound(emitterCdf.begin(), emitterCdf.end(), rng.uniform()) - emitterCdf.begin()),
          emitters.size() - 1);
      float b1 = rng.uniform(), b2 = rng.uniform();
      if (b1 + b2 > 1.f) b1 = 1.f - b1, b2 = 1.f - b2;
      const Vec3 pl = emitters[t].p0 + b1 * emitters[t].e1 + b2 * emitters[t].e2;
      const Vec3 toL = pl - o;
      const float dist = glm::length(toL);
      // The lamp emits from its front only (CONTRACT §2): Lucent casts no shadow ray to a point whose
      // back faces the surface (nor from the ceiling above the classic box's lamp).
      const bool faces = emitters[t].twoSided || glm::dot(glm::cross(emitters[t].e1, emitters[t].e2), toL) < 0.f;
      const Color albedo = es.albedo[rh.hit.geomID];
      const bool black = albedo.x == 0.f && albedo.y == 0.f && albedo.z == 0.f;  // Lucent's f = 0: no shadow ray
      if (dist > 0.f && faces && !black && glm::dot(toL, n) > 0.f) {
        Ray s;
        s.o = o;
        s.d = toL / dist;
        s.tmin = 0.f;
        s.tmax = dist * (1.f - 1e-4f);
        shadow.rays.push_back(s);
        shadow.key.push_back(group | std::uint64_t(std::min(depth, 255)));
      }
      // Cosine-weighted bounce; a diffuse surface's throughput weight is its albedo.
      beta *= albedo;
      if (black) break;  // as Lucent: a zero throughput ends the path before any roulette
      // Lucent's roulette (PathTracer.cpp): survive with min(1, sqrt(max(beta))) after rr_depth bounces.
      if (depth + 1 > rrDepth) {
        const float survive = std::sqrt(maxComponent(beta));
        if (survive < 1.f) {
          if (rng.uniform() >= survive) break;
          beta /= survive;
        }
      }
      const Vec3 local = sampleCosineHemisphere(Vec2(rng.uniform(), rng.uniform()));
      ray.o = o;
      ray.d = glm::normalize(Frame::fromNormal(n).toWorld(local));
      ray.tmin = 0.f;
      ray.tmax = kInfinity;
      bounce.rays.push_back(ray);
      bounce.key.push_back(group | std::uint64_t(std::min(depth, 255)));
    }
  }
}

// One function per kind of ray, never inlined, so that a profile (callgrind --inclusive) attributes
// Embree's instructions per kind: `bench_pathtracer --embree-only` under valgrind.
[[gnu::noinline]] void traceCamera1(RTCScene scene, const Ray* rays, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    alignas(16) RTCRayHit rh;
    intersect1(scene, rays[i], rh);
  }
}

[[gnu::noinline]] void traceBounce1(RTCScene scene, const Ray* rays, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    alignas(16) RTCRayHit rh;
    intersect1(scene, rays[i], rh);
  }
}

// Packets of 16 consecutive rays (one 4x4 pixel block each); the last one may be partial.
[[gnu::noinline]] void traceCamera16(RTCScene scene, const Ray* rays, std::size_t n) {
  for (std::size_t b = 0; b < n; b += 16) {
    alignas(64) RTCRayHit16 rh;
    alignas(64) int valid[16];
    for (std::size_t k = 0; k < 16; ++k) {
      const std::size_t i = b + k;
      valid[k] = i < n ? -1 : 0;
      const Ray& ray = rays[std::min(i, n - 1)];
      rh.ray.org_x[k] = ray.o.x, rh.ray.org_y[k] = ray.o.y, rh.ray.org_z[k] = ray.o.z;
      rh.ray.dir_x[k] = ray.d.x, rh.ray.dir_y[k] = ray.d.y, rh.ray.dir_z[k] = ray.d.z;
      rh.ray.tnear[k] = ray.tmin, rh.ray.tfar[k] = ray.tmax;
      rh.ray.time[k] = 0.f, rh.ray.mask[k] = 0xffffffffu, rh.ray.id[k] = 0, rh.ray.flags[k] = 0;
      rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.primID[k] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    rtcIntersect16(valid, scene, &ctx, &rh);
  }
}

// Secondary rays regrouped into the packets of their key (RaySet::key): up to 16 rays each, in the
// order of the camera packets. rays[] holds the packets back to back, 16 slots each; n[] their sizes.
struct PacketSet {
  std::vector<Ray> rays;
  std::vector<int> n;
};

PacketSet packets(const RaySet& set) {
  std::vector<std::size_t> order(set.rays.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return set.key[a] < set.key[b]; });
  PacketSet out;
  for (std::size_t i = 0; i < order.size();) {
    std::size_t j = i;
    while (j < order.size() && j - i < 16 && set.key[order[j]] == set.key[order[i]]) ++j;
    out.n.push_back(int(j - i));
    for (std::size_t k = 0; k < 16; ++k) out.rays.push_back(set.rays[order[std::min(i + k, j - 1)]]);
    i = j;
  }
  return out;
}

void toRtc16(const Ray* rays, int n, RTCRay16& r, int* valid) {
  for (int k = 0; k < 16; ++k) {
    const Ray& ray = rays[k];
    valid[k] = k < n ? -1 : 0;
    r.org_x[k] = ray.o.x, r.org_y[k] = ray.o.y, r.org_z[k] = ray.o.z;
    r.dir_x[k] = ray.d.x, r.dir_y[k] = ray.d.y, r.dir_z[k] = ray.d.z;
    r.tnear[k] = ray.tmin, r.tfar[k] = ray.tmax;
    r.time[k] = 0.f, r.mask[k] = 0xffffffffu, r.id[k] = 0, r.flags[k] = 0;
  }
}

// Packets of PacketSet (count = packets, not rays).
[[gnu::noinline]] void traceBounce16(RTCScene scene, const Ray* rays, const int* n, std::size_t count) {
  for (std::size_t b = 0; b < count; ++b) {
    alignas(64) RTCRayHit16 rh;
    alignas(64) int valid[16];
    toRtc16(rays + 16 * b, n[b], rh.ray, valid);
    for (int k = 0; k < 16; ++k) {
      rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.primID[k] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    rtcIntersect16(valid, scene, &ctx, &rh);
  }
}

[[gnu::noinline]] void traceShadow16(RTCScene scene, const Ray* rays, const int* n, std::size_t count) {
  for (std::size_t b = 0; b < count; ++b) {
    alignas(64) RTCRay16 r;
    alignas(64) int valid[16];
    toRtc16(rays + 16 * b, n[b], r, valid);
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    rtcOccluded16(valid, scene, &ctx, &r);
  }
}

[[gnu::noinline]] void traceShadow1(RTCScene scene, const Ray* rays, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    alignas(16) RTCRay ray;
    toRtc(rays[i], ray);
    rtcOccluded1(scene, &ctx, &ray);
  }
}

// Runs body(begin, end) over [0, n) split into `threads` contiguous chunks, repeated until `seconds`
// of wall time have passed; returns (rays per wall second, rays per CPU-second).
std::pair<double, double> timeRays(std::size_t n, int threads, double seconds,
                                   const std::function<void(std::size_t, std::size_t)>& body) {
  std::uint64_t traced = 0;
  const double cpu0 = cpuSeconds();
  Timer timer;
  do {
    std::vector<std::thread> pool;
    for (int i = 0; i < threads; ++i) {
      const std::size_t b = n * std::size_t(i) / std::size_t(threads), e = n * std::size_t(i + 1) / std::size_t(threads);
      pool.emplace_back(body, b, e);
    }
    for (std::thread& t : pool) t.join();
    traced += n;
  } while (timer.seconds() < seconds);
  const double wall = timer.seconds(), cpu = cpuSeconds() - cpu0;
  return {double(traced) / wall, double(traced) / std::max(cpu, 1e-9)};
}

}  // namespace

double EmbreeRates::mix(double camera, double bounceCount, double shadowCount, bool packets, bool cpu) const {
  const double rc = cpu ? (packets ? camera16Cpu : camera1Cpu) : (packets ? camera16 : camera1);
  const double rb = cpu ? bounceCpu : bounce, rs = cpu ? shadowCpu : shadow;
  const double t = camera / rc + bounceCount / rb + shadowCount / rs;
  return t > 0 ? (camera + bounceCount + shadowCount) / t : 0.0;
}

struct EmbreeYardstick::Impl {
  EmbreeScene es;
  std::vector<EmitterTri> emitters;
  std::vector<float> emitterCdf;
  RaySet camera, bounce, shadow;
  PacketSet bouncePackets, shadowPackets;
};

EmbreeYardstick::EmbreeYardstick(const SceneDesc& desc, std::int64_t cameraRays) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  build(desc, m.es, m.emitters, m.emitterCdf);
  // About `cameraRays` camera rays (a million by default: 16 per pixel at 256^2); fewer passes on larger
  // films keep the sets in memory bounds.
  const int passes =
      std::max(1, int(cameraRays / std::max<std::int64_t>(1, std::int64_t(desc.film.width) * desc.film.height)));
  record(desc, m.es, m.emitters, m.emitterCdf, passes, m.camera, m.bounce, m.shadow);
  m.bouncePackets = packets(m.bounce);
  m.shadowPackets = packets(m.shadow);
}

EmbreeYardstick::~EmbreeYardstick() = default;

EmbreeRates EmbreeYardstick::measure(int threads, double secondsPerKind) const {
  const Impl& m = *impl_;
  EmbreeRates r;
  r.threads = threads;
  r.cameraRays = m.camera.rays.size();
  r.bounceRays = m.bounce.rays.size();
  r.shadowRays = m.shadow.rays.size();
  const RTCScene scene = m.es.scene;
  using TraceFn = void (*)(RTCScene, const Ray*, std::size_t);
  // Threads take contiguous chunks; camera packet chunks are rounded to whole 16-ray blocks.
  const auto time = [&](const std::vector<Ray>& rays, TraceFn fn, std::size_t granule) {
    const std::size_t units = (rays.size() + granule - 1) / granule;
    return timeRays(units, threads, secondsPerKind, [&](std::size_t b, std::size_t e) {
      const std::size_t first = b * granule, last = std::min(rays.size(), e * granule);
      if (last > first) fn(scene, rays.data() + first, last - first);
    });
  };
  std::tie(r.camera1, r.camera1Cpu) = time(m.camera.rays, traceCamera1, 1);
  std::tie(r.camera16, r.camera16Cpu) = time(m.camera.rays, traceCamera16, 16);
  // timeRays counts units (packets): convert to rays.
  const double raysPerPacket = double(m.camera.rays.size()) / double((m.camera.rays.size() + 15) / 16);
  r.camera16 *= raysPerPacket;
  r.camera16Cpu *= raysPerPacket;
  std::tie(r.bounce, r.bounceCpu) = time(m.bounce.rays, traceBounce1, 1);
  std::tie(r.shadow, r.shadowCpu) = time(m.shadow.rays, traceShadow1, 1);
  // Bounce and shadow rays as packets of the 16 paths of a camera packet at one depth.
  using PacketFn = void (*)(RTCScene, const Ray*, const int*, std::size_t);
  const auto timePackets = [&](const RaySet& set, const PacketSet& ps, PacketFn fn) {
    auto [wall, cpu] = timeRays(ps.n.size(), threads, secondsPerKind, [&](std::size_t b, std::size_t e) {
      if (e > b) fn(scene, ps.rays.data() + 16 * b, ps.n.data() + b, e - b);
    });
    const double perPacket = ps.n.empty() ? 0.0 : double(set.rays.size()) / double(ps.n.size());
    return std::pair<double, double>(wall * perPacket, cpu * perPacket);
  };
  std::tie(r.bounce16, r.bounce16Cpu) = timePackets(m.bounce, m.bouncePackets, traceBounce16);
  std::tie(r.shadow16, r.shadow16Cpu) = timePackets(m.shadow, m.shadowPackets, traceShadow16);
  check(m.es.device, "tracing");
  return r;
}

double EmbreeRates::mixPackets(double camera, double bounceCount, double shadowCount, bool cpu) const {
  const double rc = cpu ? camera16Cpu : camera16, rb = cpu ? bounce16Cpu : bounce16, rs = cpu ? shadow16Cpu : shadow16;
  const double t = camera / rc + bounceCount / rb + shadowCount / rs;
  return t > 0 ? (camera + bounceCount + shadowCount) / t : 0.0;
}

EmbreeRates measureEmbree(const SceneDesc& desc, int threads, double secondsPerKind, std::int64_t cameraRays) {
  return EmbreeYardstick(desc, cameraRays).measure(threads, secondsPerKind);
}

}  // namespace lucent::bench
