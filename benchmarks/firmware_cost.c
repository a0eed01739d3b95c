/* Instructions per <name>_controller_tick on QEMU's mps2-an386 (Cortex-M4F, float), counted
 * with -icount shift=0 (one instruction per virtual nanosecond) by the SysTick timer, which
 * QEMU clocks at 25 MHz: 40 instructions per count, calibrated below on a loop of known
 * length. Built by benchmarks/firmware.py with -DMODEL, -DUPPER, -DHEADER and -DX0='{...}'.
 * stdout: "calibration <instructions per count>", "between <instructions per call>",
 * "sample <instructions per call>". */
#include <stdint.h>
#include <stdio.h>

#include HEADER

#define CONCAT_(a, b) a##b
#define CONCAT(a, b) CONCAT_(a, b)
#define API(name) CONCAT(MODEL, name)
#define REAL CONCAT(MODEL, _real)
#define CONTROLLER CONCAT(MODEL, _controller)
#define SYST_CSR (*(volatile uint32_t*)0xE000E010)
#define SYST_RVR (*(volatile uint32_t*)0xE000E014)
#define SYST_CVR (*(volatile uint32_t*)0xE000E018)
#define CALLS 60

static CONTROLLER controller;

static uint32_t elapsed(uint32_t from, uint32_t to) { return (from - to) & 0xFFFFFFu; }

int main(void) {
  const REAL p[] = CONCAT(UPPER, _DEFAULT_PARAMETERS);
  const REAL x[] = X0;
  REAL u[CONCAT(UPPER, _M)];
  uint32_t start, k, between = 0, sampling = 0, loop;
  SYST_RVR = 0xFFFFFF;
  SYST_CVR = 0;
  SYST_CSR = 5;  /* the processor clock, no interrupt */
  start = SYST_CVR;
  for (loop = 0; loop < 100000; ++loop) __asm volatile("nop");
  printf("calibration %.3f\n", 300000.0 / elapsed(start, SYST_CVR));  /* nop, subs, bne */
  if (API(_controller_init)(&controller, p, CONCAT(UPPER, _DEFAULT_GAMMA),
                            CONCAT(UPPER, _DEFAULT_EPSILON), 0.0, NULL)) return 3;
  if (API(_controller_set_tick)(&controller, (REAL)0.001)) return 4;
  for (k = 0; k < CALLS; ++k) {  /* every call samples: a fresh start each time */
    API(_controller_reset)(&controller);
    start = SYST_CVR;
    if (API(_controller_tick)(&controller, x, 0, u)) return 5;
    sampling += elapsed(start, SYST_CVR);
  }
  for (k = 1; k <= CALLS; ++k) {  /* within the first interval (eps / 1 ms ticks > CALLS) */
    start = SYST_CVR;
    if (API(_controller_tick)(&controller, x, k, u)) return 6;
    between += elapsed(start, SYST_CVR);
  }
  printf("between %lu\nsample %lu\n", (unsigned long)between, (unsigned long)sampling);
  return 0;
}
