// A farm worker's blob cache (server/assets/BlobCache): fetched bytes verified by their digest, the
// size bound kept by evicting the least recently used blobs no lease holds, held blobs never evicted.
#include <catch2/catch.hpp>

#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <thread>

#include "server/assets/BlobCache.h"
#include "tests/assets/BlobTestUtil.h"

using namespace lucent::server;
using namespace lucent::test;

namespace {

// A source serving bytes from memory (the API's store stands behind the real one), counting fetches.
class MemorySource final : public BlobSource {
public:
  std::map<std::string, std::string> blobs;  // digest -> the bytes it serves (tests may lie)
  std::atomic<int> fetches{0};
  std::chrono::milliseconds delay{0};
  std::string add(const std::string& bytes) {
    const std::string d = sha256Hex(bytes);
    blobs[d] = bytes;
    return d;
  }
  void fetch(const std::string& digest, const std::function<void(std::uint64_t)>& size,
             const std::function<void(const char*, std::size_t)>& data) override {
    ++fetches;
    std::this_thread::sleep_for(delay);
    auto it = blobs.find(digest);
    if (it == blobs.end()) throw BlobNotFound(digest);
    size(it->second.size());
    for (std::size_t i = 0; i < it->second.size(); i += 1000)
      data(it->second.data() + i, std::min<std::size_t>(1000, it->second.size() - i));
  }
};

}  // namespace

TEST_CASE("blob cache: fetches what is missing once, verified, and serves it from disk after", "[assets]") {
  TempFolder dir("cache");
  MemorySource src;
  const std::string a = randomBytes(5000, 1), b = randomBytes(7000, 2);
  const std::string da = src.add(a), db = src.add(b);
  BlobCache cache(dir.path(), 1 << 20, 1 << 20, src);
  {
    auto lease = cache.acquire({da, db, da});
    REQUIRE(lease->path(da));
    CHECK(readFile(*lease->path(da)) == a);
    CHECK(readFile(*lease->path(db)) == b);
    CHECK(!lease->path(sha256Hex("not in the lease")));
  }
  CHECK(src.fetches == 2);
  auto again = cache.acquire({da});
  CHECK(src.fetches == 2);
  CHECK(cache.stats().hits >= 1);

  // Kept across a restart of the worker.
  BlobCache reopened(dir.path(), 1 << 20, 1 << 20, src);
  auto third = reopened.acquire({da, db});
  CHECK(src.fetches == 2);
}

TEST_CASE("blob cache: bytes that do not hash to the digest are refused and not kept", "[assets]") {
  TempFolder dir("lie");
  MemorySource src;
  const std::string d = src.add(randomBytes(3000, 3));
  src.blobs[d] = randomBytes(3000, 4);  // the source sends other bytes under the digest
  BlobCache cache(dir.path(), 1 << 20, 1 << 20, src);
  CHECK_THROWS_AS(cache.acquire({d}), DigestMismatch);
  CHECK(!cache.store().contains(d));
  CHECK(cache.stats().failures == 1);
  CHECK_THROWS_AS(cache.acquire({sha256Hex("absent")}), BlobNotFound);
}

TEST_CASE("blob cache: the bound evicts the least recently used unheld blobs, never a held one", "[assets]") {
  TempFolder dir("lru");
  MemorySource src;
  std::vector<std::string> d;
  for (int i = 0; i < 5; ++i) d.push_back(src.add(randomBytes(1000, 10 + std::uint64_t(i))));
  BlobCache cache(dir.path(), 3000, 1 << 20, src);  // room for three
  auto held = cache.acquire({d[0]});
  cache.acquire({d[1]});
  cache.acquire({d[2]});
  cache.acquire({d[1]});  // d1 is now more recent than d2
  cache.acquire({d[3]});  // evicts d2, the least recently used one not held
  CHECK(cache.store().contains(d[0]));
  CHECK(cache.store().contains(d[1]));
  CHECK(!cache.store().contains(d[2]));
  CHECK(cache.store().contains(d[3]));
  CHECK(cache.store().bytes() <= 3000);
  CHECK(cache.stats().evicted == 1);

  // Three held, a fourth does not fit: refused, and the held ones are untouched.
  auto a = cache.acquire({d[1]});
  auto b = cache.acquire({d[3]});
  CHECK_THROWS_AS(cache.acquire({d[4]}), CacheFull);
  for (int i : {0, 1, 3}) CHECK(cache.store().contains(d[std::size_t(i)]));
  b.reset();
  CHECK_NOTHROW(cache.acquire({d[4]}));  // d3 is free to go now
  CHECK(!cache.store().contains(d[3]));
  CHECK(cache.store().contains(d[0]));
  // One blob larger than the bound never fits.
  const std::string huge = src.add(randomBytes(4000, 20));
  CHECK_THROWS_AS(cache.acquire({huge}), CacheFull);
}

TEST_CASE("blob cache: concurrent leases of one digest fetch it once", "[assets]") {
  TempFolder dir("once");
  MemorySource src;
  src.delay = std::chrono::milliseconds(100);
  const std::string d = src.add(randomBytes(100000, 30));
  BlobCache cache(dir.path(), 1 << 20, 1 << 20, src);
  std::vector<std::thread> threads;
  std::atomic<int> ok{0};
  for (int i = 0; i < 4; ++i)
    threads.emplace_back([&] {
      auto lease = cache.acquire({d});
      if (lease->path(d) && readFile(*lease->path(d)) == src.blobs[d]) ++ok;
    });
  for (auto& t : threads) t.join();
  CHECK(ok == 4);
  CHECK(src.fetches == 1);
}
