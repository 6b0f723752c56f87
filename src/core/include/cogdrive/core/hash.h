// cogdrive/core/hash.h — a content hash that is the same on every machine and build (unlike
// std::hash): 64-bit FNV-1a. For cache keys and cross-process comparisons, not security.
#pragma once

#include <cstdint>
#include <string_view>

namespace cogdrive {

constexpr uint64_t kFnv1aOffset = 1469598103934665603ull;

// FNV-1a of `text`, continuing from `h` (chain calls to hash several pieces; each piece ends
// with a separator byte so that "ab" + "c" and "a" + "bc" differ).
inline uint64_t Fnv1a(std::string_view text, uint64_t h = kFnv1aOffset) {
  for (unsigned char c : text) h = (h ^ c) * 1099511628211ull;
  return (h ^ 0xffu) * 1099511628211ull;
}

}  // namespace cogdrive
