/* The floor of a batch's sin and cos: CPU time of the lane math alone (glibc's vector
 * functions through runtime/c/gradflow_lanes.c), per 8-lane sin/cos pair, throughput (each
 * call's inputs independent of the last results). Prints the lane math in use and seconds
 * per pair of 8-lane calls. Built by benchmarks/batches.py. */
#include <stdio.h>
#include <time.h>

#define GRADFLOW_LANES 8
#define GRADFLOW_LANES_NONE 0
#define GRADFLOW_LANES_LIBM 1
#define GRADFLOW_LANES_AVX2 2
#define GRADFLOW_LANES_AVX512 3
#define GRADFLOW_MODEL(f) floor_##f
#include "gradflow_lanes.c"

int main(void) {
  double in[GRADFLOW_LANES], s[GRADFLOW_LANES], c[GRADFLOW_LANES], acc[GRADFLOW_LANES];
  double sum = 0;
  const long calls = 20000000;
  const lane_math_t* math;
  clock_t start;
  long k;
  int l;
  floor_lane_mode(-2);
  math = lane_math();
  for (l = 0; l < GRADFLOW_LANES; ++l) in[l] = 0.1 * l - 0.3, acc[l] = 0;
  start = clock();
  for (k = 0; k < calls; ++k) {
    math->sin(s, in);
    math->cos(c, in);
    for (l = 0; l < GRADFLOW_LANES; ++l) {  /* new inputs, not the results: throughput */
      acc[l] += s[l] + c[l];
      in[l] += 1e-9;
    }
  }
  for (l = 0; l < GRADFLOW_LANES; ++l) sum += acc[l];
  printf("%d %.6e %g\n", floor_lane_mode(-1),
         (double)(clock() - start) / CLOCKS_PER_SEC / (double)calls, sum);
  return 0;
}
