/* ------------------------------------------------------------------------------------
 * gradflow-codegen: the lane math of the batch kernel (the generated <name>_lanes.c
 * includes this file after <name>_model.h): sin, cos, tan, exp and log of GRADFLOW_LANES
 * doubles at once, and which implementation runs.
 *
 * With GRADFLOW_MVEC (the generator found glibc's libmvec and links it) on an x86-64 CPU
 * with AVX-512 or AVX2, glibc's vector functions run: the x86-64 vector function ABI names
 * them _ZGVeN8v_<f> (8 doubles in a zmm register) and _ZGVdN4v_<f> (4 in a ymm register),
 * within 4 ulp of the correctly rounded value (glibc's manual). Elsewhere, or when asked,
 * libm runs lane by lane: the lanes then compute bit for bit what CasADi's scalar C does.
 * ---------------------------------------------------------------------------------- */
#include <math.h>

#include "gradflow_lanes.h"

typedef void (*lane_function_t)(double* out, const double* in);
typedef struct {
  lane_function_t sin, cos, tan, exp, log;
} lane_math_t;

#define LANE_LIBM(name)                                           \
  static void lane_libm_##name(double* out, const double* in) {   \
    int l;                                                        \
    for (l = 0; l < GRADFLOW_LANES; ++l) out[l] = name(in[l]);    \
  }
LANE_LIBM(sin)
LANE_LIBM(cos)
LANE_LIBM(tan)
LANE_LIBM(exp)
LANE_LIBM(log)

static const lane_math_t LANE_MATH_LIBM = {lane_libm_sin, lane_libm_cos, lane_libm_tan,
                                           lane_libm_exp, lane_libm_log};

#if defined(GRADFLOW_MVEC) && defined(__x86_64__) && defined(__GNUC__)
#define GRADFLOW_LANES_VECTOR 1
#include <immintrin.h>

#pragma GCC push_options
#pragma GCC target("avx2")
#define LANE_AVX2(name)                                                   \
  __m256d _ZGVdN4v_##name(__m256d);                                       \
  static void lane_avx2_##name(double* out, const double* in) {           \
    _mm256_storeu_pd(out, _ZGVdN4v_##name(_mm256_loadu_pd(in)));          \
    _mm256_storeu_pd(out + 4, _ZGVdN4v_##name(_mm256_loadu_pd(in + 4)));  \
  }
LANE_AVX2(sin)
LANE_AVX2(cos)
LANE_AVX2(tan)
LANE_AVX2(exp)
LANE_AVX2(log)
#pragma GCC pop_options

#pragma GCC push_options
#pragma GCC target("avx512f")
#define LANE_AVX512(name)                                                 \
  __m512d _ZGVeN8v_##name(__m512d);                                       \
  static void lane_avx512_##name(double* out, const double* in) {         \
    _mm512_storeu_pd(out, _ZGVeN8v_##name(_mm512_loadu_pd(in)));          \
  }
LANE_AVX512(sin)
LANE_AVX512(cos)
LANE_AVX512(tan)
LANE_AVX512(exp)
LANE_AVX512(log)
#pragma GCC pop_options

static const lane_math_t LANE_MATH_AVX2 = {lane_avx2_sin, lane_avx2_cos, lane_avx2_tan,
                                           lane_avx2_exp, lane_avx2_log};
static const lane_math_t LANE_MATH_AVX512 = {lane_avx512_sin, lane_avx512_cos,
                                             lane_avx512_tan, lane_avx512_exp,
                                             lane_avx512_log};

/* The best the CPU runs. */
static int lanes_best(void) {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f")) return GRADFLOW_LANES_AVX512;
  if (__builtin_cpu_supports("avx2")) return GRADFLOW_LANES_AVX2;
  return GRADFLOW_LANES_LIBM;
}
#else
#define GRADFLOW_LANES_VECTOR 0
static int lanes_best(void) { return GRADFLOW_LANES_LIBM; }
#endif

/* The implementation in use (-1: not chosen yet: the best the CPU runs). */
static int lanes_in_use = -1;

/* Choose what runs: request GRADFLOW_LANES_NONE or _LIBM, or -2 for the best the CPU
 * runs; -1 only asks. Returns what runs now. (For tests and benchmarks: the default is the
 * best.) */
int GRADFLOW_MODEL(lane_mode)(int request) {
  if (request == -2 || (request == -1 && lanes_in_use < 0)) lanes_in_use = lanes_best();
  else if (request == GRADFLOW_LANES_NONE || request == GRADFLOW_LANES_LIBM)
    lanes_in_use = request;
  return lanes_in_use;
}

static const lane_math_t* lane_math(void) {
#if GRADFLOW_LANES_VECTOR
  if (lanes_in_use == GRADFLOW_LANES_AVX512) return &LANE_MATH_AVX512;
  if (lanes_in_use == GRADFLOW_LANES_AVX2) return &LANE_MATH_AVX2;
#endif
  return &LANE_MATH_LIBM;
}
