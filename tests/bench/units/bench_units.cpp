// Where a farm unit's rendering CPU goes, without the farm: the Cornell box at a big size rendered on one
// thread (1) as the farm's units (tiles of --tile pixels x ranges of --range spp, range by range; each
// unit deserializes its tile's film, renders on top of it and serializes it, as a worker does through
// the spool), and (2) as `lucent render` does, in passes over the whole frame with the error estimate
// after each (pass sizes as render() picks them for a frame whose 1-spp pass takes over a second: 1 spp).
// Each mode runs alone, then as a pair (this process and a twin forked at the start render the same
// thing at once: the two-process control with the farm's own workload), round after round, so that a
// drifting host speed hits every variant alike. Thread CPU seconds, not wall time; the CPU that other
// processes used meanwhile (from /proc/stat) says how alone "alone" was.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "renderer/core/Timer.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"

using namespace lucent;

namespace {

double threadCpu() { return 1e-9 * double(threadCpuNs()); }

struct Phases {
  double render = 0, other = 0;  // other: film load/store (tiles) or the error estimate (frame)
};

Phases renderTiles(RenderSession& session, int spp, int tilePx, int rangeSpp) {
  const int w = session.scene().film.width, h = session.scene().film.height;
  const int cols = (w + tilePx - 1) / tilePx, rows = (h + tilePx - 1) / tilePx;
  std::vector<std::string> spool(std::size_t(cols * rows));
  Phases p;
  StopToken stop;
  for (int first = 0; first < spp; first += rangeSpp) {
    const int count = std::min(rangeSpp, spp - first);
    for (int t = 0; t < cols * rows; ++t) {
      const Tile r{(t % cols) * tilePx, (t / cols) * tilePx, std::min(w, (t % cols + 1) * tilePx),
                   std::min(h, (t / cols + 1) * tilePx)};
      const double c0 = threadCpu();
      Film film = first == 0 ? Film(r.x1 - r.x0, r.y1 - r.y0) : Film::deserialize(spool[std::size_t(t)]);
      const double c1 = threadCpu();
      Counters counters;
      session.renderRect(r, std::uint64_t(first), std::uint32_t(count), stop, counters, film);
      const double c2 = threadCpu();
      film.serializeInto(spool[std::size_t(t)]);
      p.render += c2 - c1;
      p.other += (c1 - c0) + (threadCpu() - c2);
    }
  }
  return p;
}

Phases renderFrame(RenderSession& session, int spp) {
  Phases p;
  StopToken stop;
  session.film().clear();
  for (int s = 0; s < spp; ++s) {
    const double c0 = threadCpu();
    Counters counters;
    session.renderSamples(std::uint64_t(s), 1, stop, counters);
    const double c1 = threadCpu();
    volatile double e = session.film().errorEstimate();
    (void)e;
    p.render += c1 - c0;
    p.other += threadCpu() - c1;
  }
  return p;
}

// Busy CPU seconds of the whole machine so far (every process; /proc/stat's first line).
double machineBusy() {
  std::ifstream f("/proc/stat");
  std::string cpu;
  long long user = 0, nice = 0, sys = 0, idle = 0, iowait = 0, irq = 0, softirq = 0, steal = 0;
  f >> cpu >> user >> nice >> sys >> idle >> iowait >> irq >> softirq >> steal;
  return double(user + nice + sys + irq + softirq) / double(sysconf(_SC_CLK_TCK));
}

// A probe of the cores themselves: eight independent multiply-add chains, which keep a core's integer
// units busy. Two of them at once cost what one does on two cores of their own; on the two hardware
// threads of one core (how a hypervisor may place a guest's two vCPUs) each runs far slower.
Phases spin(double seconds) {
  const double c0 = threadCpu();
  std::uint64_t x[8] = {1, 2, 3, 4, 5, 6, 7, 8};
  std::uint64_t n = 0;
  while (threadCpu() - c0 < seconds) {
    for (int i = 0; i < 1000000; ++i)
      for (std::uint64_t& v : x) v = v * 6364136223846793005ull + 1442695040888963407ull;
    ++n;
  }
  volatile std::uint64_t sink = x[0] ^ x[1] ^ x[2] ^ x[3] ^ x[4] ^ x[5] ^ x[6] ^ x[7];
  (void)sink;
  Phases p;
  p.render = threadCpu() - c0;
  p.other = double(n);  // millions of iterations
  return p;
}

Phases measure(RenderSession& session, char mode, int spp, int tilePx, int rangeSpp) {
  if (mode == 'a') return spin(1.0);
  return mode == 't' ? renderTiles(session, spp, tilePx, rangeSpp) : renderFrame(session, spp);
}

}  // namespace

int main(int argc, char** argv) {
  int w = 960, h = 540, spp = 16, tilePx = 256, rangeSpp = 16, rounds = 2, pair = 1;
  std::string mode = "both";
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--size") std::sscanf(v.c_str(), "%dx%d", &w, &h);
    else if (k == "--spp") spp = std::atoi(v.c_str());
    else if (k == "--tile") tilePx = std::atoi(v.c_str());
    else if (k == "--range") rangeSpp = std::atoi(v.c_str());
    else if (k == "--rounds") rounds = std::atoi(v.c_str());
    else if (k == "--mode") mode = v;
    else if (k == "--pair") pair = std::atoi(v.c_str());  // 0: alone only (under callgrind)
    else {
      std::fprintf(stderr, "unknown option %s\n", k.c_str());
      return 2;
    }
  }
  std::ifstream in(std::string(LUCENT_SOURCE_DIR) + "/scenes/cornell.json");
  std::stringstream text;
  text << in.rdbuf();
  ParseOptions po;
  po.base_dir = std::string(LUCENT_SOURCE_DIR) + "/scenes";
  auto desc = std::make_shared<SceneDesc>(parseScene(text.str(), po));
  desc->film.width = w;
  desc->film.height = h;
  desc->render.threads = 1;
  // The twin: renders what the parent asks for at the same time as the parent (a byte down one pipe,
  // its phases back up the other).
  int down[2], up[2];
  if (pipe(down) != 0 || pipe(up) != 0) return 1;
  const pid_t twin = pair ? fork() : 1;
  if (twin < 0) return 1;
  if (twin == 0) {
    RenderSession session(desc);
    char m = 0;
    while (read(down[0], &m, 1) == 1 && m != 'q') {
      const Phases p = measure(session, m, spp, tilePx, rangeSpp);
      if (write(up[1], &p, sizeof p) != sizeof p) break;
    }
    _exit(0);
  }
  RenderSession session(desc);
  const double samples = double(w) * double(h) * double(spp);
  std::printf("Cornell %dx%d, %d spp, 1 thread; tiles of %d px x ranges of %d spp vs whole-frame passes of 1 spp; "
              "CPU ns a sample, alone and as two processes at once\n",
              w, h, spp, tilePx, rangeSpp);
  // Per mode: tiles, frame passes, the core probe; the figure of merit is CPU ns a sample (a probe
  // iteration for the probe).
  const char* names[] = {"tiles", "frame", "probe"};
  const char modes[] = {'t', 'f', 'a'};
  const auto wanted = [&](int k) {
    return mode == "all" || mode == names[k] || (mode == "both" && k < 2);
  };
  const auto ns = [&](char m, const Phases& p) { return m == 'a' ? 1e3 * p.render / p.other : 1e9 * p.render / samples; };
  const auto cpu = [&](char m, const Phases& p) { return m == 'a' ? p.render : p.render + p.other; };
  const auto otherText = [&](char m, const Phases& p) {
    char buf[64];
    if (m == 'a') return std::string("a core's integer units");
    std::snprintf(buf, sizeof buf, "%s %.3f CPU-s", m == 't' ? "film load + store" : "error estimates", p.other);
    return std::string(buf);
  };
  struct Row {
    std::vector<double> alone, pair;
  } rows[3];
  for (int r = 0; r < rounds; ++r) {
    for (int k = 0; k < 3; ++k) {
      if (!wanted(k)) continue;
      const char m = modes[k];
      double b0 = machineBusy();
      const Phases a = measure(session, m, spp, tilePx, rangeSpp);
      const double othersAlone = machineBusy() - b0 - cpu(m, a);
      rows[k].alone.push_back(ns(m, a));
      if (!pair) {
        std::printf("round %d %s: alone %.1f ns (%s)\n", r + 1, names[k], ns(m, a), otherText(m, a).c_str());
        continue;
      }
      b0 = machineBusy();
      if (write(down[1], &m, 1) != 1) return 1;
      const Phases p = measure(session, m, spp, tilePx, rangeSpp);
      Phases q;
      if (read(up[0], &q, sizeof q) != sizeof q) return 1;
      const double othersPair = machineBusy() - b0 - cpu(m, p) - cpu(m, q);
      const double na = ns(m, a), np = ns(m, p), nq = ns(m, q);
      rows[k].pair.push_back(0.5 * (np + nq));
      std::printf("round %d %s: alone %.1f ns (%s; other processes %.1f CPU-s meanwhile), pair %.1f + %.1f ns "
                  "(%+.1f %%; others %.1f CPU-s)\n",
                  r + 1, names[k], na, otherText(m, a).c_str(), othersAlone, np, nq, 100.0 * (0.5 * (np + nq) / na - 1.0),
                  othersPair);
      std::fflush(stdout);
    }
  }
  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
  };
  for (int k = 0; k < 3 && pair; ++k) {
    if (rows[k].alone.empty()) continue;
    const double a = median(rows[k].alone), p = median(rows[k].pair);
    std::printf("median %s: alone %.1f ns, pair %.1f ns (%+.1f %%)\n", names[k], a, p, 100.0 * (p / a - 1.0));
  }
  if (!rows[0].alone.empty() && !rows[1].alone.empty())
    std::printf("frame passes against tiles: alone %+.1f %%", 100.0 * (median(rows[1].alone) / median(rows[0].alone) - 1.0));
  if (pair && !rows[0].alone.empty() && !rows[1].alone.empty())
    std::printf(", pair %+.1f %%", 100.0 * (median(rows[1].pair) / median(rows[0].pair) - 1.0));
  if (!rows[0].alone.empty() && !rows[1].alone.empty()) std::printf("\n");
  if (pair) {
    const char q = 'q';
    if (write(down[1], &q, 1) != 1) return 1;
    waitpid(twin, nullptr, 0);
  }
  return 0;
}
