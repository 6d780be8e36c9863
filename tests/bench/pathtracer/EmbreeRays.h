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
};

// Skips spheres (the classic Cornell box has none); throws lucent::Error if there is no triangle or
// no emissive triangle.
// cameraRays: about how many camera rays to record (whole passes over the film, at least one).
EmbreeRates measureEmbree(const SceneDesc& scene, int threads, double secondsPerKind,
                          std::int64_t cameraRays = 1'048'576);

}  // namespace lucent::bench
