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
#include "gradflow_lanes.h"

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
#if HAS_LANES
  double lanes[LANES_SZ_W][GRADFLOW_LANES];  /* the lane kernel's work */
#endif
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

#include "gradflow_pi.c"
#include "gradflow_classical.c"

/* The runs of a group of members (count <= GRADFLOW_LANES; several only in pi_eps batches),
 * each member's status in its own; lanes: step pi_eps groups with the lane kernel. */
static void integrate(const run_t* run, member_t* group, int count, int lanes) {
  const size_t stages = (2 * (size_t)run->substeps + 1) * NU;
  loop_work_t work;
  double* feedforward = NULL;
  int i;
  if (run->mode != GRADFLOW_MODE_PI) {
    for (i = 0; i < count; ++i)
      group[i].status = integrate_continuous(run, &work, group[i].x0, group[i].t_out,
                                             group[i].x_out, group[i].u_out, group[i].fault,
                                             group[i].out);
    return;
  }
  if (HAS_FEEDFORWARD) {
    feedforward = (double*)malloc(sizeof(double) * stages * (size_t)count);
    for (i = 0; !feedforward && i < count; ++i)
      group[i].status = failed(group[i].out, 0, GRADFLOW_STATUS_NOMEM, run->t0, group[i].x0,
                               group[i].fault);
    if (!feedforward) return;
  }
  for (i = 0; i < count; ++i) group[i].feedforward = feedforward ? feedforward + stages * i : NULL;
  integrate_pi(run, &work, group, count, lanes);
  free(feedforward);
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
  member_t member;
  double* table = NULL;
  int status = setup(&run, t0, intervals, substeps, eps, gamma, p, options, mode, keep, &table);
  out.t_samples = t_samples; out.stretch = stretch; out.used = used; out.effort = NULL;
  out.rows = NULL; out.u_end = u_end;
  member.x0 = x0; member.noise = NULL; member.t_out = t_out; member.x_out = x_out;
  member.u_out = u_out; member.fault = fault; member.out = &out;
  if (status == GRADFLOW_STATUS_OK) {
    integrate(&run, &member, 1, 0);
    status = member.status;
  }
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
  int lanes;  /* pi_eps members step GRADFLOW_LANES at a time in the lane kernel */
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
  const int size = part->lanes ? GRADFLOW_LANES : 1;
  member_t group[GRADFLOW_LANES];
  schedule_t outs[GRADFLOW_LANES];
  long b, written[GRADFLOW_LANES];
  int i, count;
  for (b = part->first; b < part->last; b += count) {
    count = part->last - b < GRADFLOW_LANES ? (int)(part->last - b) : GRADFLOW_LANES;
    if (count > size) count = size;
    for (i = 0; i < count; ++i) {
      const long k = b + i;
      member_t* m = &group[i];
      schedule_t* out = &outs[i];
      out->t_samples = part->t_samples ? part->t_samples + k * (intervals + 1) : NULL;
      out->stretch = part->stretch ? part->stretch + k * (intervals + 1) : NULL;
      out->used = part->used ? part->used + k : NULL;
      out->effort = part->effort ? part->effort + k * (NU + 1) : NULL;
      out->rows = &written[i];
      out->u_end = NULL;
      written[i] = 0;
      m->x0 = part->X0 + k * NX;
      m->noise = part->noise ? part->noise + k * intervals * NX : NULL;
      m->t_out = part->t_per_member ? part->t_out + k * part->rows
                                    : (k == 0 ? part->t_out : NULL);
      m->x_out = part->x_out + k * part->rows * NX;
      m->u_out = part->u_out ? part->u_out + k * part->rows * NU : NULL;
      m->fault = part->fault + k * FAULT;
      m->out = out;
    }
    integrate(part->run, group, count, part->lanes);
    for (i = 0; i < count; ++i) {
      part->status[b + i] = group[i].status;
      pad(part, b + i, group[i].t_out, written[i]);
    }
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
  int k, lanes, code = threads < 1 || threads > GRADFLOW_MAX_THREADS ? GRADFLOW_STATUS_BADARG
      : setup(&run, t0, intervals, substeps, eps, gamma, p, options, mode, keep, &table);
  if (code != GRADFLOW_STATUS_OK) {
    for (b = 0; b < B; ++b) status[b] = code;
    free(table);
    return B;
  }
  if (plant_p) run.plant_p = plant_p;
  lanes = HAS_LANES && mode == GRADFLOW_MODE_PI
      && GRADFLOW_MODEL(lane_mode)(-1) != GRADFLOW_LANES_NONE;
  if (threads > B) threads = (int)(B > 0 ? B : 1);
  for (k = 0; k < threads; ++k) {
    parts[k].run = &run; parts[k].X0 = X0; parts[k].rows = rows; parts[k].noise = noise;
    parts[k].effort = effort;
    parts[k].first = B * k / threads; parts[k].last = B * (k + 1) / threads;
    parts[k].t_per_member = t_per_member;
    parts[k].lanes = lanes;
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

int GRADFLOW_PUBLIC(lanes)(int request) { return GRADFLOW_MODEL(lane_mode)(request); }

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
