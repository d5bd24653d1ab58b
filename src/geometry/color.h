// RGB triples. Stored colour is float (geometry is double); sums over many elements
// are accumulated in double (RgbD) and rounded once.
#pragma once

#include <algorithm>
#include <cmath>

namespace penumbra {

template <class T>
struct RgbT {
  T r = 0, g = 0, b = 0;

  constexpr RgbT() = default;
  constexpr RgbT(T r_, T g_, T b_) : r(r_), g(g_), b(b_) {}
  constexpr explicit RgbT(T v) : r(v), g(v), b(v) {}
  template <class U>
  constexpr explicit RgbT(const RgbT<U>& o) : r(T(o.r)), g(T(o.g)), b(T(o.b)) {}

  constexpr T operator[](int i) const { return i == 0 ? r : (i == 1 ? g : b); }
  constexpr T& operator[](int i) { return i == 0 ? r : (i == 1 ? g : b); }
  constexpr RgbT& operator+=(const RgbT& o) { r += o.r; g += o.g; b += o.b; return *this; }
  constexpr RgbT& operator-=(const RgbT& o) { r -= o.r; g -= o.g; b -= o.b; return *this; }
  constexpr RgbT& operator*=(T s) { r *= s; g *= s; b *= s; return *this; }
  constexpr bool operator==(const RgbT&) const = default;

  constexpr T max() const { return std::max({r, g, b}); }
  constexpr T sum() const { return r + g + b; }
  constexpr T mean() const { return (r + g + b) / T(3); }
  /// Rec. 709 luminance.
  constexpr T luminance() const { return T(0.2126) * r + T(0.7152) * g + T(0.0722) * b; }
  bool finite() const { return std::isfinite(r) && std::isfinite(g) && std::isfinite(b); }
  constexpr bool is_black() const { return r == 0 && g == 0 && b == 0; }
};

template <class T> constexpr RgbT<T> operator+(RgbT<T> a, const RgbT<T>& b) { return a += b; }
template <class T> constexpr RgbT<T> operator-(RgbT<T> a, const RgbT<T>& b) { return a -= b; }
template <class T> constexpr RgbT<T> operator*(RgbT<T> a, T s) { return a *= s; }
template <class T> constexpr RgbT<T> operator*(T s, RgbT<T> a) { return a *= s; }
template <class T> constexpr RgbT<T> operator*(const RgbT<T>& a, const RgbT<T>& b) {
  return {a.r * b.r, a.g * b.g, a.b * b.b};
}
template <class T> constexpr RgbT<T> operator/(const RgbT<T>& a, T s) {
  return {a.r / s, a.g / s, a.b / s};
}

using Rgb = RgbT<float>;
using RgbD = RgbT<double>;

/// The display colour (linear) of a discontinuity kind, 0 D0 red, 1 D1
/// blue, 2 D2 green: as `penumbra svg`, `render --wireframe` and the glTF's
/// boundary lines draw them. Kinds beyond 2 are drawn as D2.
constexpr Rgb discontinuity_colour(int kind) {
  return kind <= 0 ? Rgb(1, 0.1f, 0.1f) : kind == 1 ? Rgb(0.2f, 0.4f, 1) : Rgb(0.1f, 0.9f, 0.1f);
}

inline RgbD to_double(const Rgb& c) { return RgbD(c); }
inline Rgb to_float(const RgbD& c) { return Rgb(c); }

}  // namespace penumbra
