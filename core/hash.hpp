#pragma once
// FNV-1a, 64 bit: a content fingerprint recorded in outputs (which character a
// dataset was made with, which dataset a model was trained on). Not for security.
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>

namespace fxr {

// Ensures: chaining hashes a concatenation, fnv1a(b, fnv1a(a)) == fnv1a(a + b);
// the same bytes give the same value on every platform.
inline uint64_t fnv1a(std::string_view s, uint64_t h = 0xcbf29ce484222325ULL) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  return h;
}

// Ensures: exactly 16 lowercase hex digits, zero-padded.
inline std::string hex(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

}  // namespace fxr
