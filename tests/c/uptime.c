/* The tick clock after an uptime: a controller started at t0 = UPTIME (seconds) on a tick
 * counter that starts at TICK0 (so that it wraps when asked), fed the model's x0 at every
 * 1 ms tick for TICKS ticks; prints "u u_1 ... u_m" per tick. Built twice (float and double)
 * by tests/test_firmware.py with -DMODEL, -DUPPER, -DHEADER, -DUPTIME, -DTICK0, -DTICKS and
 * -DX0='{...}'. */
#include <stdint.h>
#include <stdio.h>

#include HEADER

#define CONCAT_(a, b) a##b
#define CONCAT(a, b) CONCAT_(a, b)
#define API(name) CONCAT(MODEL, name)
#define REAL CONCAT(MODEL, _real)
#define CONTROLLER CONCAT(MODEL, _controller)

static CONTROLLER controller;

int main(void) {
  const REAL p[] = CONCAT(UPPER, _DEFAULT_PARAMETERS);
  const REAL x[] = X0;
  REAL u[CONCAT(UPPER, _M)];
  uint32_t k;
  int i;
  if (API(_controller_init)(&controller, p, CONCAT(UPPER, _DEFAULT_GAMMA),
                            CONCAT(UPPER, _DEFAULT_EPSILON), UPTIME, NULL)) return 3;
  if (API(_controller_set_tick)(&controller, (REAL)0.001)) return 4;
  for (k = 0; k < TICKS; ++k) {
    if (API(_controller_tick)(&controller, x, (uint32_t)(TICK0 + k), u)) return 5;
    printf("u");
    for (i = 0; i < CONCAT(UPPER, _M); ++i) printf(" %.9g", (double)u[i]);
    printf("\n");
  }
  return 0;
}
