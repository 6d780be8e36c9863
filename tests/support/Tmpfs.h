#pragma once
// A small tmpfs mounted over a fresh folder, for the full-disk tests (issue 27): the disk refuses
// writes for real (ENOSPC), as on a production machine whose --data fills up. Mounting needs root (CI
// runs as root); elsewhere mounted() is false and why() says so, and the tests skip with that message.
// fill() takes every free byte with a ballast file, release() gives them back, grow() remounts larger.
#include <fcntl.h>
#include <sys/mount.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

namespace lucent::test {

class Tmpfs {
public:
  explicit Tmpfs(std::uint64_t bytes) {
    std::random_device rd;
    dir_ = std::filesystem::temp_directory_path() / ("lucent-tmpfs-" + std::to_string(::getpid()) + "-" +
                                                     std::to_string(rd() & 0xffffff));
    std::filesystem::create_directories(dir_);
    const std::string opts = "size=" + std::to_string(bytes);
    if (::mount("tmpfs", dir_.c_str(), "tmpfs", 0, opts.c_str()) == 0) {
      mounted_ = true;
    } else {
      why_ = std::string("skipped: cannot mount a tmpfs (") + std::strerror(errno) +
             "); these full-disk tests need root, as on CI";
    }
  }
  ~Tmpfs() {
    if (mounted_) ::umount2(dir_.c_str(), MNT_DETACH);
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  Tmpfs(const Tmpfs&) = delete;
  Tmpfs& operator=(const Tmpfs&) = delete;

  bool mounted() const { return mounted_; }
  const std::string& why() const { return why_; }
  const std::filesystem::path& path() const { return dir_; }

  // Writes a ballast file until the file system refuses; returns its size.
  std::uint64_t fill() {
    const std::vector<char> block(64 << 10, '\x55');
    std::uint64_t n = 0;
    const int fd = ::open((dir_ / ".ballast").c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0600);
    if (fd < 0) return 0;
    // Smaller pieces at the end, so that no byte is left over.
    for (std::size_t piece = block.size(); piece >= 1; piece /= 2)
      for (ssize_t w; (w = ::write(fd, block.data(), piece)) > 0;) n += std::uint64_t(w);
    ::close(fd);
    return n;
  }
  void release() {
    std::error_code ec;
    std::filesystem::remove(dir_ / ".ballast", ec);
  }
  bool grow(std::uint64_t bytes) {
    const std::string opts = "size=" + std::to_string(bytes);
    return ::mount("tmpfs", dir_.c_str(), "tmpfs", MS_REMOUNT, opts.c_str()) == 0;
  }

private:
  std::filesystem::path dir_;
  bool mounted_ = false;
  std::string why_;
};

}  // namespace lucent::test
