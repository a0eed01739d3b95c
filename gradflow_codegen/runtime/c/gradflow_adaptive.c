/* ------------------------------------------------------------------------------------
 * gradflow-codegen: adaptive sampling, the same for every model (included by
 * gradflow_controller.c after gradflow_schedule.c): the model's prediction of each
 * candidate interval (RK4 over the interval with the frozen law on its time law) and the
 * choice of the one that decreases log P fastest per second (docs/method.md).
 * ---------------------------------------------------------------------------------- */
#include "gradflow_common.h"

/* The controls at stage i of `steps` RK4 steps over the interval of `frozen` (stage i at r
 * = i / (2 steps)): its time law, the dithers at tau = eps_j s(r) and the feedforward at
 * model time theta + tau. */
static void stage_control(work_t* work, const real_t* p, const real_t* phase0,
                          const frozen_t* frozen, real_t theta, int i, int steps, real_t* u) {
  real_t firsts[NB + 1], seconds[NB + 1], ff[NU + 1], share, rate;
  int has_feedforward;
  time_law(frozen, (real_t)i / (real_t)(2 * steps), &share, &rate);
  dithers(phase0, frozen->length * share, frozen->length, firsts, seconds);
  has_feedforward = feedforward_at(work, p, theta + frozen->length * share, ff);
  frozen_controls(frozen, firsts, seconds, has_feedforward ? ff : NULL, rate, u);
}

/* log P(x, t) (the potential's own log where P is exp of it: finite for any number of
 * obstacles). */
static int log_potential(work_t* work, const real_t* p, const real_t* x, real_t t,
                         real_t* value) {
  work->arg[0] = x; work->arg[1] = &t; work->arg[2] = p; work->res[0] = value;
  if (GRADFLOW_MODEL(log_potential)(work->arg, work->res, work->iw, work->w, 0))
    return GRADFLOW_STATUS_NONFINITE;
  return GRADFLOW_STATUS_OK;
}

/* The model's state at the end of the interval of `frozen` sampled at (x, t), model time
 * theta: PREDICT_STEPS RK4 steps on its time law (the steps the simulation takes by
 * default). */
static int predict(work_t* work, const real_t* p, const real_t* phase0, const frozen_t* frozen,
                   const real_t* x, real_t t, real_t theta, real_t* end) {
  real_t state[NX], u1[NU + 1], u2[NU + 1], u4[NU + 1];
  const real_t h = frozen->stretch * frozen->length / (real_t)PREDICT_STEPS;
  int s;
  memcpy(state, x, sizeof state);
  stage_control(work, p, phase0, frozen, theta, 0, PREDICT_STEPS, u1);
  for (s = 0; s < PREDICT_STEPS; ++s) {
    const real_t time = t + (real_t)s * h;
    stage_control(work, p, phase0, frozen, theta, 2 * s + 1, PREDICT_STEPS, u2);
    stage_control(work, p, phase0, frozen, theta, 2 * s + 2, PREDICT_STEPS, u4);
    work->arg[0] = state; work->arg[1] = &time; work->arg[2] = &h; work->arg[3] = p;
    work->arg[4] = u1; work->arg[5] = u2; work->arg[6] = u4; work->res[0] = end;
    if (GRADFLOW_MODEL(predict_step)(work->arg, work->res, work->iw, work->w, 0)
        || !finite_all(end, NX))
      return GRADFLOW_STATUS_NONFINITE;
    memcpy(state, end, sizeof state);
    memcpy(u1, u4, sizeof u1);
  }
  return GRADFLOW_STATUS_OK;
}

/* The predicted decrease of log P per second of the interval of `frozen` sampled at (x, t)
 * (model time theta; log P there: start): 0 when it does not decrease or the prediction
 * fails (NaN, a failing function). */
GRADFLOW_OUT_OF_LINE
static real_t descent_rate(work_t* work, const real_t* p, const real_t* phase0,
                           const frozen_t* frozen, const real_t* x, real_t t, real_t theta,
                           real_t start) {
  real_t end[NX], final;
  const real_t duration = frozen->stretch * frozen->length;
  if (predict(work, p, phase0, frozen, x, t, theta, end)
      || log_potential(work, p, end, t + duration, &final) || real_nan(final)
      || !(start - final > 0))
    return 0;
  return (start - final) / duration;
}
