// libFuzzer target over parseScene (built only with -DLUCENT_FUZZ=ON and clang). The contract under test:
// any input either parses or throws SceneError -- never another exception, a crash, a sanitizer report,
// a hang or unbounded memory. Assets are not loaded (load_assets = false) so the fuzzer exercises the
// parser rather than the file system; file paths are still resolved and confined.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "renderer/core/Error.h"
#include "renderer/scene/SceneParser.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  lucent::ParseOptions options;
  options.base_dir = "/nonexistent-lucent-fuzz-root";
  options.load_assets = false;
  // Lower limits keep each input cheap (the limits themselves are what is being exercised).
  options.limits.max_triangles = 100'000;
  options.limits.max_pixels = 1 << 20;
  try {
    const lucent::SceneDesc desc =
        lucent::parseScene(std::string_view(reinterpret_cast<const char*>(data), size), options);
    (void)desc;
  } catch (const lucent::SceneError&) {
    // Expected for invalid input.
  }
  return 0;
}
