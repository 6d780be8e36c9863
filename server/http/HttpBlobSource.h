#pragma once
// A farm worker's BlobSource: GET /v1/blobs/{sha256} of the API that took the job (issue 26: the farm
// needs no shared disk for assets), with the bearer token when the API has one, the body streamed into
// the worker's BlobCache as it arrives. httplib's client stays in HttpBlobSource.cpp.
#include <optional>
#include <string>

#include "server/assets/BlobCache.h"

namespace lucent::server {

class HttpBlobSource final : public BlobSource {
public:
  // `url`: http://HOST:PORT (or https://) of the API. Throws std::invalid_argument when it is not one.
  HttpBlobSource(std::string url, std::optional<std::string> token);
  // Throws BlobNotFound on 404, std::runtime_error for every other failure (unreachable, 401, 5xx, a
  // body cut short).
  void fetch(const std::string& digest, const std::function<void(std::uint64_t)>& size,
             const std::function<void(const char*, std::size_t)>& data) override;
  const std::string& url() const { return url_; }

private:
  std::string url_;
  std::optional<std::string> token_;
};

}  // namespace lucent::server
