/* ------------------------------------------------------------------------------------
 * gradflow-codegen: the closed loops on the grid of steps h = eps / substeps, the same for
 * every model: pi_eps-solutions and the unlimited gradient flow by fixed-step RK4,
 * classical solutions (and the gradient flow under limits) by error-controlled
 * Dormand-Prince 5(4) sub-steps within each grid step (gradflow_classical.c). Compiled as
 * part of the package's <name>.c, after its controller (the law's toolkit); the API is
 * declared in <name>.h. Arrays are row-major: x_out is (rows, n), u_out (rows, m); the
 * parameter vector p is in model order.
 * ---------------------------------------------------------------------------------- */
#include <stdlib.h>
#include <string.h>
#ifndef GRADFLOW_NO_THREADS
#include <pthread.h>
#endif

#include "gradflow_common.h"

/* The simulation library is double precision (the controller alone may be built in float). */
typedef char gradflow_simulation_needs_double[sizeof(real_t) == sizeof(double) ? 1 : -1];

#define FAULT (NX + 2)  /* a fault: its time, the last good state, the obstacle entered */

/* The simulation's CasADi functions, in the package's <name>_casadi.c (CasADi's own
 * integer type there: long long int). */
int GRADFLOW_MODEL(field_action)(const double** arg, double** res, long long int* iw, double* w,
                                 int mem);
int GRADFLOW_MODEL(step_pi)(const double** arg, double** res, long long int* iw, double* w,
                            int mem);
int GRADFLOW_MODEL(step_gradient)(const double** arg, double** res, long long int* iw, double* w,
                                  int mem);

typedef struct {
  const double* arg[SIMULATION_SZ_ARG];
  double* res[SIMULATION_SZ_RES];
  long long int iw[SIMULATION_SZ_IW];
  double w[SIMULATION_SZ_W];
  work_t controller;  /* for the controller's functions */
} loop_work_t;

static void dither_table(const double* phase0, double eps, int substeps, double* firsts,
                         double* seconds) {
  int i;
  for (i = 0; i <= 2 * substeps; ++i)
    dithers(phase0, 0.5 * eps / substeps * i, eps, firsts + i * NB, seconds + i * NB);
}

/* The classical solution's dithers run on absolute time (its tau is the clock itself). */
static const double NO_PHASE[NB + 1] = { 0 };

typedef struct {
  const double* p;
  const double* plant_p;  /* the plant's parameters in pi_eps runs (p unless a mismatch) */
  options_t options;      /* the bounds, the hold and the smoothing */
  double actuators[NACT * NU + 1];  /* M at p, row-major */
  double phase0[NB + 1];            /* the dithers' phase at t0, in turns */
  double t0, eps, gamma, h;
  long intervals;
  int substeps, mode, keep, limited;
  int own_clock;  /* pi_eps intervals that stretch or change length: each run's own clock */
  const double* firsts;  /* (2 substeps + 1) x NB */
  const double* seconds;
} run_t;

/* Where one trajectory's schedule goes: the sampling instants used (intervals + 1), each
 * interval's stretch c_j (intervals) and how many intervals ran; and its effort (NU + 1):
 * max |u_k| over the steps' starting controls and the integral of |u|^2 by the rectangle
 * rule on the RK4 grid (what a study needs without keeping the controls); any may be NULL. */
typedef struct {
  double* t_samples;
  double* stretch;
  long* used;
  double* effort;
  long* rows;  /* how many rows of output the run wrote (up to a failure, if it failed) */
  double* u_end;  /* (intervals x NU): the control at the end of each interval (u(t_j+1 -)) */
} schedule_t;

static void account(double* effort, const double* u, double h) {
  double squared = 0.0;
  int k;
  if (!effort) return;
  for (k = 0; k < NU; ++k) {
    if (fabs(u[k]) > effort[k]) effort[k] = fabs(u[k]);
    squared += u[k] * u[k];
  }
  effort[NU] += squared * h;
}

/* The pi_eps controls at stage i of an interval (the dither table's row i unless the
 * interval is warped; feedforward row i). */
static void stage_controls(const run_t* run, const frozen_t* frozen, const double* feedforward,
                           int i, double* u) {
  double firsts[NB + 1], seconds[NB + 1], share, rate;
  const double* ff = feedforward ? feedforward + i * NU : NULL;
  time_law(frozen, 0.5 * i / run->substeps, &share, &rate);
#ifndef GRADFLOW_DIRECT_DITHERS
  if (!(frozen->ramp > 0)) {
    frozen_controls(frozen, run->firsts + i * NB, run->seconds + i * NB, ff, rate, u);
    return;
  }
#endif
  dithers(run->phase0, frozen->length * share, frozen->length, firsts, seconds);
  frozen_controls(frozen, firsts, seconds, ff, rate, u);
}

static void record(long row, double t, const double* x, const double* u, double* t_out,
                   double* x_out, double* u_out) {
  if (t_out) t_out[row] = t;
  memcpy(x_out + row * NX, x, sizeof(double) * NX);
  if (u_out) memcpy(u_out + row * NU, u, sizeof(double) * NU);
}

/* Report a fault after `row` rows of output: fault (FAULT) gets the time, the last good
 * state and (collisions) the obstacle entered, else -1. */
static int failed(const schedule_t* out, long row, int status, double t, const double* x,
                  double* fault) {
  fault[0] = t;
  memcpy(fault + 1, x, sizeof(double) * NX);
  if (status != GRADFLOW_STATUS_COLLISION) fault[NX + 1] = -1;
  if (out->rows) *out->rows = row;
  return status;
}

/* The run wrote its last row at index `row`. */
static int finished(const schedule_t* out, long row) {
  if (out->rows) *out->rows = row + 1;
  return GRADFLOW_STATUS_OK;
}

/* The collision check of a run. A fixed obstacle cannot be reached before the position has
 * moved as far as the clearance last measured, so the signed distances are evaluated only
 * then; moving obstacles are checked at every step. */
typedef struct {
  double margin, travelled, last[NPOS + 1];
} guard_t;

#if NOBS > 0
static const int POS[NPOS + 1] = TABLE_POSITIONS;
#endif

static int guard_step(const run_t* run, loop_work_t* work, guard_t* guard, const double* x, double t,
                      int first, double* fault) {
#if NOBS > 0
  double moved = 0.0, nearest_distance;
  int i, nearest, status;
  for (i = 0; i < NPOS; ++i) {
    moved += (x[POS[i]] - guard->last[i]) * (x[POS[i]] - guard->last[i]);
    guard->last[i] = x[POS[i]];
  }
  guard->travelled += sqrt(moved);
  if (!first && !MOVING_OBSTACLES && guard->travelled < guard->margin) return GRADFLOW_STATUS_OK;
  status = clearance(&work->controller, run->p, x, t, &nearest_distance, &nearest);
  if (status) return status;
  if (nearest_distance < 0) {
    fault[NX + 1] = nearest;
    return GRADFLOW_STATUS_COLLISION;
  }
  guard->margin = nearest_distance;
  guard->travelled = 0.0;
#else
  (void)run; (void)work; (void)guard; (void)x; (void)t; (void)first; (void)fault;
#endif
  return GRADFLOW_STATUS_OK;
}

/* The law sampled at (x, t) (the shared controller code: hold, a, the interval and its
 * schedule on the model clock from theta) and the feedforward at the interval's 2 substeps +
 * 1 stage times. */
static int sample(const run_t* run, loop_work_t* work, const double* x, double t, double theta,
                  int* holding, frozen_t* frozen, double* feedforward) {
  double a[NX], share, rate;
  int i, status = sample_law(&work->controller, run->p, run->gamma, &run->options,
                             run->actuators, run->phase0, x, t, theta, run->eps, holding, a,
                             frozen);
  if (status) return status;
  for (i = 0; feedforward && i <= 2 * run->substeps; ++i) {
    time_law(frozen, 0.5 * i / run->substeps, &share, &rate);
    feedforward_at(&work->controller, run->p, theta + frozen->length * share,
                   feedforward + i * NU);
  }
  return GRADFLOW_STATUS_OK;
}

/* One RK4 step of the pi_eps-solution (a frozen: the controls at t, t + h/2, t + h are
 * known in advance) as one straight-line CasADi function: u holds the control at stage i on
 * entry (the previous step's last) and at stage i + 2 on return. */
static int pi_step(const run_t* run, loop_work_t* work, const frozen_t* frozen,
                   const double* feedforward, const double* x, double t, double h, int i,
                   double* next, double* u) {
  double u2[NU + 1], u4[NU + 1];
  stage_controls(run, frozen, feedforward, i + 1, u2);
  stage_controls(run, frozen, feedforward, i + 2, u4);
  work->arg[0] = x; work->arg[1] = &t; work->arg[2] = &h; work->arg[3] = run->plant_p;
  work->arg[4] = u; work->arg[5] = u2; work->arg[6] = u4; work->res[0] = next;
  if (GRADFLOW_MODEL(step_pi)(work->arg, work->res, work->iw, work->w, 0))
    return GRADFLOW_STATUS_NONFINITE;
  memcpy(u, u4, sizeof(double) * NU);
  return GRADFLOW_STATUS_OK;
}

/* The pi_eps-solution: interval j starts at t_j = t0 + eps (c_0 n_0 + ... + c_{j-1}
 * n_{j-1}) and runs substeps RK4 steps of c_j n_j h with the law frozen at t_j, stretched c_j
 * times (c_j = 1 without limits) over n_j nominal eps (n_j = 1 unless adaptive sampling chose
 * a longer interval). Under limits or adaptive sampling the run ends at the first t_j at or
 * after the unlimited run's end, so it has at most `intervals` intervals. */
/* noise: NULL, or (intervals x NX) measurement errors added to the state the controller
 * samples at each sampling instant (the plant integrates the true state). */
static int integrate_pi(const run_t* run, loop_work_t* work, const double* x0, double* t_out,
                        double* x_out, double* u_out, double* fault, const schedule_t* out,
                        double* feedforward, const double* noise) {
  frozen_t frozen;
  double x[NX], next[NX], u[NU + 1], u_next[NU + 1], measured[NX];
  const double t_end = run->t0 + (double)run->intervals * run->eps;
  double elapsed = 0.0, tj = run->t0;
  long j, row = 0, nominal = 0;  /* nominal: the schedule's eps since t0 */
  int s, status, holding = 0;
  guard_t guard;
  memcpy(x, x0, sizeof(double) * NX);
  memset(&frozen, 0, sizeof frozen);
  memset(&guard, 0, sizeof guard);
  status = guard_step(run, work, &guard, x, run->t0, 1, fault);
  if (status) return failed(out, row, status, run->t0, x, fault);
  for (j = 0; j < run->intervals; ++j) {
    double h;
    tj = run->t0 + elapsed * run->eps;
    if (run->own_clock && tj >= t_end - GRADFLOW_SAMPLE_TOLERANCE * run->eps) break;
    memcpy(measured, x, sizeof(double) * NX);
    for (s = 0; noise && s < NX; ++s) measured[s] += noise[j * NX + s];
    status = sample(run, work, measured, tj, run->t0 + (double)nominal * run->eps, &holding,
                    &frozen, feedforward);
    if (status) return failed(out, row, status, tj, x, fault);
    h = frozen.stretch * (run->h * (double)frozen.units);
    if (out->t_samples) out->t_samples[j] = tj;
    if (out->stretch) out->stretch[j] = frozen.stretch;
    stage_controls(run, &frozen, feedforward, 0, u_next);
    for (s = 0; s < run->substeps; ++s) {
      const double t = tj + (double)s * h;
      memcpy(u, u_next, sizeof(double) * NU);  /* u_next becomes the control at the step's end */
      status = pi_step(run, work, &frozen, feedforward, x, t, h, 2 * s, next, u_next);
      if (status) return failed(out, row, status, t, x, fault);
      account(out->effort, u, h);
      if (run->keep == GRADFLOW_KEEP_ALL || (run->keep == GRADFLOW_KEEP_SAMPLES && s == 0))
        record(row++, t, x, u, t_out, x_out, u_out);
      if (!finite_all(next, NX)) return failed(out, row, GRADFLOW_STATUS_NONFINITE, t + h, x, fault);
      status = guard_step(run, work, &guard, next, t + h, 0, fault);
      if (status) return failed(out, row, status, t + h, x, fault);
      memcpy(x, next, sizeof(double) * NX);
    }
    if (out->u_end) memcpy(out->u_end + j * NU, u_next, sizeof(double) * NU);
    elapsed += frozen.stretch * (double)frozen.units;
    nominal += frozen.units;
  }
  tj = run->t0 + elapsed * run->eps;
  /* The last row: the state at the end and the control that continues the last interval
   * (or, with no interval, the law sampled there). */
  if (j == 0) {
    status = sample(run, work, x, tj, run->t0, &holding, &frozen, feedforward);
    if (status) return failed(out, row, status, tj, x, fault);
  }
  stage_controls(run, &frozen, feedforward, j ? 2 * run->substeps : 0, u);
  if (run->keep == GRADFLOW_KEEP_FINAL) row = 0;
  record(row, tj, x, u, t_out, x_out, u_out);
  if (out->t_samples) out->t_samples[j] = tj;
  if (out->used) *out->used = j;
  return finished(out, row);
}

#include "gradflow_classical.c"

static int integrate(const run_t* run, const double* x0, double* t_out, double* x_out,
                     double* u_out, double* fault, const schedule_t* out,
                     const double* noise) {
  loop_work_t work;
  double* feedforward = NULL;
  int status;
  if (run->mode != GRADFLOW_MODE_PI)
    return integrate_continuous(run, &work, x0, t_out, x_out, u_out, fault, out);
  if (HAS_FEEDFORWARD) {
    feedforward = (double*)malloc(sizeof(double) * (2 * (size_t)run->substeps + 1) * NU);
    if (!feedforward) return failed(out, 0, GRADFLOW_STATUS_NOMEM, run->t0, x0, fault);
  }
  status = integrate_pi(run, &work, x0, t_out, x_out, u_out, fault, out, feedforward, noise);
  free(feedforward);
  return status;
}

/* The run's settings, checked (the controller's check_settings, then the loop's own: the
 * interval count, the substeps, the mode and what to keep); options NULL: the model's
 * defaults. */
static int setup(run_t* run, double t0, long intervals, int substeps, double eps, double gamma,
                 const double* p, const options_t* options, int mode, int keep, double** table) {
  int r, where[2];
  loop_work_t work;
  if (GRADFLOW_PUBLIC(check_settings)(p, gamma, eps, t0, options, where)
      || intervals < 0 || substeps < 1 || substeps > GRADFLOW_MAX_SUBSTEPS || mode < 0
      || mode > GRADFLOW_MODE_GRADIENT || keep < 0 || keep > GRADFLOW_KEEP_FINAL)
    return GRADFLOW_STATUS_BADARG;
  if (options) run->options = *options;
  else GRADFLOW_PUBLIC(options_default)(&run->options);
  run->limited = 0;
  for (r = 0; r < NU + NACT; ++r)
    run->limited |= real_finite(run->options.limits[r]) || real_finite(run->options.rate_limits[r]);
  run->own_clock = run->limited || run->options.sampling == GRADFLOW_SAMPLING_ADAPTIVE;
  actuator_matrix(&work.controller, p, run->actuators);
  if (!finite_all(run->actuators, NACT * NU)) return GRADFLOW_STATUS_NONFINITE;
  run->p = p; run->plant_p = p; run->t0 = t0; run->eps = eps; run->gamma = gamma;
  run->h = eps / substeps; run->intervals = intervals; run->substeps = substeps;
  run->mode = mode; run->keep = keep;
  *table = (double*)malloc(sizeof(double) * (2 * (size_t)(2 * substeps + 1) * NB + 1));
  if (!*table) return GRADFLOW_STATUS_NOMEM;
  initial_phase(t0, eps, run->phase0);
  dither_table(run->phase0, eps, substeps, *table, *table + (2 * substeps + 1) * NB);
  run->firsts = *table;
  run->seconds = *table + (2 * substeps + 1) * NB;
  return GRADFLOW_STATUS_OK;
}

long GRADFLOW_PUBLIC(rows)(long intervals, int substeps, int keep) {
  if (keep == GRADFLOW_KEEP_FINAL) return 1;
  if (keep == GRADFLOW_KEEP_SAMPLES) return intervals + 1;
  return intervals * (long)substeps + 1;
}

int GRADFLOW_PUBLIC(simulate)(const double* x0, double t0, long intervals, int substeps, double eps,
                          double gamma, const double* p, const options_t* options, int mode,
                          int keep, double* t_out, double* x_out, double* u_out,
                          double* t_samples, double* stretch, double* u_end, long* used,
                          double* fault) {
  run_t run;
  schedule_t out;
  double* table = NULL;
  int status = setup(&run, t0, intervals, substeps, eps, gamma, p, options, mode, keep, &table);
  out.t_samples = t_samples; out.stretch = stretch; out.used = used; out.effort = NULL;
  out.rows = NULL; out.u_end = u_end;
  if (status == GRADFLOW_STATUS_OK)
    status = integrate(&run, x0, t_out, x_out, u_out, fault, &out, NULL);
  free(table);
  return status;
}

typedef struct {
  const run_t* run;
  const double* X0;
  const double* noise;  /* (B, intervals, NX) or NULL */
  double* effort;       /* (B, NU + 1) or NULL */
  long first, last, rows;
  int t_per_member;
  double *t_out, *x_out, *u_out, *t_samples, *stretch, *fault;
  long* used;
  int* status;
} batch_part_t;

/* NaN in the rows of member b after the `written` ones (a failure, or fewer intervals on
 * the member's own clock): the caller's arrays are not initialized. */
static void pad(const batch_part_t* part, long b, double* t_out, long written) {
  long row;
  int k;
  for (row = written; row < part->rows; ++row) {
    if (t_out) t_out[row] = NAN;
    for (k = 0; k < NX; ++k) part->x_out[(b * part->rows + row) * NX + k] = NAN;
    for (k = 0; part->u_out && k < NU; ++k) part->u_out[(b * part->rows + row) * NU + k] = NAN;
  }
}

static void* batch_worker(void* argument) {
  batch_part_t* part = (batch_part_t*)argument;
  const long intervals = part->run->intervals;
  long b, written;
  for (b = part->first; b < part->last; ++b) {
    schedule_t out;
    double* t_out = part->t_per_member ? part->t_out + b * part->rows
                                       : (b == 0 ? part->t_out : NULL);
    out.t_samples = part->t_samples ? part->t_samples + b * (intervals + 1) : NULL;
    out.stretch = part->stretch ? part->stretch + b * (intervals + 1) : NULL;
    out.used = part->used ? part->used + b : NULL;
    out.effort = part->effort ? part->effort + b * (NU + 1) : NULL;
    out.rows = &written;
    out.u_end = NULL;
    written = 0;
    part->status[b] = integrate(part->run, part->X0 + b * NX, t_out,
                                part->x_out + b * part->rows * NX,
                                part->u_out ? part->u_out + b * part->rows * NU : NULL,
                                part->fault + b * FAULT, &out,
                                part->noise ? part->noise + b * intervals * NX : NULL);
    pad(part, b, t_out, written);
  }
  return NULL;
}

/* B trajectories on up to `threads` threads; status[b] per member, fault (B, n + 2);
 * returns how many failed.
 * t_out is (B, rows) when t_per_member (limits make every member's clock its own), else
 * (rows); t_samples and stretch are (B, intervals + 1) and used (B), any may be NULL.
 * pi_eps runs only: plant_p (NULL: p) are the plant's parameters where the controller uses p
 * (model mismatch), noise (NULL, or (B, intervals, NX)) is added to the sampled states.
 * effort (NULL, or (B, NU + 1) zeros) receives each member's effort (see schedule_t). */
long GRADFLOW_PUBLIC(simulate_batch)(long B, const double* X0, double t0, long intervals, int substeps,
                                 double eps, double gamma, const double* p,
                                 const options_t* options, const double* plant_p,
                                 const double* noise, double* effort, int mode, int keep,
                                 int threads, int t_per_member, double* t_out, double* x_out,
                                 double* u_out, double* t_samples, double* stretch, long* used,
                                 int* status, double* fault) {
  run_t run;
  double* table = NULL;
  batch_part_t parts[GRADFLOW_MAX_THREADS];
  long b, failed = 0, rows = GRADFLOW_PUBLIC(rows)(intervals, substeps, keep);
  int k, code = threads < 1 || threads > GRADFLOW_MAX_THREADS ? GRADFLOW_STATUS_BADARG
      : setup(&run, t0, intervals, substeps, eps, gamma, p, options, mode, keep, &table);
  if (code != GRADFLOW_STATUS_OK) {
    for (b = 0; b < B; ++b) status[b] = code;
    free(table);
    return B;
  }
  if (plant_p) run.plant_p = plant_p;
  if (threads > B) threads = (int)(B > 0 ? B : 1);
  for (k = 0; k < threads; ++k) {
    parts[k].run = &run; parts[k].X0 = X0; parts[k].rows = rows; parts[k].noise = noise;
    parts[k].effort = effort;
    parts[k].first = B * k / threads; parts[k].last = B * (k + 1) / threads;
    parts[k].t_per_member = t_per_member;
    parts[k].t_out = t_out; parts[k].x_out = x_out; parts[k].u_out = u_out;
    parts[k].t_samples = t_samples; parts[k].stretch = stretch; parts[k].used = used;
    parts[k].fault = fault; parts[k].status = status;
  }
#ifndef GRADFLOW_NO_THREADS
  {
    pthread_t handles[GRADFLOW_MAX_THREADS];
    int started[GRADFLOW_MAX_THREADS];
    for (k = 1; k < threads; ++k)
      started[k] = pthread_create(&handles[k], NULL, batch_worker, &parts[k]) == 0;
    batch_worker(&parts[0]);
    for (k = 1; k < threads; ++k) {
      if (started[k]) pthread_join(handles[k], NULL);
      else batch_worker(&parts[k]);  /* no thread to be had: do its share here */
    }
  }
#else
  for (k = 0; k < threads; ++k) batch_worker(&parts[k]);
#endif
  for (b = 0; b < B; ++b) failed += status[b] != GRADFLOW_STATUS_OK;
  free(table);
  return failed;
}

void GRADFLOW_PUBLIC(dimensions)(int* dims) {
  dims[0] = NX; dims[1] = NU; dims[2] = NB; dims[3] = NP;
}

/* The shared numbers, then the Dormand-Prince tableau (DP_C, DP_A by rows, DP_B, DP_E),
 * then the ramps: the order of constants.c_table(). */
int GRADFLOW_PUBLIC(constants)(double* out, int capacity) {
  static const double SCALARS[] = TABLE_CONSTANTS;
  static const double RAMP_SHARES[] = TABLE_RAMPS;
  const double* parts[5];
  int sizes[5], i, k, count = 0;
  parts[0] = SCALARS; sizes[0] = (int)(sizeof SCALARS / sizeof SCALARS[0]);
  parts[1] = DP_C; sizes[1] = (int)(sizeof DP_C / sizeof DP_C[0]);
  parts[2] = DP_A; sizes[2] = (int)(sizeof DP_A / sizeof DP_A[0]);
  parts[3] = DP_B; sizes[3] = (int)(sizeof DP_B / sizeof DP_B[0]);
  parts[4] = DP_E; sizes[4] = (int)(sizeof DP_E / sizeof DP_E[0]);
  for (k = 0; k < 5; ++k)
    for (i = 0; i < sizes[k]; ++i, ++count)
      if (count < capacity) out[count] = parts[k][i];
  for (i = 0; i < (int)(sizeof RAMP_SHARES / sizeof RAMP_SHARES[0]); ++i, ++count)
    if (count < capacity) out[count] = RAMP_SHARES[i];
  return count;
}
