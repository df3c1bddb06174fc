#pragma once
// Four contacts side by side: each of the four lanes of a 256-bit register holds one contact's
// value (D4), and a 3-vector of four contacts is three such registers (V4x3). A contact law
// written on these runs four contacts per instruction, with no horizontal sums: a dot product
// is two fused multiply-adds and a product, where a packed 3-vector (packed_vec3.h) needs a
// shuffle, two adds and a product and waits on each.
//
// Loads and stores go through transposes with packed 3-vectors (P3): four P3 rows (one per
// contact) become the x, y, z and fourth lanes of four contacts and back.
//
// Without AVX2 and FMA the same types are four scalars each, with the same results as the
// AVX2 build except for the roundings of fused products.
#include <cmath>

#include "solver/dem/packed_vec3.h"

namespace bedtwin::dem::packed {

#ifdef BEDTWIN_PACKED_VEC3_AVX2

struct D4 {
  __m256d v;
};
struct M4 {  // a lane mask: all ones where true
  __m256d m;
};

inline D4 set1(double a) { return {_mm256_set1_pd(a)}; }
inline D4 load4(const double* a) { return {_mm256_loadu_pd(a)}; }
inline void store4(double* a, D4 x) { _mm256_storeu_pd(a, x.v); }
inline D4 lanes(double a, double b, double c, double d) { return {_mm256_setr_pd(a, b, c, d)}; }
inline D4 operator+(D4 a, D4 b) { return {_mm256_add_pd(a.v, b.v)}; }
inline D4 operator-(D4 a, D4 b) { return {_mm256_sub_pd(a.v, b.v)}; }
inline D4 operator*(D4 a, D4 b) { return {_mm256_mul_pd(a.v, b.v)}; }
inline D4 operator/(D4 a, D4 b) { return {_mm256_div_pd(a.v, b.v)}; }
inline D4 operator-(D4 a) { return {_mm256_sub_pd(_mm256_setzero_pd(), a.v)}; }
inline D4 fmadd(D4 a, D4 b, D4 c) { return {_mm256_fmadd_pd(a.v, b.v, c.v)}; }    // a b + c
inline D4 fnmadd(D4 a, D4 b, D4 c) { return {_mm256_fnmadd_pd(a.v, b.v, c.v)}; }  // c − a b
inline D4 fmsub(D4 a, D4 b, D4 c) { return {_mm256_fmsub_pd(a.v, b.v, c.v)}; }    // a b − c
inline D4 sqrt(D4 a) { return {_mm256_sqrt_pd(a.v)}; }
inline D4 max(D4 a, D4 b) { return {_mm256_max_pd(a.v, b.v)}; }
inline D4 min(D4 a, D4 b) { return {_mm256_min_pd(a.v, b.v)}; }
inline M4 operator>(D4 a, D4 b) { return {_mm256_cmp_pd(a.v, b.v, _CMP_GT_OQ)}; }
inline M4 operator!=(D4 a, D4 b) { return {_mm256_cmp_pd(a.v, b.v, _CMP_NEQ_UQ)}; }
inline M4 operator&(M4 a, M4 b) { return {_mm256_and_pd(a.m, b.m)}; }
inline M4 and_not(M4 a, M4 b) { return {_mm256_andnot_pd(b.m, a.m)}; }  // a and not b
inline D4 select(M4 m, D4 a, D4 b) { return {_mm256_blendv_pd(b.v, a.v, m.m)}; }  // m ? a : b
inline bool any(M4 m) { return _mm256_movemask_pd(m.m) != 0; }
inline int bits(M4 m) { return _mm256_movemask_pd(m.m); }  // lane k → bit k
inline double lane(D4 a, int k) {
  alignas(32) double t[4];
  _mm256_store_pd(t, a.v);
  return t[k];
}

// Rows a, b, c, d (one contact each) → lanes x, y, z, w (the rows' first to fourth entries).
inline void transpose(__m256d a, __m256d b, __m256d c, __m256d d, D4& x, D4& y, D4& z, D4& w) {
  const __m256d ab_lo = _mm256_unpacklo_pd(a, b), ab_hi = _mm256_unpackhi_pd(a, b);
  const __m256d cd_lo = _mm256_unpacklo_pd(c, d), cd_hi = _mm256_unpackhi_pd(c, d);
  x.v = _mm256_permute2f128_pd(ab_lo, cd_lo, 0x20);
  y.v = _mm256_permute2f128_pd(ab_hi, cd_hi, 0x20);
  z.v = _mm256_permute2f128_pd(ab_lo, cd_lo, 0x31);
  w.v = _mm256_permute2f128_pd(ab_hi, cd_hi, 0x31);
}
// Four rows of four doubles each (a record such as (ξ, S_t)) ↔ lanes.
inline void load_rows(const double* r0, const double* r1, const double* r2, const double* r3, D4& x,
                      D4& y, D4& z, D4& w) {
  transpose(_mm256_loadu_pd(r0), _mm256_loadu_pd(r1), _mm256_loadu_pd(r2), _mm256_loadu_pd(r3), x,
            y, z, w);
}
inline void store_rows(D4 x, D4 y, D4 z, D4 w, double* r[4], int n) {
  D4 a, b, c, d;
  transpose(x.v, y.v, z.v, w.v, a, b, c, d);
  const __m256d rows[4] = {a.v, b.v, c.v, d.v};
  for (int k = 0; k < n; ++k) _mm256_storeu_pd(r[k], rows[k]);
}

#else

struct D4 {
  double v[4];
};
struct M4 {
  bool m[4];
};
template <class F>
inline D4 each(F f) {
  D4 r;
  for (int k = 0; k < 4; ++k) r.v[k] = f(k);
  return r;
}
inline D4 set1(double a) { return {{a, a, a, a}}; }
inline D4 load4(const double* a) { return {{a[0], a[1], a[2], a[3]}}; }
inline void store4(double* a, D4 x) {
  for (int k = 0; k < 4; ++k) a[k] = x.v[k];
}
inline D4 lanes(double a, double b, double c, double d) { return {{a, b, c, d}}; }
inline D4 operator+(D4 a, D4 b) { return each([&](int k) { return a.v[k] + b.v[k]; }); }
inline D4 operator-(D4 a, D4 b) { return each([&](int k) { return a.v[k] - b.v[k]; }); }
inline D4 operator*(D4 a, D4 b) { return each([&](int k) { return a.v[k] * b.v[k]; }); }
inline D4 operator/(D4 a, D4 b) { return each([&](int k) { return a.v[k] / b.v[k]; }); }
inline D4 operator-(D4 a) { return each([&](int k) { return -a.v[k]; }); }
// Without FMA hardware std::fma is a library call: a product and a sum instead.
inline D4 fmadd(D4 a, D4 b, D4 c) { return each([&](int k) { return a.v[k] * b.v[k] + c.v[k]; }); }
inline D4 fnmadd(D4 a, D4 b, D4 c) { return each([&](int k) { return c.v[k] - a.v[k] * b.v[k]; }); }
inline D4 fmsub(D4 a, D4 b, D4 c) { return each([&](int k) { return a.v[k] * b.v[k] - c.v[k]; }); }
inline D4 sqrt(D4 a) { return each([&](int k) { return std::sqrt(a.v[k]); }); }
inline D4 max(D4 a, D4 b) { return each([&](int k) { return a.v[k] > b.v[k] ? a.v[k] : b.v[k]; }); }
inline D4 min(D4 a, D4 b) { return each([&](int k) { return a.v[k] < b.v[k] ? a.v[k] : b.v[k]; }); }
inline M4 operator>(D4 a, D4 b) { return {{a.v[0] > b.v[0], a.v[1] > b.v[1], a.v[2] > b.v[2], a.v[3] > b.v[3]}}; }
inline M4 operator!=(D4 a, D4 b) {
  return {{a.v[0] != b.v[0], a.v[1] != b.v[1], a.v[2] != b.v[2], a.v[3] != b.v[3]}};
}
inline M4 operator&(M4 a, M4 b) { return {{a.m[0] && b.m[0], a.m[1] && b.m[1], a.m[2] && b.m[2], a.m[3] && b.m[3]}}; }
inline M4 and_not(M4 a, M4 b) {
  return {{a.m[0] && !b.m[0], a.m[1] && !b.m[1], a.m[2] && !b.m[2], a.m[3] && !b.m[3]}};
}
inline D4 select(M4 m, D4 a, D4 b) { return each([&](int k) { return m.m[k] ? a.v[k] : b.v[k]; }); }
inline int bits(M4 m) { return m.m[0] | m.m[1] << 1 | m.m[2] << 2 | m.m[3] << 3; }
inline bool any(M4 m) { return bits(m) != 0; }
inline double lane(D4 a, int k) { return a.v[k]; }

inline void load_rows(const double* r0, const double* r1, const double* r2, const double* r3, D4& x,
                      D4& y, D4& z, D4& w) {
  const double* r[4] = {r0, r1, r2, r3};
  for (int k = 0; k < 4; ++k) {
    x.v[k] = r[k][0];
    y.v[k] = r[k][1];
    z.v[k] = r[k][2];
    w.v[k] = r[k][3];
  }
}
inline void store_rows(D4 x, D4 y, D4 z, D4 w, double* r[4], int n) {
  for (int k = 0; k < n; ++k) {
    r[k][0] = x.v[k];
    r[k][1] = y.v[k];
    r[k][2] = z.v[k];
    r[k][3] = w.v[k];
  }
}

#endif

// Three lanes of four contacts: a 3-vector each.
struct V4x3 {
  D4 x, y, z;
};
inline V4x3 operator+(const V4x3& a, const V4x3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V4x3 operator-(const V4x3& a, const V4x3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V4x3 operator*(D4 s, const V4x3& a) { return {s * a.x, s * a.y, s * a.z}; }
inline V4x3 fmadd(D4 s, const V4x3& b, const V4x3& a) {  // a + s b
  return {fmadd(s, b.x, a.x), fmadd(s, b.y, a.y), fmadd(s, b.z, a.z)};
}
inline V4x3 fnmadd(D4 s, const V4x3& b, const V4x3& a) {  // a − s b
  return {fnmadd(s, b.x, a.x), fnmadd(s, b.y, a.y), fnmadd(s, b.z, a.z)};
}
inline D4 dot(const V4x3& a, const V4x3& b) { return fmadd(a.x, b.x, fmadd(a.y, b.y, a.z * b.z)); }
inline D4 squared_norm(const V4x3& a) { return dot(a, a); }
inline V4x3 cross(const V4x3& a, const V4x3& b) {
  return {fmsub(a.y, b.z, a.z * b.y), fmsub(a.z, b.x, a.x * b.z), fmsub(a.x, b.y, a.y * b.x)};
}
inline V4x3 select(M4 m, const V4x3& a, const V4x3& b) {
  return {select(m, a.x, b.x), select(m, a.y, b.y), select(m, a.z, b.z)};
}

// Four packed 3-vectors (one contact each) ↔ a V4x3.
#ifdef BEDTWIN_PACKED_VEC3_AVX2
inline V4x3 from_rows(P3 a, P3 b, P3 c, P3 d) {
  V4x3 r;
  D4 w;
  transpose(a.v, b.v, c.v, d.v, r.x, r.y, r.z, w);
  return r;
}
inline void to_rows(const V4x3& v, P3 out[4]) {
  D4 a, b, c, d;
  transpose(v.x.v, v.y.v, v.z.v, _mm256_setzero_pd(), a, b, c, d);
  out[0] = {a.v};
  out[1] = {b.v};
  out[2] = {c.v};
  out[3] = {d.v};
}
#else
inline V4x3 from_rows(P3 a, P3 b, P3 c, P3 d) {
  return {{{a.x, b.x, c.x, d.x}}, {{a.y, b.y, c.y, d.y}}, {{a.z, b.z, c.z, d.z}}};
}
inline void to_rows(const V4x3& v, P3 out[4]) {
  for (int k = 0; k < 4; ++k) out[k] = {v.x.v[k], v.y.v[k], v.z.v[k]};
}
#endif

}  // namespace bedtwin::dem::packed
