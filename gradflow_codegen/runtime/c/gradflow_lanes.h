/* ------------------------------------------------------------------------------------
 * gradflow-codegen: what the loop and the lane kernel (<name>_lanes.c) share: the kernel
 * and the choice of its lane math.
 * ---------------------------------------------------------------------------------- */
#ifndef GRADFLOW_LANES_H
#define GRADFLOW_LANES_H

/* GRADFLOW_LANES (members per group) and GRADFLOW_LANES_NONE, _LIBM, _AVX2, _AVX512 (what
 * steps them) come with the shared numbers in <name>_model.h (runtime/constants.py). */

/* The step over GRADFLOW_LANES members (arguments and results member-innermost; w: the
 * work, LANES_SZ_W rows), in <name>_lanes.c when HAS_LANES; and which lane math it runs
 * (GRADFLOW_LANES_*; request -1 asks, -2 chooses the best, NONE or LIBM force one). */
void GRADFLOW_MODEL(step_pi_lanes)(const double* const* arg, double* const* res,
                                   double (*w)[GRADFLOW_LANES]);
int GRADFLOW_MODEL(lane_mode)(int request);

/* The lanes' arithmetic (the kernel's, and the loop's around it) in AVX-512, AVX2 or SSE2,
 * chosen by the CPU when the library loads (GCC's function multi-versioning; -std=c99
 * fuses no multiply-add, so every clone computes the same numbers). */
#if defined(GRADFLOW_MVEC) && defined(__x86_64__) && defined(__GNUC__)
#define GRADFLOW_LANE_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define GRADFLOW_LANE_CLONES
#endif
/* What a clone calls in the lanes is compiled into each clone (for its instructions). */
#ifdef __GNUC__
#define GRADFLOW_LANE_INLINE __attribute__((always_inline)) inline
#else
#define GRADFLOW_LANE_INLINE
#endif

#endif
