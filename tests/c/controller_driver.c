/* The generated controller alone, for any model: built with -DMODEL=<name> and
 * -DHEADER='"<name>_controller.h"', linked without threads.
 *
 * stdin:  P, then P parameter values, gamma, eps, t0, K; then K lines "t x_1 ... x_n"
 * stdout: for each line, "u u_1 ... u_m" from controller A, then "a a_1 ... a_n" (A's frozen
 *         coefficients); a second controller B, stepped in the same loop on the mirrored
 *         state -x, prints "b u_1 ... u_m" (two controllers side by side stay independent).
 */
#include <stdio.h>
#include <string.h>

#include HEADER

#define CONCAT_(a, b) a##b
#define CONCAT(a, b) CONCAT_(a, b)
#define API(name) CONCAT(MODEL, name)
#define REAL CONCAT(MODEL, _real)
#define CONTROLLER CONCAT(MODEL, _controller)

int main(void) {
  REAL p[300], x[64], mirrored[64], u[32];
  CONTROLLER a, b;
  double gamma, eps, t0, value, t;
  int count, k, i, n = (int)(sizeof a.a / sizeof a.a[0]), m;
  if (scanf("%d", &count) != 1 || count < 0 || count > 256) return 2;
  for (k = 0; k < count; ++k) {
    if (scanf("%lf", &value) != 1) return 2;
    p[k] = (REAL)value;
  }
  if (scanf("%lf %lf %lf %d %d", &gamma, &eps, &t0, &m, &count) != 5) return 2;
  if (API(_controller_init)(&a, p, (REAL)gamma, eps, t0, NULL)) return 3;
  if (API(_controller_init)(&b, p, (REAL)gamma, eps, t0, NULL)) return 3;
  for (k = 0; k < count; ++k) {
    if (scanf("%lf", &t) != 1) return 2;
    for (i = 0; i < n; ++i) {
      if (scanf("%lf", &value) != 1) return 2;
      x[i] = (REAL)value;
      mirrored[i] = (REAL)-value;
    }
    if (API(_controller_step)(&a, x, t, u)) return 4;
    printf("u");
    for (i = 0; i < m; ++i) printf(" %.17g", (double)u[i]);
    printf("\na");
    for (i = 0; i < n; ++i) printf(" %.17g", (double)a.a[i]);
    if (API(_controller_step)(&b, mirrored, t, u)) return 4;
    printf("\nb");
    for (i = 0; i < m; ++i) printf(" %.17g", (double)u[i]);
    printf("\n");
  }
  return 0;
}
