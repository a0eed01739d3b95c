/* A closed loop on the target: the generated controller (float on a Cortex-M4F, on its
 * tick clock: no double arithmetic per call) steps a kinematic plant that this program
 * integrates in double (RK4, the control held over each tick). examples/firmware/build.py writes the plant file (the model's fields, x0, the tick
 * rate, the run's length) and builds it with -D'API(f)=<name>##f',
 * -D'CONSTANT(f)=<NAME>##f', -DHEADER='"<name>_controller.h"' and
 * -DPLANT='"<name>-plant.h"'. The names are pasted, never expanded: a model named stdout or
 * NAN (macros of stdio.h and math.h) builds as any other.
 *
 * stdout: "r t x_1 ... x_n u_1 ... u_m" for the first PLANT_PRINTED ticks (t and the state
 * exactly as the controller got them: %.17g and %.9g), then "f x_1 ... x_n" (the final
 * state) and "s <status>" (0: every step OK).
 */
#include <stdio.h>

#include HEADER
#include PLANT

#define REAL API(_real)
#define CONTROLLER API(_controller)

static CONTROLLER controller;

static void rk4(double* x, const double* u, double h) {
  double k1[PLANT_N], k2[PLANT_N], k3[PLANT_N], k4[PLANT_N], y[PLANT_N];
  int i;
  plant(x, u, k1);
  for (i = 0; i < PLANT_N; ++i) y[i] = x[i] + 0.5 * h * k1[i];
  plant(y, u, k2);
  for (i = 0; i < PLANT_N; ++i) y[i] = x[i] + 0.5 * h * k2[i];
  plant(y, u, k3);
  for (i = 0; i < PLANT_N; ++i) y[i] = x[i] + h * k3[i];
  plant(y, u, k4);
  for (i = 0; i < PLANT_N; ++i) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

int main(void) {
  const REAL p[] = CONSTANT(_DEFAULT_PARAMETERS);
  double x[PLANT_N], u[PLANT_M];
  long k;
  int i, status = 0;
  for (i = 0; i < PLANT_N; ++i) x[i] = PLANT_X0[i];
  if (API(_controller_init)(&controller, p, CONSTANT(_DEFAULT_GAMMA),
                            CONSTANT(_DEFAULT_EPSILON), 0.0, NULL)) return 3;
  if (API(_controller_set_tick)(&controller, (REAL)(1.0 / PLANT_RATE))) return 4;
  for (k = 0; k < PLANT_TICKS; ++k) {
    const double t = (double)k / PLANT_RATE;
    REAL measured[PLANT_N], control[PLANT_M];
    for (i = 0; i < PLANT_N; ++i) measured[i] = (REAL)x[i];
    status = API(_controller_tick)(&controller, measured, (uint32_t)k, control);
    if (status) break;
    for (i = 0; i < PLANT_M; ++i) u[i] = (double)control[i];
    if (k < PLANT_PRINTED) {
      printf("r %.17g", t);
      for (i = 0; i < PLANT_N; ++i) printf(" %.9g", (double)measured[i]);
      for (i = 0; i < PLANT_M; ++i) printf(" %.9g", u[i]);
      printf("\n");
    }
    rk4(x, u, 1.0 / PLANT_RATE);
  }
  printf("f");
  for (i = 0; i < PLANT_N; ++i) printf(" %.9g", x[i]);
  printf("\ns %d\n", status);
  return 0;
}
