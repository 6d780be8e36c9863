// Strict scene parser (CONTRACT §2, docs/scene-format.md).
//
// Design: the document is parsed by nlohmann-json with a callback that (a) refuses nesting deeper than
// the limit before the DOM grows deeper and (b) tracks the JSON pointer of the value being read, so
// that a lexer-level failure such as `1e400` (number overflow) is still reported at its pointer.
// The DOM is then walked by small strict readers: every object declares its valid field names up front
// (pbrt's ReportUnused / Mitsuba's unqueried(), but checked first so a typo is reported as a typo and
// not as the missing field it was meant to be), and every value is range-checked where it is read.
#include "renderer/scene/SceneParser.h"

#include "renderer/scene/Parser.h"

namespace lucent::parse {

Parser::Parser(const ParseOptions& options) : opt_(options), lim_(options.limits) {
  if (!options.base_dir.empty()) {
    std::error_code ec;
    root_ = fs::weakly_canonical(fs::absolute(options.base_dir, ec), ec);
    if (ec) root_.clear();
  }
}

SceneDesc Parser::parse(const json& doc) {
  Obj o(doc, "", "the scene document");
  o.allow({"film", "camera", "render", "materials", "shapes", "lights", "description", "assets"});
  if (const json* d = o.find("description")) readString(*d, o.ptr("description"));
  desc_.base_dir = root_;
  parseAssets(o.find("assets"));
  if (const json* f = o.find("film")) parseFilm(*f, o.ptr("film"));
  if (const json* c = o.find("camera")) parseCamera(*c, o.ptr("camera"));
  if (const json* r = o.find("render")) parseRender(*r, o.ptr("render"), desc_.render);
  if (const json* m = o.find("materials")) parseMaterials(*m, o.ptr("materials"));
  if (const json* s = o.find("shapes")) parseShapes(*s, o.ptr("shapes"));
  if (const json* l = o.find("lights")) parseLights(*l, o.ptr("lights"));
  resolveGltfCamera(o.find("shapes"));
  fitDepthRange(desc_.camera, desc_.shapes);
  // Warnings quote imported files (material names, loader messages) in whatever bytes they hold.
  for (SceneWarning& w : desc_.warnings) {
    w.pointer = validUtf8(w.pointer);
    w.message = validUtf8(w.message);
  }
  return std::move(desc_);
}

namespace {

// ---------------------------------------------------------------------------------------------------
// Parse-time pointer tracking for errors raised inside nlohmann's lexer (number overflow) and the depth
// limit. Frames mirror the containers currently open.

struct PointerTracker {
  struct Frame {
    bool array = false;
    std::size_t count = 0;       // arrays: elements completed so far = index of the element being read
    std::string key;             // objects: the key being read
    std::set<std::string> keys;  // objects: keys seen so far (duplicates are errors)
  };
  std::vector<Frame> frames;

  void completed() {
    if (!frames.empty() && frames.back().array) ++frames.back().count;
  }
  std::string pointer() const {
    std::string p;
    for (const auto& f : frames) {
      p += '/';
      p += f.array ? std::to_string(f.count) : escapeToken(f.key);
    }
    return p;
  }
};

// ---------------------------------------------------------------------------------------------------

json parseJson(std::string_view text, const ParseLimits& limits) {
  if (text.size() > limits.max_bytes)
    fail("",
         "the scene document has " + std::to_string(text.size()) + " bytes; the limit is " +
             std::to_string(limits.max_bytes),
         Kind::TooLarge);
  PointerTracker track;
  const int maxDepth = limits.max_depth_json;
  auto callback = [&](int depth, json::parse_event_t event, json& parsed) -> bool {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        // `depth` is the nesting level outside this container; refuse before the DOM grows deeper.
        if (depth >= maxDepth)
          fail(track.pointer(), "the document nests deeper than " + std::to_string(maxDepth) + " levels",
               Kind::Malformed);
        track.frames.push_back({event == json::parse_event_t::array_start, 0, {}, {}});
        break;
      case json::parse_event_t::key:
        if (!track.frames.empty() && parsed.is_string()) {
          auto& frame = track.frames.back();
          frame.key = parsed.get<std::string>();
          // JSON leaves duplicate names undefined and nlohmann keeps the last one silently, which would let
          // {"spp": 4, "spp": 1e9} mean different things to different readers.
          if (!frame.keys.insert(frame.key).second)
            fail(track.pointer(), "duplicate field '" + frame.key + "'", Kind::Invalid);
        }
        break;
      case json::parse_event_t::value: track.completed(); break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        if (!track.frames.empty()) track.frames.pop_back();
        track.completed();
        break;
    }
    return true;
  };
  try {
    return json::parse(text.begin(), text.end(), callback, /*allow_exceptions=*/true, /*ignore_comments=*/false);
  } catch (const json::parse_error& e) {
    fail("", "malformed JSON at byte " + std::to_string(e.byte) + ": " + e.what(), Kind::Malformed);
  } catch (const json::out_of_range& e) {
    // Number overflow (1e400) is found by the lexer: report it like any other non-finite value.
    fail(track.pointer(), std::string("number out of range: ") + e.what(), Kind::Invalid);
  } catch (const json::exception& e) {
    fail("", std::string("malformed JSON: ") + e.what(), Kind::Malformed);
  }
}

}  // namespace
}  // namespace lucent::parse

namespace lucent {

using namespace parse;


SceneDesc parseScene(std::string_view text, const ParseOptions& options) {
  const json doc = parseJson(text, options.limits);
  return Parser(options).parse(doc);
}

std::string readSceneFile(const std::filesystem::path& file, const ParseLimits& limits) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) fail("", "cannot open scene file '" + file.string() + "'");
  const auto size = fs::file_size(file, ec);
  if (ec) fail("", "cannot read scene file '" + file.string() + "': " + ec.message());
  if (size > limits.max_bytes)
    fail("", "the scene file has " + std::to_string(size) + " bytes; the limit is " + std::to_string(limits.max_bytes),
         Kind::TooLarge);
  std::ifstream in(file, std::ios::binary);
  if (!in) fail("", "cannot open scene file '" + file.string() + "'");
  std::string text(static_cast<std::size_t>(size), '\0');
  in.read(text.data(), static_cast<std::streamsize>(size));
  text.resize(static_cast<std::size_t>(in.gcount()));
  return text;
}

SceneDesc loadSceneFile(const std::filesystem::path& file, const ParseLimits& limits) {
  const std::string text = readSceneFile(file, limits);
  ParseOptions options;
  options.limits = limits;
  std::error_code ec;
  options.base_dir = fs::absolute(file, ec).parent_path();
  return parseScene(text, options);
}

std::vector<SceneFile> sceneFiles(const std::filesystem::path& file, const ParseLimits& limits) {
  const std::string text = readSceneFile(file, limits);
  ParseOptions options;
  options.limits = limits;
  std::error_code ec;
  options.base_dir = fs::absolute(file, ec).parent_path();
  std::map<std::string, fs::path> found;
  options.on_file = [&](const std::string& name, const fs::path& path) { found.emplace(name, path); };
  (void)parseScene(text, options);
  std::vector<SceneFile> out;
  for (auto& [name, path] : found) out.push_back({name, path});
  return out;
}

}  // namespace lucent
