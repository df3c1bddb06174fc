#pragma once
// A 3-vector held in one 256-bit register (x, y, z, 0), for the hot contact loop. Eigen keeps a
// Vector3d in three scalars, so each of its sums, products and cross products costs three to
// nine instructions; here most cost one or two, and a contact's instructions fit the processor's
// window with room for the next contact's. The fourth lane is kept at zero by every operation
// (loads fill it with zero, sums and products of zeros stay zero), so dot products may add all
// four lanes.
//
// Without AVX2 and FMA the same type is three scalars: results then differ from the AVX2 build
// in the last bits (roundings of fused products, the order of additions in dot products), never
// between thread counts.
#include <Eigen/Core>
#include <cmath>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define BEDTWIN_PACKED_VEC3_AVX2 1
#endif

namespace bedtwin::dem::packed {

using Vec3 = Eigen::Vector3d;

#ifdef BEDTWIN_PACKED_VEC3_AVX2

struct P3 {
  __m256d v;
};

inline P3 load(const Vec3& a) {
  // Lanes x, y from one 128-bit load, z with zero above it from a scalar load.
  const __m128d lo = _mm_loadu_pd(a.data());
  const __m128d hi = _mm_load_sd(a.data() + 2);
  return {_mm256_insertf128_pd(_mm256_castpd128_pd256(lo), hi, 1)};
}
inline void store(Vec3& a, P3 p) {
  _mm_storeu_pd(a.data(), _mm256_castpd256_pd128(p.v));
  _mm_store_sd(a.data() + 2, _mm256_extractf128_pd(p.v, 1));
}
// (a.x, a.y, a.z, w) to four doubles aligned on 32 bytes.
inline void store_row(double* row, P3 a, double w) {
  _mm256_store_pd(row, _mm256_blend_pd(a.v, _mm256_set1_pd(w), 0x8));
}
inline P3 zero() { return {_mm256_setzero_pd()}; }
// (a, b, 0): two scalars carried as one vector.
inline P3 two(double a, double b) { return {_mm256_setr_pd(a, b, 0.0, 0.0)}; }
// a where keep, else zero, without a branch.
inline P3 keep_if(P3 a, bool keep) {
  return {_mm256_and_pd(a.v, _mm256_castsi256_pd(_mm256_set1_epi64x(-static_cast<long long>(keep))))};
}
inline double first(P3 a) { return _mm256_cvtsd_f64(a.v); }
inline double second(P3 a) { return _mm_cvtsd_f64(_mm_unpackhi_pd(_mm256_castpd256_pd128(a.v), _mm256_castpd256_pd128(a.v))); }
inline P3 operator+(P3 a, P3 b) { return {_mm256_add_pd(a.v, b.v)}; }
inline P3 operator-(P3 a, P3 b) { return {_mm256_sub_pd(a.v, b.v)}; }
inline P3 operator-(P3 a) { return {_mm256_sub_pd(_mm256_setzero_pd(), a.v)}; }
inline P3 operator*(double s, P3 a) { return {_mm256_mul_pd(_mm256_set1_pd(s), a.v)}; }
inline P3& operator+=(P3& a, P3 b) { return a = a + b; }
inline P3& operator-=(P3& a, P3 b) { return a = a - b; }
// a + s b and a − s b in one rounding per lane.
inline P3 fmadd(double s, P3 b, P3 a) { return {_mm256_fmadd_pd(_mm256_set1_pd(s), b.v, a.v)}; }
inline P3 fnmadd(double s, P3 b, P3 a) { return {_mm256_fnmadd_pd(_mm256_set1_pd(s), b.v, a.v)}; }

inline double dot(P3 a, P3 b) {
  const __m256d m = _mm256_mul_pd(a.v, b.v);
  const __m128d s = _mm_add_pd(_mm256_castpd256_pd128(m), _mm256_extractf128_pd(m, 1));
  return _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));  // (x + z) + y
}
inline double squared_norm(P3 a) { return dot(a, a); }

// a × b = (a · b.yzx − a.yzx · b).yzx
inline P3 cross(P3 a, P3 b) {
  constexpr int kYzx = _MM_SHUFFLE(3, 0, 2, 1);
  const __m256d a_yzx = _mm256_permute4x64_pd(a.v, kYzx);
  const __m256d b_yzx = _mm256_permute4x64_pd(b.v, kYzx);
  const __m256d c = _mm256_fmsub_pd(a.v, b_yzx, _mm256_mul_pd(a_yzx, b.v));
  return {_mm256_permute4x64_pd(c, kYzx)};
}

#else

struct P3 {
  double x, y, z;
};
inline P3 load(const Vec3& a) { return {a.x(), a.y(), a.z()}; }
inline void store(Vec3& a, P3 p) { a = Vec3(p.x, p.y, p.z); }
inline void store_row(double* row, P3 a, double w) {
  row[0] = a.x;
  row[1] = a.y;
  row[2] = a.z;
  row[3] = w;
}
inline P3 zero() { return {0.0, 0.0, 0.0}; }
inline P3 two(double a, double b) { return {a, b, 0.0}; }
inline P3 keep_if(P3 a, bool keep) { return keep ? a : zero(); }
inline double first(P3 a) { return a.x; }
inline double second(P3 a) { return a.y; }
inline P3 operator+(P3 a, P3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline P3 operator-(P3 a, P3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline P3 operator-(P3 a) { return {-a.x, -a.y, -a.z}; }
inline P3 operator*(double s, P3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline P3& operator+=(P3& a, P3 b) { return a = a + b; }
inline P3& operator-=(P3& a, P3 b) { return a = a - b; }
// Without FMA hardware std::fma is a library call: a product and a sum instead.
inline P3 fmadd(double s, P3 b, P3 a) { return {a.x + s * b.x, a.y + s * b.y, a.z + s * b.z}; }
inline P3 fnmadd(double s, P3 b, P3 a) { return {a.x - s * b.x, a.y - s * b.y, a.z - s * b.z}; }
inline double dot(P3 a, P3 b) { return (a.x * b.x + a.z * b.z) + a.y * b.y; }
inline double squared_norm(P3 a) { return dot(a, a); }
inline P3 cross(P3 a, P3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
#endif

}  // namespace bedtwin::dem::packed
