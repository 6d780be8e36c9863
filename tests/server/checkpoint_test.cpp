// The film checkpoint of the embedded worker: written straight from a reused buffer, read back bit for
// bit, and an older film version is not resumed (the job restarts from zero). Stored files read in pieces
// (what a download streams) from a descriptor opened once.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "server/jobs/ResultStore.h"

using namespace lucent;
using namespace lucent::server;
namespace fs = std::filesystem;

TEST_CASE("checkpoint: saved from a reused buffer, loaded bit for bit - old film versions are not resumed", "[server][checkpoint]") {
  const fs::path root = fs::temp_directory_path() / ("lucent-cp-" + std::to_string(::getpid()));
  fs::remove_all(root);
  ResultStore store(root);
  Film film(7, 5);
  for (std::uint64_t i = 0; i < 9; ++i)
    for (int y = 0; y < 5; ++y)
      for (int x = 0; x < 7; ++x) film.addSample(x, y, Color(float(x + i), float(y), 0.5f * float(i)), i);
  std::string scratch;
  store.saveCheckpoint("ab12", 9, 1.5, "[{\"spp\":9}]", film, scratch);
  const std::size_t capacity = scratch.capacity();
  store.saveCheckpoint("ab12", 9, 1.5, "[{\"spp\":9}]", film, scratch);
  CHECK(scratch.capacity() == capacity);  // the buffer is reused
  // A film bigger than the 1 MB pieces is streamed: the buffer stays one piece, not the film's bytes.
  Film big(400, 300);
  for (int y = 0; y < 300; ++y)
    for (int x = 0; x < 400; ++x) big.addSample(x, y, Color(float(x), float(y), 1.f), 0);
  std::string bigScratch;
  store.saveCheckpoint("cd34", 1, 0.5, "[]", big, bigScratch);
  REQUIRE(big.serializedSize() > 3 * (std::size_t(1) << 20));
  CHECK(bigScratch.size() <= std::size_t(1) << 20);
  auto bigCp = store.loadCheckpoint("cd34");
  REQUIRE(bigCp);
  CHECK(bigCp->film.serialize() == big.serialize());
  auto cp = store.loadCheckpoint("ab12");
  REQUIRE(cp);
  CHECK(cp->spp == 9);
  CHECK(cp->seconds == 1.5);
  CHECK(cp->convergence == "[{\"spp\":9}]");
  CHECK(cp->film.serialize() == film.serialize());
  CHECK(cp->film.errorEstimate() == film.errorEstimate());

  // A checkpoint whose film is version 2 (before the compact film): not resumed.
  const fs::path file = root / "jobs" / "ab12" / "checkpoint.bin";
  std::string bytes;
  {
    std::ifstream in(file, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::size_t at = bytes.find("LUCFILM");
  REQUIRE(at != std::string::npos);
  bytes[at + 8] = 2;
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out << bytes;
  }
  CHECK_FALSE(store.loadCheckpoint("ab12"));
  CHECK_THROWS_WITH(Film::deserialize(std::string_view(bytes).substr(at)), Catch::Contains("version 2"));
  fs::remove_all(root);
}

TEST_CASE("stored file: read in pieces from one descriptor, replace and removal change nothing, truncation reads short",
          "[server][download]") {
  const fs::path root = fs::temp_directory_path() / ("lucent-sf-" + std::to_string(::getpid()));
  fs::remove_all(root);
  ResultStore store(root);
  CHECK(store.openImage("ab12", true) == nullptr);
  CHECK_FALSE(store.hasImage("ab12", true));
  fs::create_directories(root / "jobs" / "ab12");
  const fs::path path = store.imagePath("ab12", true);
  ResultStore::writeFileAtomic(path, "");
  CHECK(store.openImage("ab12", true) == nullptr);  // empty: no image
  CHECK_FALSE(store.hasImage("ab12", true));
  std::string bytes(300000, '\0');
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = char((i * 2654435761u) >> 13);
  ResultStore::writeFileAtomic(path, bytes);
  CHECK(store.hasImage("ab12", true));
  auto file = store.openImage("ab12", true);
  REQUIRE(file);
  REQUIRE(file->size() == bytes.size());
  // A new image renamed over the path, then the path removed: the open file still reads the old bytes.
  ResultStore::writeFileAtomic(path, "other");
  fs::remove(path);
  std::string back;
  char piece[65536];
  for (std::uint64_t at = 0; at < file->size(); at += sizeof piece) {
    const std::size_t want = std::min<std::uint64_t>(sizeof piece, file->size() - at);
    REQUIRE(file->read(at, piece, want) == want);
    back.append(piece, want);
  }
  CHECK(back == bytes);
  CHECK(file->read(file->size(), piece, sizeof piece) == 0);  // past the end
  // Truncated in place underneath (only an outside hand does that): the read comes back short.
  ResultStore::writeFileAtomic(path, bytes);
  auto again = store.openImage("ab12", true);
  REQUIRE(again);
  fs::resize_file(path, 100000);
  CHECK(again->read(65536, piece, sizeof piece) == 100000 - 65536);
  CHECK(again->read(200000, piece, sizeof piece) == 0);
  fs::remove_all(root);
}
