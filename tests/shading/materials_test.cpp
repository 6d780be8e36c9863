#include <catch2/catch.hpp>

#include "renderer/shading/Materials.h"

using namespace lucent;

TEST_CASE("MaterialSet resolves materials into BSDFs and counts texture lookups", "[materials]") {
  SceneDesc scene;
  MaterialDesc plain;
  plain.type = MaterialType::Diffuse;
  plain.albedo.value = Color(0.25f);
  MaterialDesc checker;
  checker.type = MaterialType::Phong;
  checker.kd.kind = ColorDesc::Kind::Checker;
  checker.kd.checker_scale = 2.f;
  checker.kd.checker_a = Color(0.1f);
  checker.kd.checker_b = Color(0.9f);
  checker.ks = Color(0.2f);
  checker.shininess = 50.f;
  MaterialDesc glass;
  glass.type = MaterialType::Dielectric;
  glass.ior = 1.7f;
  MaterialDesc metal;
  metal.type = MaterialType::Microfacet;
  metal.albedo.value = Color(0.9f, 0.6f, 0.2f);
  metal.roughness = 0.3f;
  metal.metallic = 1.f;
  metal.emission = Color(0.f, 1.f, 0.f);
  scene.materials = {plain, checker, glass, metal};
  const MaterialSet set(scene);
  CHECK(set.size() == 4);
  CHECK(set.anyTextures());
  CHECK(set.albedoTexture(0) == nullptr);
  REQUIRE(set.albedoTexture(1) != nullptr);
  Counters counters;
  const Bsdf d = set.bsdf(0, Vec2(0.3f), {}, counters);
  CHECK(d.type() == MaterialType::Diffuse);
  CHECK(d.diffuseColor() == Color(0.25f));
  CHECK(counters[Counters::texture_samples] == 0);
  const Bsdf p = set.bsdf(1, Vec2(0.1f, 0.1f), {}, counters);
  CHECK(p.type() == MaterialType::Phong);
  CHECK(p.diffuseColor() == Color(0.1f));
  CHECK(p.exponent() == 50.f);
  CHECK(set.bsdf(1, Vec2(0.6f, 0.1f), {}, counters).diffuseColor() == Color(0.9f));
  CHECK(counters[Counters::texture_samples] == 2);
  const Bsdf g = set.bsdf(2, Vec2(0.f), {}, counters);
  CHECK(g.isPureSpecular());
  CHECK(g.ior() == 1.7f);
  const Bsdf m = set.bsdf(3, Vec2(0.f), {}, counters);
  CHECK(m.alpha() == Approx(0.09f));
  CHECK(m.specularColor() == Color(0.9f, 0.6f, 0.2f));
  CHECK(set.emission(3) == Color(0.f, 1.f, 0.f));
  CHECK(counters[Counters::texture_samples] == 2);
}
