/* A minimal bare-metal style main loop around the generated controller of
 * models/unicycle_stabilize.yaml (a differential-drive robot):
 *
 *     gradflow-gen models/unicycle_stabilize.yaml -o build
 *     arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard \
 *         -DGRADFLOW_REAL=float -O2 -Ibuild/unicycle_stabilize -c examples/firmware/main.c
 *
 * and build/unicycle_stabilize/unicycle_stabilize_controller.c beside it. Fill in the three
 * stubs for your board; nothing else here allocates, blocks or prints.
 */
#include "unicycle_stabilize_controller.h"

#define RATE_HZ 1000             /* the control loop's rate */
#define WHEEL_RADIUS 0.05f       /* m */
#define HALF_TRACK 0.15f         /* m, half the distance between the wheels */

typedef unicycle_stabilize_real real;

/* --- stubs for the user to fill in ---------------------------------------------------- */
static volatile unsigned long ticks;  /* incremented by a 1 kHz timer interrupt */

static void read_pose(real pose[3]) {  /* x, y, heading from odometry or a tracker */
  pose[0] = 0; pose[1] = 0; pose[2] = 0;
}

static void set_wheel_speeds(real left, real right) {  /* rad/s to the motor drivers */
  (void)left; (void)right;
}

static void wait_for_tick(unsigned long tick) {  /* sleep until the timer reaches `tick` */
  while (ticks < tick) ticks = tick;  /* a stand-in: a real board waits for the interrupt */
}

/* --- the loop --------------------------------------------------------------------------- */
static unicycle_stabilize_controller controller;  /* all state: no heap, no threads */

int control_main(unsigned long steps) {
  const real parameters[3] = {1.0f, -1.0f, 3.14159265f};  /* the target pose xs1, xs2, xs3 */
  unicycle_stabilize_options options;
  unsigned long k;
  unicycle_stabilize_options_default(&options);  /* the model file's limits, hold, ... */
  options.limits[0] = 1.0f;  /* |v| <= 1 m/s (docs/method.md, actuator limits) */
  options.limits[1] = 3.0f;  /* |omega| <= 3 rad/s */
  if (unicycle_stabilize_controller_init(&controller, parameters, 1.0f, 0.1f, 0.0, &options))
    return 1;
  for (k = 0; k < steps; ++k) {
    real pose[3], u[2];
    double t = (double)k / RATE_HZ;  /* the clock stays double */
    wait_for_tick(k);
    read_pose(pose);
    if (unicycle_stabilize_controller_step(&controller, pose, t, u) != UNICYCLE_STABILIZE_OK) {
      set_wheel_speeds(0, 0);  /* F singular or a bad measurement: stop */
      return 2;
    }
    /* u = (v, omega) -> wheel rates of a differential drive */
    set_wheel_speeds((u[0] - HALF_TRACK * u[1]) / WHEEL_RADIUS,
                     (u[0] + HALF_TRACK * u[1]) / WHEEL_RADIUS);
  }
  return 0;
}

#ifndef GRADFLOW_NO_MAIN
int main(void) { return control_main(2000); }
#endif
