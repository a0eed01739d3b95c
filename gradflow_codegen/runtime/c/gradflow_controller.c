/* ------------------------------------------------------------------------------------
 * gradflow-codegen: the sampled pi_eps controller, the same for every model. Compiled as
 * part of the package's <name>_controller.c (after <name>_model.h and CasADi's code of the
 * model's functions); its API is declared, with the model's sizes, in <name>_controller.h.
 * Every check of the settings is here: the simulation library and Python ask this code.
 * ---------------------------------------------------------------------------------- */
#include "gradflow_common.h"
#include "gradflow_law.c"
#include "gradflow_schedule.c"
#include "gradflow_adaptive.c"
#include "gradflow_safety.c"

/* A positive number or +INFINITY ("no bound") of at least GRADFLOW_MIN_LIMIT: not NaN,
 * zero, negative or so small that a stretch bound / limit overflows. */
static int bound_ok(real_t v) { return !real_nan(v) && v >= (real_t)GRADFLOW_MIN_LIMIT; }

void GRADFLOW_PUBLIC(options_default)(options_t* options) {
  static const real_t LIMITS[NR] = TABLE_DEFAULT_LIMITS;
  static const real_t RATE_LIMITS[NR] = TABLE_DEFAULT_RATE_LIMITS;
  memcpy(options->limits, LIMITS, sizeof LIMITS);
  memcpy(options->rate_limits, RATE_LIMITS, sizeof RATE_LIMITS);
  options->hold = (real_t)DEFAULT_HOLD;
  options->smooth = DEFAULT_SMOOTH;
  options->sampling = DEFAULT_SAMPLING;
  options->max_epsilon = DEFAULT_MAX_EPSILON;
}

/* The first bad setting as (field, index) in where (GRADFLOW_FIELD_*; the row or the
 * parameter's index, else 0): BADARG, or OK with where = (GRADFLOW_FIELD_NONE, 0). */
static int first_bad_option(const options_t* options, int* where) {
  int r;
  for (r = 0; r < NR; ++r) {
    if (!bound_ok(options->limits[r])) { where[0] = GRADFLOW_FIELD_LIMITS; where[1] = r; }
    else if (!bound_ok(options->rate_limits[r])) {
      where[0] = GRADFLOW_FIELD_RATE_LIMITS;
      where[1] = r;
    } else continue;
    return GRADFLOW_STATUS_BADARG;
  }
  if (!real_finite(options->hold) || options->hold < 0) where[0] = GRADFLOW_FIELD_HOLD;
  else if (options->smooth != 0 && options->smooth != 1 && options->smooth != GRADFLOW_SMOOTH_AUTO)
    where[0] = GRADFLOW_FIELD_SMOOTH;
  else if ((options->sampling != GRADFLOW_SAMPLING_FIXED
            && options->sampling != GRADFLOW_SAMPLING_ADAPTIVE)
           || !double_finite(options->max_epsilon) || options->max_epsilon < 0)
    where[0] = GRADFLOW_FIELD_SAMPLING;
  else return GRADFLOW_STATUS_OK;
  return GRADFLOW_STATUS_BADARG;
}

int GRADFLOW_PUBLIC(check_options)(const options_t* options, int* where) {
  int ignored[2];
  if (!where) where = ignored;
  where[0] = GRADFLOW_FIELD_NONE;
  where[1] = 0;
  return first_bad_option(options, where);
}

int GRADFLOW_PUBLIC(check_settings)(const real_t* p, real_t gamma, double eps, double t0,
                                    const options_t* options, int* where) {
  int i;
  options_t defaults;
  where[0] = GRADFLOW_FIELD_NONE;
  where[1] = 0;
  if (!double_finite(eps) || !(eps >= GRADFLOW_MIN_EPSILON)) where[0] = GRADFLOW_FIELD_EPSILON;
  else if (!real_finite(gamma) || !(gamma > 0)) where[0] = GRADFLOW_FIELD_GAMMA;
  else if (!double_finite(t0)) where[0] = GRADFLOW_FIELD_T0;
  if (where[0] != GRADFLOW_FIELD_NONE) return GRADFLOW_STATUS_BADARG;
  for (i = 0; i < NP; ++i)
    if (!real_finite(p[i])) {
      where[0] = GRADFLOW_FIELD_PARAMETERS;
      where[1] = i;
      return GRADFLOW_STATUS_BADARG;
    }
  if (!options) {
    GRADFLOW_PUBLIC(options_default)(&defaults);
    options = &defaults;
  }
  if (first_bad_option(options, where)) return GRADFLOW_STATUS_BADARG;
  if (options->sampling == GRADFLOW_SAMPLING_ADAPTIVE && options->max_epsilon > 0
      && options->max_epsilon < eps) {
    where[0] = GRADFLOW_FIELD_SAMPLING;  /* adaptive sampling never shortens an interval */
    return GRADFLOW_STATUS_BADARG;
  }
  return GRADFLOW_STATUS_OK;
}

int GRADFLOW_PUBLIC(controller_init)(controller_t* c, const real_t* p, real_t gamma,
                                     double eps, double t0, const options_t* options) {
  int where[2];
  if (GRADFLOW_PUBLIC(check_settings)(p, gamma, eps, t0, options, where))
    return GRADFLOW_STATUS_BADARG;
  memset(c, 0, sizeof *c);
  if (options) c->options = *options;
  else GRADFLOW_PUBLIC(options_default)(&c->options);
  if (NP > 0) memcpy(c->p, p, sizeof(real_t) * NP);
  actuator_matrix(&c->work, c->p, c->actuators);
  if (!finite_all(c->actuators, NACT * NU)) return GRADFLOW_STATUS_NONFINITE;
  c->gamma = gamma; c->eps = eps; c->t0 = t0;
  c->eps_r = (real_t)eps; c->t0_r = (real_t)t0;
  initial_phase(t0, eps, c->phase0);
  return GRADFLOW_STATUS_OK;
}

void GRADFLOW_PUBLIC(controller_reset)(controller_t* c) {
  c->started = 0;
  c->holding = 0;
  c->j = 0;
  c->elapsed = 0;
  c->count = 0;
  c->carry = 0;
  c->lag = 0;
}

int GRADFLOW_PUBLIC(coefficients_checked)(const real_t* x, real_t t, const real_t* p,
                                          real_t gamma, real_t* a) {
  work_t work;
  return solve_coefficients(&work, p, gamma, x, t, a);
}

/* Adaptive sampling's candidates: eps 2^k up to max_epsilon (0: 2^GRADFLOW_DEFAULT_DOUBLINGS
 * eps), at most GRADFLOW_MAX_DOUBLINGS doublings; 1 (eps itself) with fixed sampling. */
static int candidate_count(const options_t* options, real_t eps) {
  const real_t longest = options->max_epsilon > 0
      ? (real_t)options->max_epsilon : eps * (real_t)(1L << GRADFLOW_DEFAULT_DOUBLINGS);
  int count = 1;
  if (options->sampling != GRADFLOW_SAMPLING_ADAPTIVE) return 1;
  while (count <= GRADFLOW_MAX_DOUBLINGS
         && eps * (real_t)(1L << count) <= longest * (1 + 4 * (real_t)GRADFLOW_REAL_EPSILON))
    ++count;
  return count;
}

/* Candidate interval c at (x, t): a scaled for safe sampling at its length eps 2^c, the
 * law frozen, its feedforward's bounds over its schedule from theta, its stretch and warp. */
GRADFLOW_OUT_OF_LINE
static int candidate_at(work_t* work, const real_t* p, const options_t* options,
                        const real_t* actuators, const real_t* phase0, const real_t* a,
                        const real_t* x, real_t t, real_t theta, real_t eps, int c,
                        candidate_t* candidate) {
  const real_t length = eps * (real_t)(1L << c);
  int status;
  memcpy(candidate->a, a, sizeof(real_t) * NX);
  status = safe_sampling(work, p, x, t, length, candidate->a);
  if (status) return status;
  freeze(candidate->a, length, &candidate->frozen);
  candidate->frozen.units = 1L << c;
  feedforward_bounds(work, p, theta, length, candidate->ff_bound, candidate->ff_rate);
  schedule_candidate(candidate, options, actuators, phase0, 1, 1);
  return real_finite(candidate->frozen.stretch) ? GRADFLOW_STATUS_OK : GRADFLOW_STATUS_NONFINITE;
}

/* One sampling instant of the law: whether it holds, a(x, t) (zeros when it holds; scaled
 * down for safe sampling when the model has obstacles), and the interval to run: the frozen
 * law on its schedule (stretch, warp) on the model clock from theta; under adaptive
 * sampling the candidate among eps 2^k that the model predicts to decrease log P fastest per
 * second (eps itself when none decreases it; a longer candidate that fails is none). */
GRADFLOW_INTERNAL int sample_law(work_t* work, const real_t* p, real_t gamma,
                                 const options_t* options, const real_t* actuators,
                                 const real_t* phase0, const real_t* x, real_t t, real_t theta,
                                 real_t eps, int* holding, real_t* a, frozen_t* frozen) {
  candidate_t candidate;
  real_t coefficients[NX], start = 0, best = 0;
  int i, c, count, status;
  *holding = holds(work, p, options, x, t, *holding);
  if (*holding) {
    for (i = 0; i < NX; ++i) a[i] = 0;
    freeze(a, eps, frozen);
    frozen->held = 1;
    return GRADFLOW_STATUS_OK;
  }
  status = solve_coefficients(work, p, gamma, x, t, coefficients);
  if (status) return status;
  count = candidate_count(options, eps);
  if (count > 1 && (log_potential(work, p, x, t, &start) || !real_finite(start))) count = 1;
  for (c = 0; c < count; ++c) {
    real_t rate;
    status = candidate_at(work, p, options, actuators, phase0, coefficients, x, t, theta, eps,
                          c, &candidate);
    if (status && c == 0) return status;
    if (status) break;
    rate = count > 1
        ? descent_rate(work, p, phase0, &candidate.frozen, x, t, theta, start) : 0;
    if (c == 0 || rate > best) {  /* (rate is 0 where P would not decrease) */
      best = rate;
      memcpy(frozen, &candidate.frozen, sizeof *frozen);
      memcpy(a, candidate.a, sizeof coefficients);
    }
  }
  return GRADFLOW_STATUS_OK;
}

/* The measured state with its angles moved to the branch nearest the previous call's. */
static void unwrap(const controller_t* c, const real_t* measured, real_t* x) {
  static const int ANGLE[NA + 1] = TABLE_ANGLES;
  int i;
  memcpy(x, measured, sizeof(real_t) * NX);
  for (i = 0; c->started && i < NA; ++i) {
    const int k = ANGLE[i];
    x[k] += (real_t)TWO_PI * real_floor((c->last[k] - x[k]) / (real_t)TWO_PI + (real_t)0.5);
  }
}

/* The controls at nominal time tau into the interval, on its time law (rate), with the
 * feedforward at model time `model_time` (step() computes it on the double clock, tick()
 * in the real type). */
static void controls_at(controller_t* c, real_t tau, real_t model_time, real_t rate,
                        real_t* u) {
  real_t firsts[NB + 1], seconds[NB + 1], ff[NU + 1];
  int has_feedforward;
  dithers(c->phase0, tau, c->frozen.length, firsts, seconds);
  has_feedforward = feedforward_at(&c->work, c->p, model_time, ff);
  frozen_controls(&c->frozen, firsts, seconds, has_feedforward ? ff : NULL, rate, u);
}

int GRADFLOW_PUBLIC(controller_step)(controller_t* c, const real_t* measured, double t,
                                     real_t* u) {
  real_t x[NX], share, rate;
  const double eps = c->eps, tolerance = GRADFLOW_SAMPLE_TOLERANCE * c->eps;
  double tau, length;
  int status;
  if (!double_finite(t) || t < c->t0 - tolerance || (c->started && t < c->t_last))
    return GRADFLOW_STATUS_BADARG;
  if (!finite_all(measured, NX)) return GRADFLOW_STATUS_NONFINITE;
  unwrap(c, measured, x);
  if (!c->started || t >= c->t_next - tolerance) {
    /* The next sampling instant, or the first one at or before t on the grid of eps steps
     * from it when calls came too late for some. */
    double elapsed = c->started
        ? c->elapsed + (double)c->frozen.stretch * (double)c->frozen.units : 0.0;
    long j = c->started ? c->j + c->frozen.units : 0;
    const double start = c->t0 + elapsed * eps;
    const double skipped = floor((t - start + tolerance) / eps);  /* the double clock */
    if (skipped > 0) { elapsed += skipped; j += (long)skipped; }
    status = sample_law(&c->work, c->p, c->gamma, &c->options, c->actuators, c->phase0, x,
                        (real_t)t, (real_t)(c->t0 + (double)j * eps), (real_t)eps, &c->holding,
                        c->a, &c->frozen);
    if (status) return status;
    c->j = j;
    c->elapsed = elapsed;
    c->t_sample = c->t0 + elapsed * eps;
    c->t_next = c->t0 + (elapsed + (double)c->frozen.stretch * (double)c->frozen.units) * eps;
    c->started = 1;
  }
  c->t_last = t;
  memcpy(c->last, x, sizeof(real_t) * NX);
  length = eps * (double)c->frozen.units;  /* eps_j */
  time_law(&c->frozen, (real_t)((t - c->t_sample) / ((double)c->frozen.stretch * length)),
           &share, &rate);
  tau = length * (double)share;  /* the nominal time since t_j */
  controls_at(c, (real_t)tau, (real_t)(c->t0 + (double)c->j * eps + tau), rate, u);
  return GRADFLOW_STATUS_OK;
}

int GRADFLOW_PUBLIC(controller_set_tick)(controller_t* c, real_t tick_seconds) {
  if (!real_finite(tick_seconds) || !(tick_seconds > 0)) return GRADFLOW_STATUS_BADARG;
  c->tick = tick_seconds;
  c->ticking = 1;
  return GRADFLOW_STATUS_OK;
}

/* tick(): the interval count after `now`, and whether it samples (carry and lag kept). */
static int tick_clock(controller_t* c, uint32_t now, long* j) {
  real_t sigma, late, skipped;
  if (!c->started) {
    *j = 0;
    c->count = 0;
    c->carry = 0;
    c->lag = 0;
    return 1;
  }
  *j = c->j;
  c->count += (uint32_t)(now - c->last_tick);  /* unsigned: wraps of now cancel */
  sigma = (real_t)c->count * c->tick + c->carry;
  if (!(sigma >= c->span * (1 - 4 * (real_t)GRADFLOW_REAL_EPSILON))) return 0;
  /* the next sampling instant, or the first one on the grid of eps steps at or before now
   * when calls came too late for some */
  late = sigma - c->span;
  skipped = real_floor(late / c->eps_r + 4 * (real_t)GRADFLOW_REAL_EPSILON);
  if (late < 0) late = 0;
  if (skipped < 0) skipped = 0;
  c->lag += (c->frozen.stretch - 1) * (real_t)c->frozen.units;
  *j += c->frozen.units + (long)skipped;
  c->carry = late - skipped * c->eps_r;
  if (c->carry < 0) c->carry = 0;
  c->count = 0;
  return 1;
}

int GRADFLOW_PUBLIC(controller_tick)(controller_t* c, const real_t* measured, uint32_t now,
                                     real_t* u) {
  real_t x[NX], sigma, share, rate, tau;
  long j;
  if (!c->ticking) return GRADFLOW_STATUS_BADARG;
  if (!finite_all(measured, NX)) return GRADFLOW_STATUS_NONFINITE;
  unwrap(c, measured, x);
  if (tick_clock(c, now, &j)) {
    const real_t theta = c->t0_r + (real_t)j * c->eps_r;  /* the nominal instant t0 + j eps */
    const int status = sample_law(&c->work, c->p, c->gamma, &c->options, c->actuators,
                                  c->phase0, x, theta + c->lag * c->eps_r, theta, c->eps_r,
                                  &c->holding, c->a, &c->frozen);
    if (status) return status;
    c->j = j;
    c->span = c->frozen.stretch * c->frozen.length;
    c->started = 1;
  }
  c->last_tick = now;
  memcpy(c->last, x, sizeof(real_t) * NX);
  sigma = (real_t)c->count * c->tick + c->carry;
  time_law(&c->frozen, sigma / c->span, &share, &rate);
  tau = c->frozen.length * share;  /* the nominal time since t_j */
  controls_at(c, tau, c->t0_r + (real_t)c->j * c->eps_r + tau, rate, u);
  return GRADFLOW_STATUS_OK;
}

int GRADFLOW_PUBLIC(controller_interval)(const controller_t* c, double* out) {
  int i;
  if (!c->started) return 0;
  out[0] = c->t_sample;
  out[1] = c->t_next;
  out[2] = (double)c->frozen.stretch;
  out[3] = (double)c->frozen.ramp;
  out[4] = (double)c->frozen.held;
  for (i = 0; i < NX; ++i) out[5 + i] = (double)c->a[i];
  out[5 + NX] = (double)c->frozen.length;
  return 1;
}

size_t GRADFLOW_PUBLIC(controller_size)(void) { return sizeof(controller_t); }
