// Generates renderer/shading/GgxTables.cpp: the directional albedo tables of the GGX lobes that the
// microfacet BSDF's energy compensation (Kulla & Conty 2017; Turquin 2019) and layering need.
//
//   cmake --build build --target make_ggx_tables && build/bin/make_ggx_tables renderer/shading/GgxTables.cpp
//
// The tables are checked in (a build does not run this: it takes about a minute on two cores). This
// program is its own implementation of the lobes, in double precision, written from the papers and the
// glTF 2.0 spec rather than from Bsdf.cpp, so tests/shading/ggx_tables_test.cpp comparing the two is a
// real cross-check:
//   - GGX (Trowbridge-Reitz) D with alpha = max(roughness^2, 1e-3) (roughness 0: the smooth limit),
//     Smith's separable masking G = G1(wo) G1(wi), G1(w) = 2 cos / (cos + sqrt(cos^2 + alpha^2 sin^2))
//     (glTF 2.0 appendix B).
//   - Integrals over the visible-normal distribution of wo (Heitz 2018): with h ~ VNDF(wo) and wi the
//     reflection (or refraction) of wo about h, f cos / pdf = F G1(wi), so each albedo is the mean of
//     F G1(wi) over h (0 where wi leaves on the wrong side). A midpoint rule on an S x S grid of the
//     sampling square (u1, u2), S = 512 (256 for the glass table): the integrand is bounded and piecewise smooth.
//
// Tables (index order as declared in GgxTables.h):
//   E [r][mu]    albedo of the single-scattering lobe with F = 1
//   Ew[r][mu]    the same with F = (1 - wo.h)^5 (Schlick's weight), so that a Schlick lobe with F0, F90
//                reflects F0 E + (F90 - F0) Ew (the split-sum scale and bias of Karis 2013)
//   Eavg[r], EwAvg[r]  2 int_0^1 E(mu) mu dmu of the piecewise-linear interpolant of each row, so that a
//                compensation lobe built from the interpolated table integrates exactly to what it says
//   Ed[r][mu][z] the same with F = the shape of the exact dielectric Fresnel term at relative ior eta,
//                (Fr(wo.h, eta) - Fr(1, eta)) / (1 - Fr(1, eta)), which rises from 0 at normal incidence
//                to 1 at grazing as Schlick's weight does but follows the interface's true curve (at eta
//                1.5 it is 0.051 at 60 degrees where Schlick's is 0.031): an opaque dielectric with F0, F90
//                (KHR_materials_ior and _specular) reflects F0 E + (F90 - F0) Ed. z = |eta - 1| / (eta + 1)
//                on [0, kGlassZMax] (kGlassZNodes nodes, innermost: one lookup reads neighbouring z together)
//   EdAvg[z][r]  the rows' cosine averages as Eavg's
//   FdAvg[z]     2 int w mu dmu of the shape itself (the smooth interface's average, Kulla-Conty's Favg)
//   Glass[side][z][r][mu]  albedo (reflection plus transmission, without the 1/eta^2 of radiance) of a
//                rough dielectric interface with the exact Fresnel term, for light arriving from outside
//                (side 0, relative ior eta > 1) or inside (side 1, 1/eta); z = sqrt(F0) =
//                |eta - 1| / (eta + 1) on [0, kGlassZMax]
//   GlassReflected[side][z][r][mu]  the reflected fraction R / (R + T) of that albedo
//   GlassParts[z][r][mu][4]  from outside: int G1(wr), int w G1(wr), int G1(wt), int w G1(wt) (w the
//                Fresnel shape), so a glass with F = F0 + (F90 - F0) w (KHR_materials_specular) reflects
//                F0 R1 + (F90 - F0) Rw and transmits (1 - F0) T1 - (F90 - F0) Tw (F0, F90 their largest channel)
// Grid: r = j / (NR - 1) (alpha = max(r^2, 1e-3): row 0 is alpha 1e-3, the roughest a BSDF with r > 0
// can be below r = 0.0316; r = 0 itself is the smooth interface, which the BSDF computes exactly);
// mu = x^2 with x = i / (NMU - 1) (the node mu = 0 is evaluated at mu = 1e-6, its limit): GGX's albedo
// changes fastest at grazing angles, within mu ~ alpha of the horizon, and this spacing puts a third
// of the nodes below mu = 0.1. Lookups interpolate linearly in x and r.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

namespace {

constexpr int NR = 32, NMU = 32;
constexpr int GZ = 16, GR = 16, GMU = 16;
constexpr double kGlassZMax = 0.5;  // eta = 3
constexpr double kMinAlpha = 1e-3;
constexpr int S = 512;       // reflection tables
constexpr int SG = 256;      // glass (8192 entries)

struct V {
  double x, y, z;
};
V operator+(V a, V b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
V operator-(V a, V b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V operator*(double s, V a) { return {s * a.x, s * a.y, s * a.z}; }
double dot(V a, V b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V normalize(V a) { return (1.0 / std::sqrt(dot(a, a))) * a; }
V cross(V a, V b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }

double alphaOf(double r) { return std::max(r * r, kMinAlpha); }
double muOf(int i, int n) { const double x = double(i) / (n - 1); return x * x; }

double G1(double c, double a) {
  c = std::abs(c);
  return 2.0 * c / (c + std::sqrt(c * c + a * a * (1.0 - c * c)));
}

// Heitz 2018, the isotropic case, wo.z > 0.
V vndf(V wo, double a, double u1, double u2) {
  const V vh = normalize({a * wo.x, a * wo.y, wo.z});
  const double l2 = vh.x * vh.x + vh.y * vh.y;
  const V t1 = l2 > 0 ? (1.0 / std::sqrt(l2)) * V{-vh.y, vh.x, 0} : V{1, 0, 0};
  const V t2 = cross(vh, t1);
  const double r = std::sqrt(u1), phi = 2.0 * M_PI * u2;
  const double p1 = r * std::cos(phi);
  double p2 = r * std::sin(phi);
  const double s = 0.5 * (1.0 + vh.z);
  p2 = (1.0 - s) * std::sqrt(std::max(0.0, 1.0 - p1 * p1)) + s * p2;
  const V nh = p1 * t1 + p2 * t2 + std::sqrt(std::max(0.0, 1.0 - p1 * p1 - p2 * p2)) * vh;
  return normalize({a * nh.x, a * nh.y, std::max(1e-12, nh.z)});
}

double fresnel(double cosI, double eta) {  // cosI > 0 on the side of h that wo is on; eta = n_t / n_i
  const double s2t = (1.0 - cosI * cosI) / (eta * eta);
  if (s2t >= 1.0) return 1.0;
  const double ct = std::sqrt(1.0 - s2t);
  const double rs = (cosI - eta * ct) / (cosI + eta * ct), rp = (eta * cosI - ct) / (eta * cosI + ct);
  return 0.5 * (rs * rs + rp * rp);
}

V dirOf(double mu) {
  mu = std::max(mu, 1e-6);
  return {std::sqrt(1.0 - mu * mu), 0.0, mu};
}

double etaOfZ(int z) {
  const double zz = kGlassZMax * z / (GZ - 1);
  return (1 + zz) / (1 - zz);  // z = (eta - 1) / (eta + 1)
}

// The exact dielectric Fresnel term's shape at relative ior eta (0 at normal incidence, 1 at grazing).
double dielectricShape(double c, double eta) {
  const double f0 = fresnel(1.0, eta);
  return f0 < 1.0 ? std::clamp((fresnel(std::clamp(c, 0.0, 1.0), eta) - f0) / (1.0 - f0), 0.0, 1.0) : 0.0;
}

// Reflection albedos (F = 1, F = (1 - wo.h)^5 and, when ed is given, F = the dielectric shape at each z
// node) at (mu, alpha).
void reflection(double mu, double a, double& e, double& ew, double* ed = nullptr) {
  if (ed)
    for (int z = 0; z < GZ; ++z) ed[z] = a == 0.0 ? dielectricShape(mu, etaOfZ(z)) : 0.0;
  if (a == 0.0) {
    e = 1.0;
    ew = std::pow(1.0 - mu, 5.0);
    return;
  }
  double eta[GZ];
  for (int z = 0; z < GZ; ++z) eta[z] = etaOfZ(z);
  const V wo = dirOf(mu);
  double s = 0, sw = 0;
  for (int i = 0; i < S; ++i)
    for (int j = 0; j < S; ++j) {
      const V h = vndf(wo, a, (i + 0.5) / S, (j + 0.5) / S);
      const double oh = dot(wo, h);
      const V wi = 2.0 * oh * h - wo;
      if (!(wi.z > 0)) continue;
      const double g = G1(wi.z, a);
      s += g;
      sw += g * std::pow(std::max(0.0, 1.0 - oh), 5.0);
      if (ed)
        for (int z = 0; z < GZ; ++z) ed[z] += g * dielectricShape(oh, eta[z]);
    }
  e = s / (double(S) * S);
  ew = sw / (double(S) * S);
  if (ed)
    for (int z = 0; z < GZ; ++z) ed[z] /= double(S) * S;
}

// Rough dielectric albedo (R + T, radiance scaling excluded) at (mu, alpha), relative ior eta; *refl
// receives the reflected part R. parts (light from outside), when given, receives the integrals that a
// Fresnel term F0 + (F90 - F0) w(wo.h) (KHR_materials_specular on the glass; w the exact term's shape)
// needs: int G1(wr), int w G1(wr), int G1(wt), int w G1(wt) over the visible normals.
double glass(double mu, double a, double eta, double* refl, double* parts = nullptr) {
  *refl = 0;
  if (parts) parts[0] = parts[1] = parts[2] = parts[3] = 0;
  if (a == 0.0) return 1.0;
  const V wo = dirOf(mu);
  double s = 0;
  for (int i = 0; i < SG; ++i)
    for (int j = 0; j < SG; ++j) {
      const V h = vndf(wo, a, (i + 0.5) / SG, (j + 0.5) / SG);
      const double oh = dot(wo, h);
      const double F = fresnel(oh, eta);
      const V wr = 2.0 * oh * h - wo;
      const double w = parts ? dielectricShape(oh, eta) : 0.0;
      if (wr.z > 0) {
        s += F * G1(wr.z, a), *refl += F * G1(wr.z, a);
        if (parts) parts[0] += G1(wr.z, a), parts[1] += w * G1(wr.z, a);
      }
      if (F < 1.0) {
        // Refraction of wo about h: wt = -wo / eta + (oh / eta - cos_t) h.
        const double ct = std::sqrt(std::max(0.0, 1.0 - (1.0 - oh * oh) / (eta * eta)));
        const V wt = (-1.0 / eta) * wo + (oh / eta - ct) * h;
        if (wt.z < 0) {
          s += (1.0 - F) * G1(wt.z, a);
          if (parts) parts[2] += G1(wt.z, a), parts[3] += w * G1(wt.z, a);
        }
      }
    }
  *refl /= double(SG) * SG;
  if (parts)
    for (int k = 0; k < 4; ++k) parts[k] /= double(SG) * SG;
  return s / (double(SG) * SG);
}

// 2 int_0^1 f(mu) mu dmu of the interpolant through f at x_i = i / (n - 1), linear in x = sqrt(mu):
// with mu = x^2, 2 int f mu dmu = 4 int f(x) x^3 dx, and on [a, b] with f = fa + (fb - fa) (x - a) / (b - a)
// that is fa (b^4 - a^4) / 4 + (fb - fa) / (b - a) (b^5 / 5 - a b^4 / 4 - a^5 / 5 + a^5 / 4).
double cosineAverage(const double* f, int n) {
  double s = 0;
  for (int i = 0; i + 1 < n; ++i) {
    const double a = double(i) / (n - 1), b = double(i + 1) / (n - 1);
    const double i3 = (std::pow(b, 4) - std::pow(a, 4)) / 4.0;
    const double i4 = std::pow(b, 5) / 5 - a * std::pow(b, 4) / 4 - std::pow(a, 5) / 5 + std::pow(a, 5) / 4;
    s += f[i] * i3 + (f[i + 1] - f[i]) / (b - a) * i4;
  }
  return 4.0 * s;
}

template <class F>
void parallel(int n, F f) {
  const unsigned k = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> t;
  for (unsigned w = 0; w < k; ++w)
    t.emplace_back([&, w] {
      for (int i = int(w); i < n; i += int(k)) f(i);
    });
  for (auto& x : t) x.join();
}

void emit(FILE* out, const char* name, const std::vector<double>& v, int perLine) {
  std::fprintf(out, "const float %s[%zu] = {\n", name, v.size());
  for (std::size_t i = 0; i < v.size(); ++i)
    std::fprintf(out, "%s%.7ef,%s", i % perLine ? " " : "    ", v[i], (i + 1) % perLine ? "" : "\n");
  if (v.size() % perLine) std::fprintf(out, "\n");
  std::fprintf(out, "};\n\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_ggx_tables OUT.cpp\n");
    return 2;
  }
  std::vector<double> E(NR * NMU), Ew(NR * NMU), Eavg(NR), EwAvg(NR);
  std::vector<double> Ed(NR * NMU * GZ), EdAvg(GZ * NR), FdAvg(GZ);
  parallel(NR * NMU, [&](int k) {
    const int j = k / NMU, i = k % NMU;
    reflection(muOf(i, NMU), alphaOf(double(j) / (NR - 1)), E[k], Ew[k], &Ed[k * GZ]);
  });
  for (int j = 0; j < NR; ++j) {
    Eavg[j] = cosineAverage(&E[j * NMU], NMU);
    EwAvg[j] = cosineAverage(&Ew[j * NMU], NMU);
    for (int z = 0; z < GZ; ++z) {
      double row[NMU];
      for (int i = 0; i < NMU; ++i) row[i] = Ed[(j * NMU + i) * GZ + z];
      EdAvg[z * NR + j] = cosineAverage(row, NMU);
    }
  }
  // The shape's own cosine average: a fine midpoint rule in mu (the shape is smooth but steep near
  // grazing; 2^16 points resolve it to ~1e-9).
  for (int z = 0; z < GZ; ++z) {
    const int n = 1 << 16;
    double acc = 0;
    for (int i = 0; i < n; ++i) {
      const double mu = (i + 0.5) / n;
      acc += dielectricShape(mu, etaOfZ(z)) * mu;
    }
    FdAvg[z] = 2.0 * acc / n;
  }
  std::vector<double> G(2 * GZ * GR * GMU), GR_(G.size()), GP(4 * GZ * GR * GMU);
  parallel(int(G.size()), [&](int k) {
    const int side = k / (GZ * GR * GMU), z = (k / (GR * GMU)) % GZ, j = (k / GMU) % GR, i = k % GMU;
    const double eta = etaOfZ(z);
    double refl;
    G[k] = glass(muOf(i, GMU), alphaOf(double(j) / (GR - 1)), side == 0 ? eta : 1.0 / eta, &refl,
                 side == 0 ? &GP[4 * k] : nullptr);
    GR_[k] = G[k] > 0 ? refl / G[k] : 1.0;
  });
  // How well the interpolation does between the nodes (printed for the record): the worst error of E
  // at cell centres, over all cells and over the cells with mu >= 0.05.
  double worst = 0, worstAbove = 0;
  for (int j = 0; j + 1 < NR; j += 2)
    for (int i = 0; i + 1 < NMU; ++i) {
      double e, ew;
      const double x = (i + 0.5) / (NMU - 1);
      reflection(x * x, alphaOf((j + 0.5) / (NR - 1)), e, ew);
      const double lerp = 0.25 * (E[j * NMU + i] + E[j * NMU + i + 1] + E[(j + 1) * NMU + i] + E[(j + 1) * NMU + i + 1]);
      worst = std::max(worst, std::abs(lerp - e));
      if (x * x >= 0.05) worstAbove = std::max(worstAbove, std::abs(lerp - e));
    }
  std::fprintf(stderr, "make_ggx_tables: worst interpolation error of E at cell centres (every other row): %.2e, "
                       "%.2e where mu >= 0.05\n", worst, worstAbove);

  FILE* out = std::fopen(argv[1], "w");
  if (!out) {
    std::perror(argv[1]);
    return 1;
  }
  std::fprintf(out,
               "// Generated by renderer/shading/tables/make_ggx_tables.cpp (see there for what each table holds\n"
               "// and how it was integrated); do not edit. Regenerate with\n"
               "//   cmake --build build --target make_ggx_tables && build/bin/make_ggx_tables "
               "renderer/shading/GgxTables.cpp\n"
               "#include \"renderer/shading/GgxTables.h\"\n\nnamespace lucent::ggx {\n\n");
  std::vector<double> EE(2 * NR * NMU);  // E and Ew interleaved: one cache line serves both
  for (int k = 0; k < NR * NMU; ++k) EE[2 * k] = E[k], EE[2 * k + 1] = Ew[k];
  emit(out, "kAlbedo", EE, 8);
  std::vector<double> AA(2 * NR);
  for (int j = 0; j < NR; ++j) AA[2 * j] = Eavg[j], AA[2 * j + 1] = EwAvg[j];
  emit(out, "kAverage", AA, 8);
  emit(out, "kDielectric", Ed, 8);
  emit(out, "kDielectricAverage", EdAvg, 8);
  emit(out, "kDielectricShapeAverage", FdAvg, 8);
  emit(out, "kGlass", G, 8);
  emit(out, "kGlassReflected", GR_, 8);
  emit(out, "kGlassParts", GP, 8);
  std::fprintf(out, "}  // namespace lucent::ggx\n");
  std::fclose(out);
  return 0;
}
