// The blob store (server/assets/BlobStore): streamed verified uploads, nothing half-written ever
// visible, the quota and the disk's refusals as StorageFull, the garbage collection's cutoff.
#include <catch2/catch.hpp>
#include <openssl/evp.h>
#include <sched.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include "server/assets/BlobStore.h"
#include "tests/assets/BlobTestUtil.h"

using namespace lucent::server;
using namespace lucent::test;
namespace fs = std::filesystem;

namespace {

BlobStore::Result put(BlobStore& s, const std::string& bytes, std::optional<std::string> digest,
                      std::optional<std::uint64_t> size, std::size_t piece = 4096) {
  auto up = s.begin(digest, size);
  for (std::size_t i = 0; i < bytes.size(); i += piece) up->write(bytes.data() + i, std::min(piece, bytes.size() - i));
  return up->commit();
}

}  // namespace

TEST_CASE("blob store: a verified upload is stored once under its digest - a second one is dropped", "[assets]") {
  TempFolder dir("store");
  BlobStore s({dir.path(), 0, 1 << 20, {}});
  const std::string bytes = randomBytes(300000, 1);
  const std::string d = sha256Hex(bytes);
  CHECK(!s.contains(d));
  const BlobStore::Result r = put(s, bytes, d, bytes.size());
  CHECK(r.outcome == BlobStore::Outcome::Stored);
  CHECK(r.digest == d);
  CHECK(r.size == bytes.size());
  REQUIRE(s.path(d));
  CHECK(readFile(*s.path(d)) == bytes);
  CHECK(s.size(d) == bytes.size());
  CHECK(s.count() == 1);
  CHECK(s.bytes() == bytes.size());
  CHECK(filesUnder(dir.path() / "tmp") == 0);

  // Again: the body is read and dropped, the file is not rewritten (same inode), the totals unchanged.
  struct stat before {};
  REQUIRE(::stat(s.path(d)->c_str(), &before) == 0);
  auto again = s.begin(d, bytes.size());
  CHECK(again->alreadyStored());
  again->write(bytes.data(), bytes.size());
  CHECK(again->commit().outcome == BlobStore::Outcome::AlreadyStored);
  struct stat after {};
  REQUIRE(::stat(s.path(d)->c_str(), &after) == 0);
  CHECK(after.st_ino == before.st_ino);
  CHECK(s.count() == 1);
  CHECK(s.stats().bytes_received == 2 * bytes.size());
  CHECK(s.stats().stored == 1);
  CHECK(s.stats().already_stored == 1);

  // A fresh store over the same folder finds it.
  BlobStore reopened({dir.path(), 0, 1 << 20, {}});
  CHECK(reopened.count() == 1);
  CHECK(reopened.bytes() == bytes.size());
  CHECK(reopened.contains(d));
}

TEST_CASE("blob store: wrong bytes, a wrong size and a malformed digest store nothing", "[assets]") {
  TempFolder dir("mismatch");
  BlobStore s({dir.path(), 0, 1 << 20, {}});
  const std::string bytes = randomBytes(10000, 2);
  const std::string other = sha256Hex("something else");
  CHECK_THROWS_AS(put(s, bytes, other, bytes.size()), DigestMismatch);
  CHECK(!s.contains(other));
  CHECK(!s.contains(sha256Hex(bytes)));
  CHECK(s.count() == 0);
  CHECK(s.reserved() == 0);
  CHECK(filesUnder(dir.path()) == 0);
  CHECK(s.stats().mismatches == 1);

  // Fewer bytes than declared.
  auto up = s.begin(sha256Hex(bytes), bytes.size() + 1);
  up->write(bytes.data(), bytes.size());
  CHECK_THROWS_AS(up->commit(), DigestMismatch);
  // More bytes than declared.
  auto over = s.begin(std::nullopt, 10);
  CHECK_THROWS_AS(over->write(bytes.data(), 11), BlobTooLarge);
  CHECK(filesUnder(dir.path()) == 0);
  CHECK(s.reserved() == 0);

  CHECK_THROWS_AS(s.begin(std::string("ABC"), 1), std::invalid_argument);
  CHECK_THROWS_AS(s.begin(std::string(64, 'A'), 1), std::invalid_argument);  // upper case is not a digest
  CHECK(!isBlobDigest(std::string(63, 'a')));
  CHECK(isBlobDigest(std::string(64, 'a')));
}

TEST_CASE("blob store: an upload that ends without its commit leaves nothing, also across a restart", "[assets]") {
  TempFolder dir("abandon");
  const std::string bytes = randomBytes(3 << 20, 3);
  {
    BlobStore s({dir.path(), 8 << 20, 8 << 20, {}});
    {
      auto up = s.begin(sha256Hex(bytes), bytes.size());
      up->write(bytes.data(), bytes.size() / 2);  // the peer went away
      CHECK(filesUnder(dir.path() / "tmp") == 1);
      CHECK(s.reserved() == bytes.size());
    }
    CHECK(filesUnder(dir.path()) == 0);
    CHECK(s.reserved() == 0);
  }
  // A process killed mid-upload leaves its temporary file; the next one removes it and shows nothing.
  fs::create_directories(dir.path() / "tmp");
  std::ofstream(dir.path() / "tmp" / "0123456789abcdef-0.part") << bytes.substr(0, 1000);
  BlobStore s({dir.path(), 0, 8 << 20, {}});
  CHECK(filesUnder(dir.path()) == 0);
  CHECK(s.count() == 0);
  CHECK(put(s, bytes, sha256Hex(bytes), bytes.size()).outcome == BlobStore::Outcome::Stored);
}

TEST_CASE("blob store: the quota counts stored blobs and uploads in flight - the blob limit holds without a size",
          "[assets]") {
  TempFolder dir("quota");
  BlobStore s({dir.path(), 100000, 60000, {}});
  const std::string a = randomBytes(50000, 4), b = randomBytes(40000, 5), c = randomBytes(20000, 6);
  put(s, a, sha256Hex(a), a.size());
  auto inFlight = s.begin(sha256Hex(b), b.size());  // 90 000 of 100 000 now held
  try {
    s.begin(sha256Hex(c), c.size());
    FAIL("over the quota");
  } catch (const StorageFull& e) {
    CHECK(e.reason() == StorageFull::Reason::Quota);
  }
  CHECK(s.stats().quota_refusals == 1);
  inFlight.reset();  // abandoned: its reservation comes back
  CHECK(put(s, c, sha256Hex(c), c.size()).outcome == BlobStore::Outcome::Stored);

  // Unknown length (a chunked GLB): the per-blob limit and the quota are checked as bytes arrive.
  BlobStore roomy({dir.path() / "roomy", 1 << 20, 60000, {}});
  CHECK_THROWS_AS(put(roomy, randomBytes(60001, 7), std::nullopt, std::nullopt), BlobTooLarge);
  CHECK(roomy.reserved() == 0);
  CHECK_THROWS_AS(s.begin(std::nullopt, 60001), BlobTooLarge);
  CHECK_THROWS_AS(put(s, randomBytes(40000, 8), std::nullopt, std::nullopt), StorageFull);
  CHECK(s.reserved() == 0);
  CHECK(filesUnder(dir.path() / "tmp") == 0);
  const std::string small = randomBytes(1000, 9);
  CHECK(put(s, small, std::nullopt, std::nullopt).digest == sha256Hex(small));
}

TEST_CASE("blob store: concurrent uploads of one blob store it once", "[assets]") {
  TempFolder dir("twins");
  BlobStore s({dir.path(), 0, 4 << 20, {}});
  const std::string bytes = randomBytes(2 << 20, 10);
  const std::string d = sha256Hex(bytes);
  std::atomic<int> stored{0}, already{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < 4; ++i)
    threads.emplace_back([&] {
      const BlobStore::Result r = put(s, bytes, d, bytes.size(), 65536);
      (r.outcome == BlobStore::Outcome::Stored ? stored : already)++;
    });
  for (auto& t : threads) t.join();
  CHECK(stored == 1);
  CHECK(already == 3);
  CHECK(s.count() == 1);
  CHECK(s.bytes() == bytes.size());
  CHECK(readFile(*s.path(d)) == bytes);
  CHECK(filesUnder(dir.path() / "tmp") == 0);
}

TEST_CASE("blob store: missing() lists the absent digests once and renews the age of the present", "[assets]") {
  TempFolder dir("missing");
  BlobStore s({dir.path(), 0, 1 << 20, {}});
  const std::string a = randomBytes(100, 11);
  put(s, a, sha256Hex(a), a.size());
  const fs::path p = *s.path(sha256Hex(a));
  fs::last_write_time(p, fs::file_time_type::clock::now() - std::chrono::hours(48));
  const std::string x = sha256Hex("x"), y = sha256Hex("y");
  CHECK(s.missing({x, sha256Hex(a), y, x}) == std::vector<std::string>{x, y});
  CHECK(fs::last_write_time(p) > fs::file_time_type::clock::now() - std::chrono::minutes(1));
}

TEST_CASE("blob store: collect removes unkept blobs older than the cutoff, nothing else", "[assets]") {
  TempFolder dir("collect");
  BlobStore s({dir.path(), 0, 1 << 20, {}});
  std::vector<std::string> d;
  for (int i = 0; i < 4; ++i) {
    const std::string b = randomBytes(1000 + std::size_t(i), 20 + std::uint64_t(i));
    d.push_back(put(s, b, sha256Hex(b), b.size()).digest);
  }
  const auto old = fs::file_time_type::clock::now() - std::chrono::hours(25);
  for (int i : {0, 1, 2}) fs::last_write_time(*s.path(d[std::size_t(i)]), old);
  // d0: old, unkept -> removed. d1: old, kept. d2: old, but touched since. d3: young.
  s.touch(d[2]);
  const auto c = s.collect([&](std::string_view x) { return x == d[1]; },
                           fs::file_time_type::clock::now() - std::chrono::hours(24));
  CHECK(c.blobs == 1);
  CHECK(c.bytes == 1000);
  CHECK(!s.contains(d[0]));
  CHECK(s.contains(d[1]));
  CHECK(s.contains(d[2]));
  CHECK(s.contains(d[3]));
  CHECK(s.count() == 3);
  CHECK(s.bytes() == 1001 + 1002 + 1003);
  CHECK(s.stats().collected == 1);
}

// A full disk: the store on a 1 MiB tmpfs in a private mount namespace (a forked child; skipped where
// the kernel allows no such namespace). The refusal is StorageFull(NoSpace), counted and reported,
// and nothing of the upload stays; the store takes a blob that fits afterwards.
TEST_CASE("blob store: a full disk is StorageFull(NoSpace), counted, reported, and leaves nothing", "[assets]") {
  TempFolder dir("enospc");
  const fs::path mnt = dir.path() / "mnt";
  fs::create_directories(mnt);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    int code = 0;
    if (::unshare(CLONE_NEWNS) != 0) {
      // Not root: a user namespace of our own, mapping us to its root (or stat() says EOVERFLOW).
      const uid_t uid = ::getuid();
      const gid_t gid = ::getgid();
      if (::unshare(CLONE_NEWUSER | CLONE_NEWNS) != 0) ::_exit(77);
      std::ofstream("/proc/self/setgroups") << "deny";
      std::ofstream("/proc/self/uid_map") << "0 " << uid << " 1";
      std::ofstream("/proc/self/gid_map") << "0 " << gid << " 1";
    }
    if (::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0) ::_exit(77);
    if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=1m") != 0) ::_exit(77);
    try {
      int reported = 0;
      BlobStoreOptions o{mnt / "blobs", 0, 8 << 20, [&](const StorageFull&) { ++reported; }};
      BlobStore s(o);
      const std::string big = randomBytes(3 << 20, 30);
      try {
        put(s, big, sha256Hex(big), big.size(), 1 << 16);
        code = 10;  // stored 3 MiB on a 1 MiB disk?
      } catch (const StorageFull& e) {
        if (e.reason() != StorageFull::Reason::NoSpace) code = 11;
      }
      if (!code && (s.stats().write_failures != 1 || reported != 1)) code = 12;
      if (!code && (filesUnder(mnt / "blobs") != 0 || s.reserved() != 0 || s.count() != 0)) code = 13;
      const std::string small = randomBytes(100000, 31);
      if (!code && put(s, small, sha256Hex(small), small.size()).outcome != BlobStore::Outcome::Stored) code = 14;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "enospc child: %s\n", e.what());
      code = 15;
    }
    ::_exit(code);
  }
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  REQUIRE(WIFEXITED(status));
  if (WEXITSTATUS(status) == 77) {
    WARN("skipped: no private mount namespace with a tmpfs here");
    return;
  }
  CHECK(WEXITSTATUS(status) == 0);  // 10..15: the step that failed (see above)
}
