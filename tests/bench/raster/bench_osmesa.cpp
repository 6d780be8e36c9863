// Mesa llvmpipe through OSMesa drawing the benchmark mesh: legacy GL vertex arrays, fixed-function
// per-vertex lighting (Gouraud), depth test, glFinish timing. MSAA through a multisampled framebuffer
// object resolved by glBlitFramebuffer (OSMesa's own buffer has no multisample visual).
// Usage: bench_osmesa TRIANGLES SIZE MSAA FRAMES  -> prints "llvmpipe_ms <median wall ms per frame> cpu_ms <median process CPU ms>".
// Threads: LP_NUM_THREADS (the caller sets it to the Lucent thread count).
// Fair settings (bench_raster runs it so): MALLOC_MMAP_THRESHOLD_=2000000000 MALLOC_TRIM_THRESHOLD_=4000000000
// MALLOC_TOP_PAD_=268435456. With glibc's defaults llvmpipe's per-frame scene/bin memory (large blocks) is
// mmapped and unmapped or trimmed back to the kernel after every frame and faulted in again the next
// one, at about 10 us a page on this VM: a cost of the VM and of the allocator's defaults, not of
// llvmpipe (Lucent keeps its buffers for the job). These settings keep the memory in the process.
#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "BenchMesh.h"

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: bench_osmesa TRIANGLES SIZE MSAA FRAMES\n");
    return 2;
  }
  const std::size_t tris = std::strtoull(argv[1], nullptr, 10);
  const int size = std::atoi(argv[2]), msaa = std::atoi(argv[3]), frames = std::max(1, std::atoi(argv[4]));
  const BenchMesh mesh = makeBenchSphere(tris);

  const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24, OSMESA_PROFILE, OSMESA_COMPAT_PROFILE, 0};
  OSMesaContext ctx = OSMesaCreateContextAttribs(attribs, nullptr);
  if (!ctx) {
    std::fprintf(stderr, "OSMesaCreateContextAttribs failed\n");
    return 1;
  }
  std::vector<unsigned char> buffer(std::size_t(size) * size * 4);
  if (!OSMesaMakeCurrent(ctx, buffer.data(), GL_UNSIGNED_BYTE, size, size)) {
    std::fprintf(stderr, "OSMesaMakeCurrent failed\n");
    return 1;
  }
  std::fprintf(stderr, "GL_RENDERER %s, GL_VERSION %s\n", glGetString(GL_RENDERER), glGetString(GL_VERSION));

  GLuint fbo = 0, rbColor = 0, rbDepth = 0;
  int gotSamples = 0;
  if (msaa > 1) {
    glGenFramebuffers(1, &fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glGenRenderbuffers(1, &rbColor);
    glBindRenderbuffer(GL_RENDERBUFFER, rbColor);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, msaa, GL_RGBA8, size, size);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, rbColor);
    glGenRenderbuffers(1, &rbDepth);
    glBindRenderbuffer(GL_RENDERBUFFER, rbDepth);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, msaa, GL_DEPTH_COMPONENT24, size, size);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, rbDepth);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
      std::fprintf(stderr, "multisampled FBO incomplete\n");
      return 1;
    }
    glGetIntegerv(GL_SAMPLES, &gotSamples);
  }

  glViewport(0, 0, size, size);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_CULL_FACE);
  glShadeModel(GL_SMOOTH);
  glMatrixMode(GL_PROJECTION);
  glLoadIdentity();
  const double n = 0.1, f = 100.0, t = n * std::tan(kBenchFov * 0.5 * 3.14159265358979 / 180.0);
  glFrustum(-t, t, -t, t, n, f);
  glMatrixMode(GL_MODELVIEW);
  glLoadIdentity();
  glTranslatef(-kBenchEye[0], -kBenchEye[1], -kBenchEye[2]);
  glEnable(GL_LIGHTING);
  glEnable(GL_LIGHT0);
  const GLfloat toLight[4] = {-kLightDir[0], -kLightDir[1], -kLightDir[2], 0.f};  // directional (w = 0)
  const GLfloat white[4] = {1, 1, 1, 1}, black[4] = {0, 0, 0, 1};
  glLightfv(GL_LIGHT0, GL_POSITION, toLight);
  glLightfv(GL_LIGHT0, GL_DIFFUSE, white);
  glLightfv(GL_LIGHT0, GL_SPECULAR, black);
  glLightModelfv(GL_LIGHT_MODEL_AMBIENT, black);
  const GLfloat kd[4] = {0.8f, 0.8f, 0.8f, 1};
  glMaterialfv(GL_FRONT_AND_BACK, GL_DIFFUSE, kd);
  glEnableClientState(GL_VERTEX_ARRAY);
  glEnableClientState(GL_NORMAL_ARRAY);
  glVertexPointer(3, GL_FLOAT, 0, mesh.positions.data());
  glNormalPointer(GL_FLOAT, 0, mesh.normals.data());
  glClearColor(0.1f, 0.1f, 0.1f, 1);

  auto cpuMs = [] {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);  // every llvmpipe thread of this process
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
  };
  std::vector<double> ms, cpu;
  for (int frame = 0; frame < frames + 1; ++frame) {
    const double c0 = cpuMs();
    const auto t0 = std::chrono::steady_clock::now();
    if (fbo) glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glDrawElements(GL_TRIANGLES, GLsizei(mesh.indices.size()), GL_UNSIGNED_INT, mesh.indices.data());
    if (fbo) {
      glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
      glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
      glBlitFramebuffer(0, 0, size, size, 0, 0, size, size, GL_COLOR_BUFFER_BIT, GL_NEAREST);
    }
    glFinish();
    const auto t1 = std::chrono::steady_clock::now();
    if (frame > 0) {  // frame 0 compiles the shaders (JIT) and touches the buffers
      ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
      cpu.push_back(cpuMs() - c0);
    }
  }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu.begin(), cpu.end());
  const GLenum err = glGetError();
  // A sanity check that something was drawn: the centre pixel is lit.
  if (fbo) glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  unsigned char px[4] = {};
  glReadPixels(size / 2, size / 2, 1, 1, GL_RGBA, GL_UNSIGNED_BYTE, px);
  std::printf("llvmpipe_ms %.3f cpu_ms %.3f triangles %zu size %d msaa %d samples %d gl_error %u centre %d\n",
              ms[ms.size() / 2], cpu[cpu.size() / 2], mesh.triangles(), size, msaa, gotSamples, err, int(px[0]));
  OSMesaDestroyContext(ctx);
  return 0;
}
