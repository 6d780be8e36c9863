#pragma once
// SHA-256 through OpenSSL's EVP interface (libssl-dev), the digest the server's blob store names blobs by.
#include <filesystem>
#include <string>

namespace lucent::cli {

// The digest of the file's bytes as 64 lowercase hex digits, read in 1 MiB pieces. Throws Error.
std::string sha256File(const std::filesystem::path& file);

}  // namespace lucent::cli
