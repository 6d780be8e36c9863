#include "server/http/HttpBlobSource.h"

#include <httplib.h>

#include <exception>
#include <stdexcept>

namespace lucent::server {

namespace {

std::unique_ptr<httplib::Client> client(const std::string& url) {
  auto c = std::make_unique<httplib::Client>(url);
  if (!c->is_valid()) throw std::invalid_argument("'" + url + "' is not an http://HOST:PORT URL");
  c->set_connection_timeout(5, 0);
  c->set_read_timeout(30, 0);  // per read: a large blob takes as long as it takes
  c->set_write_timeout(10, 0);
  c->set_keep_alive(false);
  return c;
}

}  // namespace

HttpBlobSource::HttpBlobSource(std::string url, std::optional<std::string> token)
    : url_(std::move(url)), token_(std::move(token)) {
  while (!url_.empty() && url_.back() == '/') url_.pop_back();
  if (url_.rfind("http://", 0) != 0 && url_.rfind("https://", 0) != 0)
    throw std::invalid_argument("'" + url_ + "' is not an http:// or https:// URL");
  client(url_);  // validates the rest
}

void HttpBlobSource::fetch(const std::string& digest, const std::function<void(std::uint64_t)>& size,
                           const std::function<void(const char*, std::size_t)>& data) {
  auto c = client(url_);
  httplib::Headers headers;
  if (token_) headers.emplace("Authorization", "Bearer " + *token_);
  int status = 0;
  std::uint64_t expected = 0, got = 0;
  bool sized = false;
  std::exception_ptr failure;  // thrown by the sink: kept out of httplib's frames, rethrown here
  const httplib::Result res = c->Get(
      "/v1/blobs/" + digest, headers,
      [&](const httplib::Response& r) {
        status = r.status;
        if (status != 200) return false;
        if (r.has_header("Content-Length")) {
          try {
            expected = std::stoull(r.get_header_value("Content-Length"));
            sized = true;
            size(expected);
          } catch (...) {
            failure = std::current_exception();
            return false;
          }
        }
        return true;
      },
      [&](const char* p, std::size_t n) {
        try {
          data(p, n);
          got += n;
          return true;
        } catch (...) {
          failure = std::current_exception();
          return false;
        }
      });
  if (failure) std::rethrow_exception(failure);
  if (status == 404) throw BlobNotFound(digest);
  if (status != 200) {
    if (status == 0)
      throw std::runtime_error("cannot fetch blob " + digest + " from " + url_ + ": " + httplib::to_string(res.error()));
    throw std::runtime_error("cannot fetch blob " + digest + " from " + url_ + ": HTTP " + std::to_string(status));
  }
  if (!res || (sized && got != expected))
    throw std::runtime_error("blob " + digest + " from " + url_ + ": the transfer ended after " + std::to_string(got) +
                             " bytes");
}

}  // namespace lucent::server
