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

#endif
