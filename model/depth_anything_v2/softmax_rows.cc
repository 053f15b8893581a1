#include "model/depth_anything_v2/softmax_rows.h"

#include <cmath>
#include <cstdint>
#include <vector>

#include <ATen/ops/_softmax.h>

#include "model/cpu_kernels.h"

#if defined(__x86_64__)
#include <immintrin.h>
#define DEPTH_AVX512 __attribute__((target("avx512f,avx512bw,avx512dq,avx512vl")))
#endif

namespace depth::model {
namespace {

#if defined(__x86_64__)

// e^x for x <= 0 (x - the row's max): x = n ln 2 + r, |r| <= ln 2 / 2, e^r
// by Cephes's expf polynomial, times 2^n by scalef. Below -104, where e^x
// rounds to 0 in fp32, x is clamped and the result is 0.
DEPTH_AVX512 inline __m512 Exp(__m512 x) {
  x = _mm512_max_ps(x, _mm512_set1_ps(-104.0f));
  const __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341f)),
                                        _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  // ln 2 in two parts, the first exact in 9 bits, so that n * hi is exact.
  __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693359375f), x);
  r = _mm512_fnmadd_ps(n, _mm512_set1_ps(-2.12194440e-4f), r);
  __m512 p = _mm512_set1_ps(1.9875691500e-4f);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.3981999507e-3f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(8.3334519073e-3f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(4.1665795894e-2f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.6666665459e-1f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(5.0000001201e-1f));
  const __m512 e_r = _mm512_add_ps(_mm512_fmadd_ps(p, _mm512_mul_ps(r, r), r), _mm512_set1_ps(1.0f));
  return _mm512_scalef_ps(e_r, n);
}

// Lanes [0, count) of a 16-lane vector, 0 < count < 16.
DEPTH_AVX512 inline __mmask16 FirstLanes(int64_t count) {
  return static_cast<__mmask16>((1u << count) - 1);
}

DEPTH_AVX512 inline __m512 Load(const float* p) { return _mm512_loadu_ps(p); }

DEPTH_AVX512 inline __m512 Load(const float* p, __mmask16 lanes, __m512 fill) {
  return _mm512_mask_loadu_ps(fill, lanes, p);
}

DEPTH_AVX512 inline __m512 Widen(__m256i halves) {
  return _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32(halves), 16));
}

DEPTH_AVX512 inline __m512 Load(const c10::BFloat16* p) {
  return Widen(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)));
}

DEPTH_AVX512 inline __m512 Load(const c10::BFloat16* p, __mmask16 lanes, __m512 fill) {
  return _mm512_mask_mov_ps(fill, lanes, Widen(_mm256_maskz_loadu_epi16(lanes, p)));
}

DEPTH_AVX512 inline void Store(float* p, __m512 v) { _mm512_storeu_ps(p, v); }

DEPTH_AVX512 inline void Store(float* p, __mmask16 lanes, __m512 v) {
  _mm512_mask_storeu_ps(p, lanes, v);
}

// Rounded to nearest even, as c10::BFloat16's conversion (finite values).
DEPTH_AVX512 inline __m256i Narrow(__m512 v) {
  const __m512i bits = _mm512_castps_si512(v);
  const __m512i odd = _mm512_and_si512(_mm512_srli_epi32(bits, 16), _mm512_set1_epi32(1));
  const __m512i rounded = _mm512_add_epi32(bits, _mm512_add_epi32(odd, _mm512_set1_epi32(0x7FFF)));
  return _mm512_cvtepi32_epi16(_mm512_srli_epi32(rounded, 16));
}

DEPTH_AVX512 inline void Store(c10::BFloat16* p, __m512 v) {
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), Narrow(v));
}

DEPTH_AVX512 inline void Store(c10::BFloat16* p, __mmask16 lanes, __m512 v) {
  _mm256_mask_storeu_epi16(p, lanes, Narrow(v));
}

// One row: max, then e = exp(x - max) kept in fp32 (in `exps`, L1-sized)
// with its sum, then e / sum. Whole vectors, two at a time (two independent
// max and sum chains: 8% faster), then the tail's lanes.
template <typename T>
DEPTH_AVX512 void SoftmaxRow(T* row, int64_t n, float* exps) {
  const int64_t whole = n / 16 * 16;
  const int64_t pairs = n / 32 * 32;
  const __mmask16 tail = FirstLanes(n - whole);
  const __m512 lowest = _mm512_set1_ps(-INFINITY);
  __m512 max = lowest, other_max = lowest;
  for (int64_t i = 0; i < pairs; i += 32) {
    max = _mm512_max_ps(max, Load(row + i));
    other_max = _mm512_max_ps(other_max, Load(row + i + 16));
  }
  if (pairs < whole) max = _mm512_max_ps(max, Load(row + pairs));
  if (whole < n) max = _mm512_max_ps(max, Load(row + whole, tail, lowest));
  const __m512 row_max = _mm512_set1_ps(_mm512_reduce_max_ps(_mm512_max_ps(max, other_max)));
  __m512 sum = _mm512_setzero_ps(), other_sum = _mm512_setzero_ps();
  for (int64_t i = 0; i < pairs; i += 32) {
    const __m512 e = Exp(_mm512_sub_ps(Load(row + i), row_max));
    const __m512 other_e = Exp(_mm512_sub_ps(Load(row + i + 16), row_max));
    Store(exps + i, e);
    Store(exps + i + 16, other_e);
    sum = _mm512_add_ps(sum, e);
    other_sum = _mm512_add_ps(other_sum, other_e);
  }
  sum = _mm512_add_ps(sum, other_sum);
  if (pairs < whole) {
    const __m512 e = Exp(_mm512_sub_ps(Load(row + pairs), row_max));
    Store(exps + pairs, e);
    sum = _mm512_add_ps(sum, e);
  }
  if (whole < n) {
    const __m512 e = _mm512_maskz_mov_ps(tail, Exp(_mm512_sub_ps(Load(row + whole, tail, row_max), row_max)));
    Store(exps + whole, tail, e);
    sum = _mm512_add_ps(sum, e);
  }
  const __m512 inverse = _mm512_set1_ps(1.0f / _mm512_reduce_add_ps(sum));
  for (int64_t i = 0; i < whole; i += 16) Store(row + i, _mm512_mul_ps(Load(exps + i), inverse));
  if (whole < n) Store(row + whole, tail, _mm512_mul_ps(Load(exps + whole, tail, inverse), inverse));
}

template <typename T>
void SoftmaxRows(T* data, int64_t rows, int64_t n) {
  std::vector<float> exps(n);
  for (int64_t r = 0; r < rows; ++r) SoftmaxRow(data + r * n, n, exps.data());
}

#endif  // __x86_64__

}  // namespace

bool SoftmaxRowsUsesOwnKernel(const torch::Tensor& rows) {
#if defined(__x86_64__)
  return CpuHasAvx512() && rows.device().is_cpu() && rows.dim() == 2 && rows.is_contiguous() &&
         (rows.scalar_type() == torch::kFloat || rows.scalar_type() == torch::kBFloat16);
#else
  return false;
#endif
}

void SoftmaxRowsInPlace(torch::Tensor& rows) {
  if (!SoftmaxRowsUsesOwnKernel(rows)) {
    // In place only where the rows do not overlap what is still to be read.
    if (rows.is_contiguous()) {
      at::_softmax_out(rows, rows, /*dim=*/-1, /*half_to_float=*/false);
    } else {
      rows.copy_(at::_softmax(rows, /*dim=*/-1, /*half_to_float=*/false));
    }
    return;
  }
#if defined(__x86_64__)
  if (rows.scalar_type() == torch::kFloat) {
    SoftmaxRows(rows.data_ptr<float>(), rows.size(0), rows.size(1));
  } else {
    SoftmaxRows(rows.data_ptr<c10::BFloat16>(), rows.size(0), rows.size(1));
  }
#endif
}

}  // namespace depth::model
