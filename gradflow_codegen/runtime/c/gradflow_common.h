/* ------------------------------------------------------------------------------------
 * gradflow-codegen: what every static C source of a package shares: the real type's math
 * functions, NaN/Inf tests by the bits, and the linkage of the internal toolkit.
 *
 * The static sources (gradflow_*.c) are the same for every model: they are compiled
 * against the package's generated <name>_model.h (sizes, tables, the name prefix), which
 * the including translation unit has included first.
 * ---------------------------------------------------------------------------------- */
#ifndef GRADFLOW_COMMON_H
#define GRADFLOW_COMMON_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#ifndef GRADFLOW_REAL_KIND
#error "include the package's <name>_model.h before the static C sources"
#endif

/* libm's function of the real type: sinf, sqrtf ... in float builds, sin, sqrt ... in
 * double ones (a float build never computes in double by accident). */
#if GRADFLOW_REAL_KIND == 1
#define GRADFLOW_MATH(function) function##f
#define GRADFLOW_REAL_EPSILON 1.1920929e-7f /* FLT_EPSILON */
#else
#define GRADFLOW_MATH(function) function
#define GRADFLOW_REAL_EPSILON 2.220446049250313e-16 /* DBL_EPSILON */
#endif
#define real_sin GRADFLOW_MATH(sin)
#define real_cos GRADFLOW_MATH(cos)
#define real_sqrt GRADFLOW_MATH(sqrt)
#define real_cbrt GRADFLOW_MATH(cbrt)
#define real_fabs GRADFLOW_MATH(fabs)
#define real_floor GRADFLOW_MATH(floor)
#define real_fmod GRADFLOW_MATH(fmod)

/* The toolkit the controller and the simulation loop share: internal to the translation
 * unit (never exported); a build that uses only part of it does not warn. */
#if defined(__GNUC__)
#define GRADFLOW_INTERNAL static __attribute__((unused))
#else
#define GRADFLOW_INTERNAL static
#endif
/* A function kept out of line, so that its stack frame and those of the functions beside
 * it on the call path do not add up (the controller's stack budget). */
#if defined(__GNUC__)
#define GRADFLOW_OUT_OF_LINE __attribute__((noinline))
#else
#define GRADFLOW_OUT_OF_LINE
#endif

#define GRADFLOW_PI 3.14159265358979323846
#define TWO_PI (2.0 * GRADFLOW_PI)

/* NaN and Inf by their bits: -ffast-math and -Ofast let a compiler assume that no value is
 * NaN or Inf and drop isfinite() and (x > 0) tests of them; these survive. */
#if GRADFLOW_REAL_KIND == 1
typedef uint32_t real_bits_t;
#define REAL_EXPONENT_BITS 0x7F800000u
#define REAL_MANTISSA_BITS 0x007FFFFFu
#else
typedef uint64_t real_bits_t;
#define REAL_EXPONENT_BITS 0x7FF0000000000000u
#define REAL_MANTISSA_BITS 0x000FFFFFFFFFFFFFu
#endif
GRADFLOW_INTERNAL real_bits_t real_bits(real_t v) {
  real_bits_t bits;
  memcpy(&bits, &v, sizeof bits);
  return bits;
}
GRADFLOW_INTERNAL int real_finite(real_t v) {
  return (real_bits(v) & REAL_EXPONENT_BITS) != REAL_EXPONENT_BITS;
}
GRADFLOW_INTERNAL int real_nan(real_t v) {
  const real_bits_t bits = real_bits(v);
  return (bits & REAL_EXPONENT_BITS) == REAL_EXPONENT_BITS && (bits & REAL_MANTISSA_BITS) != 0;
}
GRADFLOW_INTERNAL int double_finite(double v) {
  uint64_t bits;
  memcpy(&bits, &v, sizeof bits);
  return (bits & 0x7FF0000000000000u) != 0x7FF0000000000000u;
}

GRADFLOW_INTERNAL int finite_all(const real_t* v, int count) {
  int i;
  for (i = 0; i < count; ++i)
    if (!real_finite(v[i])) return 0;
  return 1;
}

#endif
