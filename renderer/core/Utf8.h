#pragma once
// Text from outside (names and loader messages inside imported files, file names) may be any bytes, but
// JSON, and so every status, event, record and --stats file that carries such text, needs UTF-8. Errors
// and warnings are made valid where they are made: each maximal invalid subsequence (Unicode §3.9, as
// WHATWG decoders do) becomes U+FFFD.
#include <cstddef>
#include <string>
#include <string_view>

namespace lucent {

namespace utf8 {
// The length of the valid sequence starting at s[i], or 0 with `bad` = the bytes to replace by one U+FFFD.
inline std::size_t sequence(std::string_view s, std::size_t i, std::size_t& bad) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = b(i);
  if (c < 0x80) return 1;
  std::size_t n = 0;
  unsigned char lo = 0x80, hi = 0xBF;  // the range of the second byte
  if (c >= 0xC2 && c <= 0xDF) n = 2;
  else if (c == 0xE0) n = 3, lo = 0xA0;  // no overlong forms
  else if (c >= 0xE1 && c <= 0xEC) n = 3;
  else if (c == 0xED) n = 3, hi = 0x9F;  // no surrogates
  else if (c >= 0xEE && c <= 0xEF) n = 3;
  else if (c == 0xF0) n = 4, lo = 0x90;
  else if (c >= 0xF1 && c <= 0xF3) n = 4;
  else if (c == 0xF4) n = 4, hi = 0x8F;  // nothing above U+10FFFF
  bad = 1;
  if (n == 0) return 0;
  for (std::size_t k = 1; k < n; ++k) {
    if (i + k >= s.size()) return 0;
    const unsigned char x = b(i + k);
    if (k == 1 ? (x < lo || x > hi) : (x < 0x80 || x > 0xBF)) return 0;
    bad = k + 1;
  }
  return n;
}
}  // namespace utf8

inline bool isValidUtf8(std::string_view s) {
  for (std::size_t i = 0, bad = 0; i < s.size();) {
    const std::size_t n = utf8::sequence(s, i, bad);
    if (n == 0) return false;
    i += n;
  }
  return true;
}

// `s` with every invalid sequence replaced by U+FFFD (s itself when it is valid).
inline std::string validUtf8(std::string_view s) {
  if (isValidUtf8(s)) return std::string(s);
  std::string out;
  out.reserve(s.size() + 8);
  for (std::size_t i = 0, bad = 0; i < s.size();) {
    const std::size_t n = utf8::sequence(s, i, bad);
    if (n == 0) {
      out += "\xEF\xBF\xBD";
      i += bad;
    } else {
      out.append(s.substr(i, n));
      i += n;
    }
  }
  return out;
}

}  // namespace lucent
