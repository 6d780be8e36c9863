#pragma once
// Raw Embree on the path tracer's ray mix: the yardstick for Lucent's rays per second (issue 13).
// Builds the scene's triangles into an Embree scene with the same flags as TraceScene (robust, high
// build quality), records the kinds of rays a diffuse path tracer traces on it (camera rays through
// jittered pixel positions, cosine-weighted bounce rays continued with Lucent's roulette rule (survive
// with min(1, sqrt(max beta)) after rr_depth bounces; until 2026-12-20 this still used max beta, which
// ended its paths earlier than Lucent's), shadow rays towards points sampled by area on the emitters,
// only towards their emitting side and not from black surfaces, as Lucent), then times Embree alone on each kind:
// rtcIntersect1 and rtcIntersect16 (4x4 pixel packets) on camera rays, rtcIntersect1 on bounce rays,
// rtcOccluded1 on shadow rays. Recording is not timed; timing covers only the rtc calls and the loop
// that feeds them.
#include <cstdint>
#include <memory>

#include "renderer/scene/SceneDesc.h"

namespace lucent::bench {

struct EmbreeRates {
  // Rays per wall-clock second and per CPU-second (user + system of the process) for each kind.
  double camera1 = 0, camera16 = 0, bounce = 0, shadow = 0;
  double camera1Cpu = 0, camera16Cpu = 0, bounceCpu = 0, shadowCpu = 0;
  // Bounce and shadow rays as rtcIntersect16 / rtcOccluded16 packets of the 16 paths of a camera packet
  // at one depth (as Lucent's lockstep kernel traces them).
  double bounce16 = 0, shadow16 = 0, bounce16Cpu = 0, shadow16Cpu = 0;
  std::uint64_t cameraRays = 0, bounceRays = 0, shadowRays = 0;  // recorded per kind
  int threads = 1;

  // Rays per second of Embree on a mix of (camera, bounce, shadow) rays: the total over the sum of the
  // times each kind takes at its own rate. packets: camera rays as rtcIntersect16.
  double mix(double camera, double bounce, double shadow, bool packets, bool cpu) const;
  // The same with every kind as 16-packets (camera 4x4 blocks; bounce and shadow rays of a camera
  // packet's paths at one depth): Embree's best on this mix, as Lucent's lockstep kernel traces it.
  double mixPackets(double camera, double bounce, double shadow, bool cpu) const;
};

// The scene built and its rays recorded once, timed as often as asked (bench_pathtracer's rounds put
// Lucent and Embree side by side seconds apart, so both see the same load).
// Skips spheres (the classic Cornell box has none); throws lucent::Error if there is no triangle or
// no emissive triangle.
class EmbreeYardstick {
public:
  explicit EmbreeYardstick(const SceneDesc& scene, std::int64_t cameraRays = 1'048'576);
  ~EmbreeYardstick();
  EmbreeYardstick(const EmbreeYardstick&) = delete;
  EmbreeYardstick& operator=(const EmbreeYardstick&) = delete;
  EmbreeRates measure(int threads, double secondsPerKind) const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// cameraRays: about how many camera rays to record (whole passes over the film, at least one).
EmbreeRates measureEmbree(const SceneDesc& scene, int threads, double secondsPerKind,
                          std::int64_t cameraRays = 1'048'576);

}  // namespace lucent::bench
