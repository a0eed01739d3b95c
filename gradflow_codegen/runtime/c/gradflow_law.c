/* ------------------------------------------------------------------------------------
 * gradflow-codegen: the sampled law of one interval, the same for every model (compiled
 * against the package's <name>_model.h; included by gradflow_controller.c).
 *
 * At a sampling instant t_j the law solves a = -gamma F(x, t)^-1 g (g = grad P, or the
 * normalized flow's direction) and freezes it (freeze): the slow part drives the fields of
 * S1, each bracket entry b drives FIRST[b] with amp_first cos(W tau) and SECOND[b] with
 * amp_second times its degree's second waveform (W = 2 pi kappa_b / eps; docs/method.md).
 * frozen_controls() sums the parts; holds() decides the hold at the target. The interval's
 * schedule (stretch, warp) is gradflow_schedule.c's, its length under adaptive sampling
 * gradflow_adaptive.c's.
 * ---------------------------------------------------------------------------------- */
#include "gradflow_common.h"

static const int S1[NS1 + 1] = TABLE_S1;
static const int FIRST[NB + 1] = TABLE_FIRST;
static const int SECOND[NB + 1] = TABLE_SECOND;
static const int DEGREE[NB + 1] = TABLE_DEGREE;
static const int SIGN[NB + 1] = TABLE_SIGN;
static const real_t KAPPA[NB + 1] = TABLE_KAPPA;
/* Per bracket entry, bounds of its second waveform: its peak, its rate (in units of W) and
 * its integral's swing (in units of 1 / W). */
static const real_t SECOND_PEAK[NB + 1] = TABLE_SECOND_PEAK;
static const real_t SECOND_RATE[NB + 1] = TABLE_SECOND_RATE;
static const int ANGLES[NA + 1] = TABLE_ANGLES;
/* The second waveform of each degree (index: the degree): a sum of sines (KIND 1) or
 * cosines (KIND 0) of HARMONIC W tau with integer COEFFICIENTs (0: no term). */
static const int WAVE_KIND[NB + 1] = TABLE_WAVE_KIND;
static const int WAVE_COUNT[NB + 1] = TABLE_WAVE_COUNT;  /* terms of each entry's waveform */
static const real_t WAVE_ANGLE[NB + 1][WAVE_TERMS + 1] = TABLE_WAVE_ANGLE;
static const real_t WAVE_WEIGHT[NB + 1][WAVE_TERMS + 1] = TABLE_WAVE_WEIGHT;

/* a = -gamma F(x, t)^-1 g from F and g (F column-major, as CasADi stores it): Gaussian
 * elimination with partial pivoting; F is singular when a pivot is at most
 * GRADFLOW_SINGULAR_TOL times its largest entry. */
static int eliminate(const real_t* F, const real_t* g, real_t gamma, real_t* a) {
  real_t A[NX][NX], scale = 0;
  int i, j, k;
  for (i = 0; i < NX; ++i) {
    for (j = 0; j < NX; ++j) {
      A[i][j] = F[j * NX + i];
      if (real_fabs(A[i][j]) > scale) scale = real_fabs(A[i][j]);
    }
    a[i] = -gamma * g[i];
  }
  for (k = 0; k < NX; ++k) {
    int pivot = k;
    for (i = k + 1; i < NX; ++i)
      if (real_fabs(A[i][k]) > real_fabs(A[pivot][k])) pivot = i;
    if (!(real_fabs(A[pivot][k]) > (real_t)GRADFLOW_SINGULAR_TOL * scale))
      return GRADFLOW_STATUS_SINGULAR;
    if (pivot != k) {
      real_t swap;
      for (j = 0; j < NX; ++j) { swap = A[k][j]; A[k][j] = A[pivot][j]; A[pivot][j] = swap; }
      swap = a[k]; a[k] = a[pivot]; a[pivot] = swap;
    }
    for (i = k + 1; i < NX; ++i) {
      const real_t factor = A[i][k] / A[k][k];
      for (j = k; j < NX; ++j) A[i][j] -= factor * A[k][j];
      a[i] -= factor * a[k];
    }
  }
  for (k = NX - 1; k >= 0; --k) {
    for (j = k + 1; j < NX; ++j) a[k] -= A[k][j] * a[j];
    a[k] /= A[k][k];
  }
  /* F passed the pivot test: a coefficient that is not finite is an overflow (a huge gamma
   * or gradient), not a singular F */
  return finite_all(a, NX) ? GRADFLOW_STATUS_OK : GRADFLOW_STATUS_NONFINITE;
}

/* F and g at (x, t) from the model's sampling function. */
static int sampling(work_t* work, const real_t* p, const real_t* x, real_t t, real_t* F,
                    real_t* g) {
  work->arg[0] = x; work->arg[1] = &t; work->arg[2] = p;
  work->res[0] = F; work->res[1] = g;
  if (GRADFLOW_MODEL(sampling)(work->arg, work->res, work->iw, work->w, 0))
    return GRADFLOW_STATUS_NONFINITE;
  return GRADFLOW_STATUS_OK;
}

GRADFLOW_INTERNAL int solve_coefficients(work_t* work, const real_t* p, real_t gamma,
                                         const real_t* x, real_t t, real_t* a) {
  real_t F[NX * NX], g[NX];
  const int status = sampling(work, p, x, t, F, g);
  if (status) return status;
  if (!finite_all(F, NX * NX) || !finite_all(g, NX)) return GRADFLOW_STATUS_NONFINITE;
  return eliminate(F, g, gamma, a);
}

/* g of the reference flow xdot = -gamma g at (x, t): grad P, or the normalized flow's
 * direction (controller.flow: normalized). */
GRADFLOW_INTERNAL int reference_flow(work_t* work, const real_t* p, const real_t* x, real_t t,
                                     real_t* g) {
  real_t F[NX * NX];
  const int status = sampling(work, p, x, t, F, g);
  if (status) return status;
  return finite_all(g, NX) ? GRADFLOW_STATUS_OK : GRADFLOW_STATUS_NONFINITE;
}

/* The sign of v as a real: -1, 0 or 1 ((v > 0) - (v < 0), as SymPy's C printer prints it). */
static real_t sign_of(real_t v) { return (real_t)((v > 0) - (v < 0)); }

/* Split u^eps(a, t) (paper eqs. (4), (6)) into its parts that do not change while a is
 * frozen; the amplitudes are (4 pi kappa |c| / eps)^(1/2), (32 pi^2 k^2 |c|)^(1/3) eps^(-2/3)
 * and (384 pi^3 k^3 |c|)^(1/4) eps^(-3/4) at degrees 2, 3 and 4. */
GRADFLOW_INTERNAL void freeze(const real_t* a, real_t eps, frozen_t* frozen) {
  int i, b;
  memset(frozen, 0, sizeof *frozen);
  for (i = 0; i < NS1; ++i) frozen->slow[S1[i]] += a[i];
  for (b = 0; b < NB; ++b) {
    const real_t c = a[NS1 + b], k = KAPPA[b];
    if (DEGREE[b] == 2) {
      const real_t amplitude = 2 * real_sqrt(real_fabs(c) * (real_t)GRADFLOW_PI * k / eps);
      frozen->amp_first[b] = amplitude * sign_of(c);
      frozen->amp_second[b] = amplitude;
    } else {
      const real_t amplitude = DEGREE[b] == 3
          ? real_cbrt(32 * (real_t)(GRADFLOW_PI * GRADFLOW_PI) * k * k * real_fabs(c)
                      / (eps * eps))
          : real_sqrt(real_sqrt(384 * (real_t)(GRADFLOW_PI * GRADFLOW_PI * GRADFLOW_PI)
                                * k * k * k * real_fabs(c) / (eps * eps * eps)));
      frozen->amp_first[b] = amplitude;
      frozen->amp_second[b] = -amplitude * sign_of((real_t)SIGN[b] * c);
    }
  }
  frozen->stretch = 1;
  frozen->scale = 1;
  frozen->plateau = 1;
  frozen->length = eps;
  frozen->units = 1;
}

/* u from the frozen law, the dithers' first and second components (one per bracket entry),
 * the feedforward (NULL: none) and the time law's rate; zeros while the interval holds. */
GRADFLOW_INTERNAL void frozen_controls(const frozen_t* frozen, const real_t* firsts,
                                       const real_t* seconds, const real_t* feedforward,
                                       real_t rate, real_t* u) {
  int i, b;
  if (frozen->held) {
    for (i = 0; i < NU; ++i) u[i] = 0;
    return;
  }
  for (i = 0; i < NU; ++i) u[i] = frozen->slow[i] + (feedforward ? feedforward[i] : 0);
  for (b = 0; b < NB; ++b) {
    u[FIRST[b]] += frozen->amp_first[b] * firsts[b];
    u[SECOND[b]] += frozen->amp_second[b] * seconds[b];
  }
  for (i = 0; i < NU; ++i) u[i] *= rate;
}

/* The hold at a sampling instant at (x, t), from the previous one's: 0 (not holding), or 1
 * + the consecutive sampling instants beyond the release distance. It starts within
 * options->hold of the target (angles wrapped) and releases only after
 * GRADFLOW_HOLD_RELEASE_SAMPLES consecutive sampling instants beyond 2 hold (hysteresis and
 * persistence: measurement noise does not restart a manoeuvre). */
GRADFLOW_INTERNAL int holds(work_t* work, const real_t* p, const options_t* options,
                            const real_t* x, real_t t, int holding) {
  real_t target[NX], squared = 0, distance;
  int i, k;
  if (!(options->hold > 0)) return 0;
  work->arg[0] = &t; work->arg[1] = p; work->res[0] = target;
  if (GRADFLOW_MODEL(target)(work->arg, work->res, work->iw, work->w, 0)) return 0;
  for (k = 0; k < NX; ++k) {
    real_t difference = x[k] - target[k];
    for (i = 0; i < NA; ++i)
      if (ANGLES[i] == k)
        difference -= (real_t)TWO_PI * real_floor(difference / (real_t)TWO_PI + (real_t)0.5);
    squared += difference * difference;
  }
  distance = real_sqrt(squared);
  /* NaN (no target declared) never holds */
  if (!holding) return distance <= options->hold ? 1 : 0;
  if (distance <= 2 * options->hold) return 1;
  return holding >= GRADFLOW_HOLD_RELEASE_SAMPLES ? 0 : holding + 1;
}

/* The actuator matrix M (NACT x NU, row-major) at parameters p (NaN where CasADi fails). */
GRADFLOW_INTERNAL void actuator_matrix(work_t* work, const real_t* p, real_t* actuators) {
#if NACT > 0
  real_t matrix[NACT * NU];
  int r, k;
  work->arg[0] = p; work->res[0] = matrix;
  if (GRADFLOW_MODEL(actuator_map)(work->arg, work->res, work->iw, work->w, 0)) {
    for (r = 0; r < NACT * NU; ++r) actuators[r] = (real_t)NAN;
    return;
  }
  for (r = 0; r < NACT; ++r)  /* CasADi stores dense matrices column by column */
    for (k = 0; k < NU; ++k) actuators[r * NU + k] = matrix[k * NACT + r];
#else
  (void)work; (void)p; (void)actuators;
#endif
}

/* The feedforward at time t (zeros for a model without one); 1 when the model has one. */
GRADFLOW_INTERNAL int feedforward_at(work_t* work, const real_t* p, real_t t,
                                     real_t* feedforward) {
#if HAS_FEEDFORWARD
  work->arg[0] = &t; work->arg[1] = p; work->res[0] = feedforward;
  if (GRADFLOW_MODEL(feedforward)(work->arg, work->res, work->iw, work->w, 0)) {
    int i;
    for (i = 0; i < NU; ++i) feedforward[i] = (real_t)NAN;
  }
  return 1;
#else
  int i;
  (void)work; (void)p; (void)t;
  for (i = 0; i < NU; ++i) feedforward[i] = 0;
  return 0;
#endif
}

/* The largest |feedforward| per input over the schedule [from, from + eps] and a bound of
 * its rate, from GRADFLOW_FEEDFORWARD_POINTS samples (zeros without a feedforward): between
 * samples d apart, |f| <= max |f_k| + d max |f'| / 2 and |f'| <= the largest difference
 * quotient + d max |f''| / 2, max |f''| estimated by second differences. */
GRADFLOW_INTERNAL void feedforward_bounds(work_t* work, const real_t* p, real_t from,
                                          real_t eps, real_t* bound, real_t* rate) {
  real_t ff[3][NU + 1], curve[NU + 1];
  const real_t d = eps / (real_t)(GRADFLOW_FEEDFORWARD_POINTS - 1);
  int i, k;
  for (i = 0; i < NU; ++i) bound[i] = rate[i] = curve[i] = 0;
  for (k = 0; k < GRADFLOW_FEEDFORWARD_POINTS; ++k) {
    real_t* now = ff[k % 3];
    const real_t* before = ff[(k + 2) % 3];
    const real_t* earlier = ff[(k + 1) % 3];
    if (!feedforward_at(work, p, from + d * (real_t)k, now)) return;
    for (i = 0; i < NU; ++i) {
      if (real_fabs(now[i]) > bound[i]) bound[i] = real_fabs(now[i]);
      if (k >= 1 && real_fabs(now[i] - before[i]) / d > rate[i])
        rate[i] = real_fabs(now[i] - before[i]) / d;
      if (k >= 2 && real_fabs(now[i] - 2 * before[i] + earlier[i]) / (2 * d) > curve[i])
        curve[i] = real_fabs(now[i] - 2 * before[i] + earlier[i]) / (2 * d);
    }
  }
  for (i = 0; i < NU; ++i) {
    rate[i] += curve[i];
    bound[i] += rate[i] * d / 2;
  }
}

/* The second waveform of bracket entry b at `turns` periods of W tau (in the real type: a
 * float build does no double arithmetic here). Degrees 2 and 3 have one term. */
static real_t second_waveform(int b, real_t turns) {
  real_t angle = WAVE_ANGLE[b][0] * turns;
  real_t value = WAVE_WEIGHT[b][0] * (WAVE_KIND[b] ? real_sin(angle) : real_cos(angle));
  int q;
  for (q = 1; q < WAVE_COUNT[b]; ++q) {
    angle = WAVE_ANGLE[b][q] * turns;
    value += WAVE_WEIGHT[b][q] * (WAVE_KIND[b] ? real_sin(angle) : real_cos(angle));
  }
  return value;
}

/* The dithers at tau after a sampling instant of the nominal clock: with turns = phase0[b]
 * + kappa tau / eps (phase0: the phase at t0, in turns: every dither's period divides eps,
 * so t0 + j eps + tau has the phase of t0 + tau), the first component cos(2 pi turns) and
 * the second the degree's waveform. tau stays within one interval: the real type keeps it
 * exact enough. */
GRADFLOW_INTERNAL void dithers(const real_t* phase0, real_t tau, real_t eps, real_t* firsts,
                               real_t* seconds) {
  int b;
  for (b = 0; b < NB; ++b) {
    const real_t turns = real_fmod(phase0[b] + KAPPA[b] * tau / eps, (real_t)1);
    firsts[b] = real_cos((real_t)TWO_PI * turns);
    seconds[b] = second_waveform(b, turns);
  }
}

/* phase0 of the dithers for a schedule starting at t0 (in turns; once, at init): the
 * absolute-time phase of t0 with brackets of degree 2 only, 0 with degree 3 or 4 (phase 0
 * at every sampling instant, where the frequency screen's averaging holds for the whole
 * family). The clock is double: fmod of the double. */
GRADFLOW_INTERNAL void initial_phase(double t0, double eps, real_t* phase0) {
  int b;
  for (b = 0; b < NB; ++b)
    phase0[b] = MAX_DEGREE > 2 ? 0 : (real_t)fmod((double)KAPPA[b] * t0 / eps, 1.0);
}
