/* ------------------------------------------------------------------------------------
 * gradflow-codegen: the classical solution and the gradient flow (included by
 * gradflow_loop.c): the closed loop with a evaluated at every instant, stepped through
 * each grid step by error-controlled Dormand-Prince 5(4) sub-steps; the unlimited gradient
 * flow by fixed RK4 steps.
 * ---------------------------------------------------------------------------------- */

/* Right-hand side of the classical solution or the gradient flow at (y, t), y = (x, tau):
 * tau is the dither clock, dtau/dt = 1 / c(x, t) under limits (tau = t without them; no
 * warp and no hold: they belong to sampled intervals). */
static int rhs(const run_t* run, loop_work_t* work, const double* y, double t, double* ydot,
               double* u, double* stretch) {
  int status, k;
  double a[NX], g[NX], ff[NU + 1], firsts[NB + 1], seconds[NB + 1];
  const double tau = run->limited ? y[NX] : t;
  frozen_t frozen;
  int has_feedforward = 0;
  *stretch = 1.0;
  if (run->mode == GRADFLOW_MODE_CLASSICAL || run->limited) {
    double bound[NU + 1], rate[NU + 1];
    status = solve_coefficients(&work->controller, run->p, run->gamma, y, t, a);
    if (status) return status;
    freeze(a, run->eps, &frozen);
    has_feedforward = feedforward_at(&work->controller, run->p, tau, ff);
    if (run->limited) {
      feedforward_bounds(&work->controller, run->p, tau, run->eps, bound, rate);
      schedule(&frozen, &run->options, run->actuators, bound, rate, 0);
    }
    *stretch = frozen.stretch;
  }
  ydot[NX] = 1.0 / *stretch;
  if (run->mode == GRADFLOW_MODE_GRADIENT) {
    /* the reference flow xdot = -gamma g, g as the controller's sampling function gives it
     * (grad P, or the normalized flow's direction) */
    status = reference_flow(&work->controller, run->p, y, t, g);
    if (status) return status;
    for (k = 0; k < NX; ++k) ydot[k] = -run->gamma * g[k] / *stretch;
    for (k = 0; k < NU; ++k) u[k] = NAN;
    return GRADFLOW_STATUS_OK;
  }
  dithers(NO_PHASE, tau, run->eps, firsts, seconds);
  frozen_controls(&frozen, firsts, seconds, has_feedforward ? ff : NULL,
                               frozen.scale, u);
  work->arg[0] = y; work->arg[1] = &t; work->arg[2] = run->p; work->arg[3] = u;
  work->res[0] = ydot;
  if (GRADFLOW_MODEL(field_action)(work->arg, work->res, work->iw, work->w, 0))
    return GRADFLOW_STATUS_NONFINITE;
  return GRADFLOW_STATUS_OK;
}

/* The classical solution (and the gradient flow under limits) steps through each grid
 * interval h with Dormand-Prince 5(4) sub-steps under error control: sqrt|a| has a kink of
 * unbounded slope where a bracket coefficient changes sign, and a fixed RK4 step across it
 * loses its order (1e-5 instead of 1e-8 on the unicycle); the sub-steps shrink there. */
/* The tableau (constants.py). */
static const double DP_C[] = TABLE_DP_C;
/* Row i - 1 holds the i weights of stage i, packed: it starts at (i - 1) i / 2. */
static const double DP_A[] = TABLE_DP_A;
static const double DP_B[] = TABLE_DP_B;
static const double DP_E[] = TABLE_DP_E;
#define DP_STAGES ((int)(sizeof DP_E / sizeof DP_E[0]))  /* f evaluations per attempt, FSAL */

/* f(y, t) with the control and the stretch there: what one sub-step hands the next. */
typedef struct {
  double k[NX + 1];
  double u[NU + 1];
  double stretch;
} slope_t;

/* One Dormand-Prince attempt of dt from (y, t), k[0] = f(y, t) given: the fifth-order
 * result, f there (in *end, the last stage: first same as last) and the error relative to
 * the tolerances (> 1: reject). The sizes come from the tableau: DP_STAGES stages, of
 * which the last is f at the result (DP_B has DP_STAGES - 1 weights). */
static int dopri_attempt(const run_t* run, loop_work_t* work, const double* y, double t, double dt,
                         double k[DP_STAGES][NX + 1], double* next, slope_t* end, double* error) {
  double stage[NX + 1], unused[NU + 1], c;
  int i, j, q, status;
  for (i = 1; i < DP_STAGES - 1; ++i) {
    const double* weights = DP_A + (i - 1) * i / 2;
    for (q = 0; q <= NX; ++q) {
      double sum = 0.0;
      for (j = 0; j < i; ++j) sum += weights[j] * k[j][q];
      stage[q] = y[q] + dt * sum;
    }
    status = rhs(run, work, stage, t + DP_C[i] * dt, k[i], unused, &c);
    if (status) return status;
  }
  for (q = 0; q <= NX; ++q) {
    double sum = 0.0;
    for (j = 0; j < DP_STAGES - 1; ++j) sum += DP_B[j] * k[j][q];
    next[q] = y[q] + dt * sum;
  }
  status = rhs(run, work, next, t + dt, end->k, end->u, &end->stretch);
  if (status) return status;
  memcpy(k[DP_STAGES - 1], end->k, sizeof(double) * (NX + 1));
  *error = 0.0;
  for (q = 0; q <= NX; ++q) {
    double e = 0.0, scale = GRADFLOW_CLASSICAL_ATOL
        + GRADFLOW_CLASSICAL_RTOL * fmax(fabs(y[q]), fabs(next[q]));
    for (j = 0; j < DP_STAGES; ++j) e += DP_E[j] * k[j][q];
    e = fabs(dt * e) / scale;
    if (!(e <= *error)) *error = e;  /* NaN propagates */
  }
  return GRADFLOW_STATUS_OK;
}

/* From (y, t) to t + h; slope holds f(y, t) on entry and f(next, t + h) on return. */
static int continuous_step(const run_t* run, loop_work_t* work, const double* y, double t,
                           double* next, slope_t* slope) {
  double k[DP_STAGES][NX + 1], now[NX + 1], trial[NX + 1], error, done = 0.0, dt = run->h;
  slope_t end;
  int last = 0, status;
  memcpy(now, y, sizeof(double) * (NX + 1));
  memcpy(k[0], slope->k, sizeof(double) * (NX + 1));
  while (!last) {
    double factor;
    last = dt >= run->h - done;
    if (last) dt = run->h - done;
    status = dopri_attempt(run, work, now, t + done, dt, k, trial, &end, &error);
    if (status) return status;
    factor = error > 0.0 ? GRADFLOW_STEP_SAFETY * pow(error, -0.2) : GRADFLOW_STEP_GROWTH;
    if (!(factor >= GRADFLOW_STEP_SHRINK)) factor = GRADFLOW_STEP_SHRINK;  /* a NaN error too */
    if (factor > GRADFLOW_STEP_GROWTH) factor = GRADFLOW_STEP_GROWTH;
    if (error <= 1.0 || dt <= GRADFLOW_SMALLEST_SUBSTEP * run->h) {
      done += dt;
      memcpy(now, trial, sizeof(double) * (NX + 1));
      memcpy(k[0], end.k, sizeof(double) * (NX + 1));
      *slope = end;
    } else {
      last = 0;
    }
    dt *= factor;
  }
  memcpy(next, now, sizeof(double) * (NX + 1));
  return GRADFLOW_STATUS_OK;
}

/* One RK4 step of the unlimited gradient flow, as one straight-line CasADi function. */
static int gradient_step(const run_t* run, loop_work_t* work, const double* x, double t, double h,
                         double* next) {
  work->arg[0] = x; work->arg[1] = &t; work->arg[2] = &h; work->arg[3] = run->p;
  work->arg[4] = &run->gamma; work->res[0] = next;
  if (GRADFLOW_MODEL(step_gradient)(work->arg, work->res, work->iw, work->w, 0))
    return GRADFLOW_STATUS_NONFINITE;
  return GRADFLOW_STATUS_OK;
}

/* The classical solution and the gradient flow on the fixed grid t0 + i h (h = eps /
 * substeps), over y = (x, tau). */
static int integrate_continuous(const run_t* run, loop_work_t* work, const double* x0,
                                double* t_out, double* x_out, double* u_out, double* fault,
                                const schedule_t* out) {
  slope_t slope;
  double y[NX + 1], next[NX + 1];
  const double h = run->h;
  const double t_end = run->t0 + (double)run->intervals * run->eps;
  const int fused = run->mode == GRADFLOW_MODE_GRADIENT && !run->limited;
  long j, row = 0;
  int s, status;
  guard_t guard;
  memcpy(y, x0, sizeof(double) * NX);
  y[NX] = run->t0;
  memset(&guard, 0, sizeof guard);
  status = guard_step(run, work, &guard, y, run->t0, 1, fault);
  if (status) return failed(out, row, status, run->t0, y, fault);
  if (fused) {  /* no control system: u is NaN */
    for (s = 0; s < NU; ++s) slope.u[s] = NAN;
    slope.stretch = 1.0;
  } else {
    status = rhs(run, work, y, run->t0, slope.k, slope.u, &slope.stretch);
    if (status) return failed(out, row, status, run->t0, y, fault);
  }
  for (j = 0; j < run->intervals; ++j) {
    const double tj = run->t0 + (double)j * run->eps;
    for (s = 0; s < run->substeps; ++s) {
      const double t = tj + (double)s * h;
      if (s == 0 && out->t_samples) out->t_samples[j] = t;
      if (s == 0 && out->stretch) out->stretch[j] = slope.stretch;
      if (run->keep == GRADFLOW_KEEP_ALL || (run->keep == GRADFLOW_KEEP_SAMPLES && s == 0))
        record(row++, t, y, slope.u, t_out, x_out, u_out);
      account(out->effort, slope.u, h);
      status = fused ? gradient_step(run, work, y, t, h, next)
                     : continuous_step(run, work, y, t, next, &slope);
      if (status) return failed(out, row, status, t, y, fault);
      if (!finite_all(next, NX)) return failed(out, row, GRADFLOW_STATUS_NONFINITE, t + h, y, fault);
      status = guard_step(run, work, &guard, next, t + h, 0, fault);
      if (status) return failed(out, row, status, t + h, y, fault);
      if (fused) next[NX] = t + h;
      memcpy(y, next, sizeof(double) * (NX + 1));
    }
  }
  if (run->keep == GRADFLOW_KEEP_FINAL) row = 0;
  record(row, t_end, y, slope.u, t_out, x_out, u_out);
  if (out->t_samples) out->t_samples[run->intervals] = t_end;
  if (out->used) *out->used = run->intervals;
  return finished(out, row);
}


/* u^eps(a_k, t_k) of paper eqs. (4), (6) at `count` points (a: (count, n), u: (count, m),
 * row-major), each a frozen tau_k before t_k: the law the loops and the controller run,
 * for the Python API's control_law. With brackets of degree 2 only the dithers run on t,
 * with degree 3 or 4 on tau; the feedforward runs on t. */
int GRADFLOW_PUBLIC(control_law)(long count, const double* a, const double* t,
                                 const double* tau, const double* p, double eps, double* u) {
  double firsts[NB + 1], seconds[NB + 1], ff[NU + 1];
  work_t work;
  frozen_t frozen;
  long k;
  if (count < 0 || !double_finite(eps) || !(eps >= GRADFLOW_MIN_EPSILON))
    return GRADFLOW_STATUS_BADARG;
  for (k = 0; k < count; ++k) {
    const int has_feedforward = feedforward_at(&work, p, t[k], ff);
    freeze(a + k * NX, eps, &frozen);
    dithers(NO_PHASE, MAX_DEGREE > 2 ? tau[k] : t[k], eps, firsts, seconds);
    frozen_controls(&frozen, firsts, seconds, has_feedforward ? ff : NULL, 1.0, u + k * NU);
  }
  return GRADFLOW_STATUS_OK;
}
