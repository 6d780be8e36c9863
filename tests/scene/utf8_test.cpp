// Text from imported files in whatever bytes they hold: errors and warnings come out as valid UTF-8
// (renderer/core/Utf8.h), so every JSON document that carries them can be written. Before, a Latin-1
// material name (assimp-testmodels' OBJ/regr01.obj) made the server's status answer 500.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include "SceneTestUtil.h"
#include "renderer/core/Utf8.h"

using namespace lucent;
using lucent::test::TempDir;

TEST_CASE("utf8: invalid sequences become U+FFFD, one per maximal subpart", "[utf8]") {
  const std::string r = "\xEF\xBF\xBD";
  CHECK(validUtf8("plain") == "plain");
  CHECK(validUtf8("\xE2\x82\xAC \xF0\x9F\x98\x80 \xC3\xA6") == "\xE2\x82\xAC \xF0\x9F\x98\x80 \xC3\xA6");
  CHECK(validUtf8("Terraind\xE6k") == "Terraind" + r + "k");  // Latin-1
  CHECK(validUtf8("\xC0\xAF") == r + r);                      // overlong
  CHECK(validUtf8("\xE0\x80\x80") == r + r + r);              // overlong, 3 bytes
  CHECK(validUtf8("\xED\xA0\x80") == r + r + r);              // a surrogate
  CHECK(validUtf8("\xF4\x90\x80\x80") == r + r + r + r);      // above U+10FFFF
  CHECK(validUtf8("a\xE2\x82") == "a" + r);                   // truncated: one replacement
  CHECK(validUtf8("\xE2\x82x") == r + "x");
  CHECK(validUtf8(std::string("a\0b", 3)) == std::string("a\0b", 3));
  CHECK(isValidUtf8(validUtf8("\xFF\xFE\x80\xBF\xF8\x88\x80\x80\x80")));
}

TEST_CASE("utf8: warnings and errors from a Latin-1 MTL serialize as JSON", "[utf8]") {
  TempDir dir;
  dir.write("m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl Terraind\xE6k\nf 1 2 3\n");
  dir.write("m.mtl", "newmtl Terraind\xE6k\nKa 1 1 1\nKd 0.5 0.5 0.5\nfrobnicate\xFF 1\n");
  const std::string doc = R"({"materials": {"m": {"type": "diffuse"}}, "shapes": [{"type": "obj", "file": "m.obj", "material": "m"}]})";
  const SceneDesc d = lucent::test::parseIn(doc, dir.path());
  REQUIRE(!d.warnings.empty());
  nlohmann::json warnings = nlohmann::json::array();
  bool replaced = false;
  for (const SceneWarning& w : d.warnings) {
    CHECK(isValidUtf8(w.message));
    replaced |= w.message.find("Terraind\xEF\xBF\xBDk") != std::string::npos;
    warnings.push_back({{"pointer", w.pointer}, {"message", w.message}});
  }
  CHECK(replaced);
  CHECK_NOTHROW(warnings.dump());  // strict: type_error.316 on invalid UTF-8
  // An error quoting the same name.
  dir.write("m.mtl", "newmtl Terraind\xE6k\nKd 2 0.5 0.5\n");
  try {
    (void)lucent::test::parseIn(doc, dir.path());
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.pointer() == "/shapes/0/file");
    CHECK(isValidUtf8(e.what()));
    CHECK_THAT(e.what(), Catch::Contains("Terraind\xEF\xBF\xBDk"));
    CHECK_NOTHROW(nlohmann::json{{"message", e.what()}}.dump());
  }
}
