#pragma once
/// Content digests: 64-bit FNV-1a, the checksum every dataset difftop writes carries (core/h5.h) and the
/// key of cached files (apps/suite.h). Not cryptographic: it detects damage (flipped bits, truncation,
/// a file swapped for one made from other inputs), not tampering.
///
///   uint64_t h = Fnv1a64(bytes);                       // of one buffer
///   h = Fnv1a64(more, h);                              // continued over a second one
///   Hex64(h)                                           // "cbf29ce484222325": 16 lowercase hex digits

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace difftop {

inline constexpr uint64_t kFnv1a64Offset = 14695981039346656037ull;

/// FNV-1a (64 bit) of `size` bytes at `data`, continuing from `h` (the offset basis for a new digest).
uint64_t Fnv1a64(const void* data, std::size_t size, uint64_t h = kFnv1a64Offset);
inline uint64_t Fnv1a64(std::string_view bytes, uint64_t h = kFnv1a64Offset) {
  return Fnv1a64(bytes.data(), bytes.size(), h);
}

/// 16 lowercase hex digits, most significant first.
std::string Hex64(uint64_t h);

}  // namespace difftop
