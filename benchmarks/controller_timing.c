#define _POSIX_C_SOURCE 199309L  /* clock_gettime */
/* ns per call of a generated controller on this machine (no Python): built with
 * -DMODEL=<name> -DHEADER='"<name>_controller.h"'. argv: tick in seconds, calls, the
 * number of parameters P, P parameter values, then the n entries of the state.
 * Prints "ns_per_call <value>". */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include HEADER

#define CONCAT_(a, b) a##b
#define CONCAT(a, b) CONCAT_(a, b)
#define API(name) CONCAT(MODEL, name)
#define REAL CONCAT(MODEL, _real)
#define CONTROLLER CONCAT(MODEL, _controller)

int main(int argc, char** argv) {
  static CONTROLLER c;
  REAL p[300] = {0}, x[64], u[32];
  double tick = argc > 1 ? atof(argv[1]) : 0.002, sink = 0;
  long calls = argc > 2 ? atol(argv[2]) : 100000, k;
  int i, n = (int)(sizeof c.a / sizeof c.a[0]), count = argc > 3 ? atoi(argv[3]) : 0;
  struct timespec start, stop;
  if (count < 0 || count > 256 || argc != 4 + count + n) return 2;
  for (i = 0; i < count; ++i) p[i] = (REAL)atof(argv[4 + i]);
  for (i = 0; i < n; ++i) x[i] = (REAL)atof(argv[4 + count + i]);
  if (API(_controller_init)(&c, p, 1, 0.1, 0.0, NULL)) return 3;
  clock_gettime(CLOCK_MONOTONIC, &start);
  for (k = 0; k < calls; ++k) {
    x[0] += (REAL)1e-9;  /* a measurement that changes, so nothing is hoisted */
    if (API(_controller_step)(&c, x, (double)k * tick, u)) return 4;
    sink += (double)u[0];
  }
  clock_gettime(CLOCK_MONOTONIC, &stop);
  printf("ns_per_call %.1f\n(sink %g)\n", ((double)(stop.tv_sec - start.tv_sec) * 1e9
                                            + (double)(stop.tv_nsec - start.tv_nsec)) / calls, sink);
  return 0;
}
