/* A firmware-style user of the generated C for models/unicycle_stabilize.yaml, without Python.
 *
 * stdin:  K, then K lines "x1 x2 x3 t"           -> prints a(x, t) for each (gamma = 1)
 *         x0 (3 numbers), t0, intervals, substeps, eps, gamma
 *                                                -> prints the pi_eps states at the sampling
 *                                                   instants, then the controller's u at them
 */
#include <stdio.h>
#include <stdlib.h>

#include "unicycle_stabilize.h"

int main(void) {
  const double p[3] = {1.0, -1.0, 3.14159265358979323846};
  double x0[3], t0, eps, gamma, fault[4];
  long k, count, intervals, rows;
  int substeps, status;
  if (scanf("%ld", &count) != 1) return 2;
  for (k = 0; k < count; ++k) {
    double x[3], t, a[3];
    if (scanf("%lf %lf %lf %lf", &x[0], &x[1], &x[2], &t) != 4) return 2;
    status = unicycle_stabilize_coefficients_checked(x, t, p, 1.0, a);
    if (status != UNICYCLE_STABILIZE_OK) return 3;
    printf("a %.17g %.17g %.17g\n", a[0], a[1], a[2]);
  }
  if (scanf("%lf %lf %lf %lf %ld %d %lf %lf", &x0[0], &x0[1], &x0[2], &t0, &intervals,
            &substeps, &eps, &gamma) != 8) return 2;
  rows = unicycle_stabilize_rows(intervals, substeps, UNICYCLE_STABILIZE_KEEP_SAMPLES);
  {
    double* t = malloc(sizeof(double) * rows);
    double* x = malloc(sizeof(double) * rows * 3);
    double* u = malloc(sizeof(double) * rows * 2);
    unicycle_stabilize_controller controller;
    if (!t || !x || !u) return 4;
    status = unicycle_stabilize_simulate(x0, t0, intervals, substeps, eps, gamma, p,
                                         NULL, UNICYCLE_STABILIZE_MODE_PI,
                                         UNICYCLE_STABILIZE_KEEP_SAMPLES, t, x, u, NULL, NULL,
                                         NULL, NULL, fault);
    if (status != UNICYCLE_STABILIZE_OK) return 5;
    for (k = 0; k < rows; ++k) printf("x %.17g %.17g %.17g %.17g\n", t[k], x[3 * k], x[3 * k + 1], x[3 * k + 2]);
    if (unicycle_stabilize_controller_init(&controller, p, gamma, eps, t0, NULL)) return 6;
    for (k = 0; k + 1 < rows; ++k) {
      double control[2];
      if (unicycle_stabilize_controller_step(&controller, &x[3 * k], t[k], control)) return 7;
      printf("u %.17g %.17g\n", control[0], control[1]);
    }
    free(t); free(x); free(u);
  }
  return 0;
}
