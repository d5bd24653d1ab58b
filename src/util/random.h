// Deterministic random numbers: seeds derive from ids (vertex, pixel, light),
// never from threads, so output is bitwise identical at any thread count.
#pragma once

#include <cstdint>

namespace penumbra {

/// SplitMix64 finaliser: a good 64-bit hash, used to combine ids into seeds.
constexpr std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}
constexpr std::uint64_t hash_ids(std::uint64_t a, std::uint64_t b = 0, std::uint64_t c = 0) {
  return mix64(mix64(mix64(a) ^ b) ^ c);
}

/// PCG32 (O'Neill 2014): small state, good statistics.
class Rng {
 public:
  explicit Rng(std::uint64_t seed, std::uint64_t stream = 0)
      : state_(0), inc_((stream << 1u) | 1u) {
    next_u32();
    state_ += seed;
    next_u32();
  }
  std::uint32_t next_u32() {
    const std::uint64_t old = state_;
    state_ = old * 6364136223846793005ull + inc_;
    const auto xorshifted = std::uint32_t(((old >> 18u) ^ old) >> 27u);
    const auto rot = std::uint32_t(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((-rot) & 31));
  }
  /// Uniform in [0, 1).
  double uniform() { return double(next_u32()) * 0x1p-32; }

 private:
  std::uint64_t state_;
  std::uint64_t inc_;
};

}  // namespace penumbra
