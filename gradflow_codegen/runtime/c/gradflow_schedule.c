/* ------------------------------------------------------------------------------------
 * gradflow-codegen: each interval's schedule under the options' bounds, the same for every
 * model (included by gradflow_controller.c after gradflow_law.c, whose tables it reads).
 *
 * schedule_candidate() chooses the stretch c_j and the warp of an interval (each candidate):
 * the smallest stretch that keeps every bound row |y_r| <= limits[r] and |dy_r/dt| <=
 * rate_limits[r], from bounds of the unstretched interval (u scales as 1 / c, du/dt as
 * 1 / c^2): closed-form ones, or the smaller of those and a dense evaluation with a proven
 * interpolation margin (docs/method.md, the whole budget). time_law() maps the time since
 * t_j to the nominal time and the factor the controls are multiplied by.
 * ---------------------------------------------------------------------------------- */
#include "gradflow_common.h"

/* The warps' ramp shares tried when an interval is smoothed (GRADFLOW_RAMPS). */
static const real_t RAMPS[] = TABLE_RAMPS;
#define NRAMPS ((int)(sizeof RAMPS / sizeof RAMPS[0]))
/* The dense bounds' cells per ramp slot (0: no warp, i + 1: RAMPS[i]): of each ramp piece
 * (of the whole interval without a warp) and of the plateau. */
static const int BOUND_CELLS[NRAMPS + 1][2] = TABLE_BOUND_CELLS;

/* The bound rows y = M u: per row its coefficients of u. */
typedef struct {
  real_t row[NR][NU + 1];
} rows_t;

/* The rows of y = M u: row r is the unit row of control r, or actuator r - NU. */
static void fill_rows(const real_t* actuators, rows_t* rows) {
  int r, k;
  for (r = 0; r < NR; ++r)
    for (k = 0; k <= NU; ++k)  /* (the padding entry too) */
      rows->row[r][k] = k == NU ? 0 : r < NU ? (real_t)(k == r) : actuators[(r - NU) * NU + k];
}

/* Closed-form bounds of |y| and |dy/dtheta| over the nominal interval, y = row . u: the slow
 * part, each bracket's dithers (at degree 2 a cosine and a sine of one frequency: their
 * amplitude is the root of the sum of squares) and the feedforward's bounds. */
static void row_bounds(const frozen_t* frozen, const real_t* row, const real_t* ff_bound,
                       const real_t* ff_rate, real_t* value, real_t* rate) {
  real_t slow = 0, v = 0, d = 0;
  int k, b;
  for (k = 0; k < NU; ++k) {
    slow += row[k] * frozen->slow[k];
    v += real_fabs(row[k]) * ff_bound[k];
    d += real_fabs(row[k]) * ff_rate[k];
  }
  v += real_fabs(slow);
  for (b = 0; b < NB; ++b) {
    const real_t alpha = real_fabs(row[FIRST[b]] * frozen->amp_first[b]);
    const real_t beta = real_fabs(row[SECOND[b]] * frozen->amp_second[b]);
    const real_t w = (real_t)TWO_PI * KAPPA[b] / frozen->length;
    if (DEGREE[b] == 2) {
      const real_t amplitude = real_sqrt(alpha * alpha + beta * beta);
      v += amplitude;
      d += w * amplitude;
    } else {
      v += alpha + SECOND_PEAK[b] * beta;
      d += w * (alpha + SECOND_RATE[b] * beta);
    }
  }
  *value = v;
  *rate = d;
}

/* The warp of this ramp at r in [0, 1]: s(r), s'(r) and s''(r) (ramp 0: s(r) = r). s' rises
 * from 0 to plateau = 1 / (1 - ramp) over the first ramp share of the interval as
 * (1 - cos(pi r / ramp)) / 2, stays there, and falls back to 0 over the last share. */
static void warp_at(real_t ramp, real_t r, real_t* s, real_t* ds, real_t* dds) {
  const real_t plateau = 1 / (1 - ramp);
  real_t q, mirrored = 1;
  if (!(ramp > 0)) { *s = r; *ds = 1; *dds = 0; return; }
  if (r <= 0 || r >= 1) { *s = r <= 0 ? 0 : 1; *ds = 0; *dds = 0; return; }
  q = r;
  if (r > (real_t)0.5) { q = 1 - r; mirrored = -1; }  /* symmetric about r = 1/2 */
  if (q < ramp) {
    const real_t angle = (real_t)GRADFLOW_PI * q / ramp;
    *s = plateau / 2 * (q - ramp / (real_t)GRADFLOW_PI * real_sin(angle));
    *ds = plateau / 2 * (1 - real_cos(angle));
    *dds = mirrored * plateau / 2 * (real_t)GRADFLOW_PI / ramp * real_sin(angle);
  } else {
    *s = plateau * (q - ramp / 2);
    *ds = plateau;
    *dds = 0;
  }
  if (mirrored < 0) *s = 1 - *s;
}

/* max |s^(k)| of the warp of this ramp, k = 1 .. 4 (S[0] unused). */
static void warp_peaks(real_t ramp, real_t* S) {
  const real_t plateau = ramp > 0 ? 1 / (1 - ramp) : 1, w = ramp > 0
      ? (real_t)GRADFLOW_PI / ramp : 0;
  S[0] = 0;
  S[1] = plateau;
  S[2] = plateau / 2 * w;
  S[3] = plateau / 2 * w * w;
  S[4] = plateau / 2 * w * w * w;
}

/* One interval while its schedule is chosen: its coefficients, frozen law and feedforward
 * bounds (per input, of |u_ff| and |du_ff/dtheta| over its schedule). */
typedef struct {
  frozen_t frozen;
  real_t a[NX];
  real_t ff_bound[NU + 1], ff_rate[NU + 1];
} candidate_t;

/* Closed-form bounds of |d^k Y / dq^k| (k = 0 .. 3) of y = row . u without the feedforward
 * and the warp, q = tau / eps_j the nominal share of the interval. */
static void share_derivative_bounds(const frozen_t* frozen, const real_t* row, real_t* B) {
  real_t slow = 0;
  int k, b, q;
  for (k = 0; k < NU; ++k) slow += row[k] * frozen->slow[k];
  B[0] = real_fabs(slow);
  B[1] = B[2] = B[3] = 0;
  for (b = 0; b < NB; ++b) {
    const real_t alpha = real_fabs(row[FIRST[b]] * frozen->amp_first[b]);
    const real_t beta = real_fabs(row[SECOND[b]] * frozen->amp_second[b]);
    real_t w = (real_t)TWO_PI * KAPPA[b];
    B[0] += alpha;
    B[1] += alpha * w;
    B[2] += alpha * w * w;
    B[3] += alpha * w * w * w;
    for (q = 0; q < WAVE_COUNT[b]; ++q) {
      const real_t weight = beta * real_fabs(WAVE_WEIGHT[b][q]);
      w = WAVE_ANGLE[b][q] * KAPPA[b];
      B[0] += weight;
      B[1] += weight * w;
      B[2] += weight * w * w;
      B[3] += weight * w * w * w;
    }
  }
}

/* The dithers' first and second components of every bracket entry at the nominal share q
 * of the interval (F0, G0) and their derivatives in q (F1, G1). */
static void dither_slopes(const real_t* phase0, real_t q, real_t* F0, real_t* F1, real_t* G0,
                          real_t* G1) {
  int b, k;
  for (b = 0; b < NB; ++b) {
    const real_t turns = real_fmod(phase0[b] + KAPPA[b] * q, (real_t)1);
    const real_t angle = (real_t)TWO_PI * turns;
    F0[b] = real_cos(angle);
    F1[b] = -(real_t)TWO_PI * KAPPA[b] * real_sin(angle);
    G0[b] = G1[b] = 0;
    for (k = 0; k < WAVE_COUNT[b]; ++k) {
      const real_t phase = WAVE_ANGLE[b][k] * turns, w = WAVE_ANGLE[b][k] * KAPPA[b];
      G0[b] += WAVE_WEIGHT[b][k] * (WAVE_KIND[b] ? real_sin(phase) : real_cos(phase));
      G1[b] += WAVE_WEIGHT[b][k] * w * (WAVE_KIND[b] ? real_cos(phase) : -real_sin(phase));
    }
  }
}

/* The interpolation margin of a grid of cells at most delta wide on the warp whose
 * derivatives' peaks are S, added to the peak (of |y_r|) and the slope (of |dy_r/dr|):
 * delta^2 / 8 times bounds of |y''| and |y'''| of y = s' Y(s), by the chain rule from
 * closed-form bounds of Y's derivatives. */
static void add_margins(const frozen_t* frozen, const rows_t* rows, const real_t* S,
                        real_t delta, real_t* peak, real_t* slope) {
  int r;
  for (r = 0; r < NR; ++r) {
    real_t B[4];
    share_derivative_bounds(frozen, rows->row[r], B);
    peak[r] += delta * delta / 8
        * (S[3] * B[0] + 3 * S[1] * S[2] * B[1] + S[1] * S[1] * S[1] * B[2]);
    slope[r] += delta * delta / 8
        * (S[4] * B[0] + (4 * S[1] * S[3] + 3 * S[2] * S[2]) * B[1]
           + 6 * S[1] * S[1] * S[2] * B[2] + S[1] * S[1] * S[1] * S[1] * B[3]);
  }
}

/* Dense bounds (docs/method.md, the whole budget): per bound row, the largest |y| (peak)
 * and |dy/dr| (slope) of the unstretched interval on the warp of ramp slot `slot` (0: none,
 * else RAMPS[slot - 1]), y = row . u without the feedforward (bounded apart), r the share of
 * the interval. y is evaluated on the cells of BOUND_CELLS[slot] (its ramps' and its
 * plateau's: at most 1 / (points per turn (s'max fastest tone + 1 / (2 ramp))) of the
 * interval, counted once by the generator so that float and double builds use one grid), the
 * warp's pieces' ends included, and the margin delta^2 / 8 max |y''| (for dy/dr: max |y'''|)
 * of the grid's linear interpolation is added: what comes out bounds the continuous
 * maximum. */
static void dense_bounds(const frozen_t* frozen, const rows_t* rows, const real_t* phase0,
                         int slot, real_t* peak, real_t* slope) {
  real_t S[5], starts[4], slows[NR];
  real_t F0[NB + 1], F1[NB + 1], G0[NB + 1], G1[NB + 1];
  int r, b, piece, i;
  const real_t ramp = slot > 0 ? RAMPS[slot - 1] : 0;
  real_t delta = 0;
  warp_peaks(ramp, S);
  starts[0] = 0;
  starts[1] = ramp > 0 ? ramp : 1;
  starts[2] = ramp > 0 ? 1 - ramp : 1;
  starts[3] = 1;
  for (r = 0; r < NR; ++r) {
    peak[r] = slope[r] = slows[r] = 0;
    for (i = 0; i < NU; ++i) slows[r] += rows->row[r][i] * frozen->slow[i];
  }
  for (piece = 0; piece < (ramp > 0 ? 3 : 1); ++piece) {
    const real_t from = starts[piece], span = starts[piece + 1] - from;
    const int cells = BOUND_CELLS[slot][piece == 1];  /* 0: no plateau */
    if (cells > 0 && span / (real_t)cells > delta) delta = span / (real_t)cells;
    for (i = 0; cells > 0 && i <= cells; ++i) {
      real_t s, ds, dds;
      warp_at(ramp, from + span * (real_t)i / (real_t)cells, &s, &ds, &dds);
      dither_slopes(phase0, s, F0, F1, G0, G1);
      for (r = 0; r < NR; ++r) {
        real_t Y = slows[r], Y1 = 0, y, dy;
        for (b = 0; b < NB; ++b) {
          const real_t first = rows->row[r][FIRST[b]] * frozen->amp_first[b];
          const real_t second = rows->row[r][SECOND[b]] * frozen->amp_second[b];
          Y += first * F0[b] + second * G0[b];
          Y1 += first * F1[b] + second * G1[b];
        }
        y = real_fabs(ds * Y);                  /* y = s' Y(s) */
        dy = real_fabs(dds * Y + ds * ds * Y1);  /* dy/dr = s'' Y + s'^2 Y_q */
        if (y > peak[r]) peak[r] = y;
        if (dy > slope[r]) slope[r] = dy;
      }
    }
  }
  add_margins(frozen, rows, S, delta, peak, slope);
}

/* The smallest stretch >= 1 that brings bounds Y of |y_r| and R of |dy_r/dsigma| of the
 * unstretched interval within the limits: y scales as 1 / c, its rate as 1 / c^2. */
static real_t needed_stretch(const options_t* options, const real_t* Y, const real_t* R) {
  real_t stretch = 1;
  int r;
  for (r = 0; r < NR; ++r) {
    if (real_finite(options->limits[r]) && Y[r] / options->limits[r] > stretch)
      stretch = Y[r] / options->limits[r];
    if (real_finite(options->rate_limits[r])) {
      const real_t c = real_sqrt(R[r] / options->rate_limits[r]);
      if (c > stretch) stretch = c;
    }
  }
  return stretch;
}

/* The stretch the interval needs on the warp of ramp slot `slot` (0: none), from bounds of
 * |y_r| and |dy_r/dsigma| of its unstretched interval: the closed-form ones (|y| <= s'max B,
 * |dy/dsigma| <= s''max B / eps_j + s'max^2 B'), or with `dense` the smaller of those and
 * the dense bounds plus the feedforward's share. */
static real_t ramp_stretch(const candidate_t* candidate, const options_t* options,
                           const rows_t* rows, const real_t* phase0, int slot, int dense) {
  real_t S[5], Y[NR], R[NR], peak[NR], slope[NR];
  const real_t length = candidate->frozen.length;
  int r, k;
  warp_peaks(slot > 0 ? RAMPS[slot - 1] : 0, S);
  if (dense) dense_bounds(&candidate->frozen, rows, phase0, slot, peak, slope);
  for (r = 0; r < NR; ++r) {
    real_t value, rate, ff_value = 0, ff_rate = 0;
    row_bounds(&candidate->frozen, rows->row[r], candidate->ff_bound, candidate->ff_rate,
               &value, &rate);
    Y[r] = S[1] * value;
    R[r] = S[2] * value / length + S[1] * S[1] * rate;
    if (!dense) continue;
    for (k = 0; k < NU; ++k) {
      ff_value += real_fabs(rows->row[r][k]) * candidate->ff_bound[k];
      ff_rate += real_fabs(rows->row[r][k]) * candidate->ff_rate[k];
    }
    value = peak[r] + S[1] * ff_value;
    rate = slope[r] / length + S[2] * ff_value / length + S[1] * S[1] * ff_rate;
    if (value < Y[r]) Y[r] = value;
    if (rate < R[r]) R[r] = rate;
  }
  return needed_stretch(options, Y, R);
}

/* The interval's stretch c_j and warp under the options' bounds (docs/method.md): the
 * smallest c >= 1 for which bounds of |y_r| and |dy_r/dsigma| of the unstretched interval
 * give |y_r| <= limits[r] and |dy_r/dt| <= rate_limits[r] at the stretch; with
 * options->smooth (and warp allowed), the ramp among GRADFLOW_RAMPS that needs the smallest
 * c (without rate limits the gentlest, RAMPS[0]). smooth GRADFLOW_SMOOTH_AUTO warps when any
 * rate limit is finite. dense: the bounds from a dense evaluation where they are smaller
 * than the closed-form ones (sampling instants; the classical solution, which schedules at
 * every instant, keeps the closed form), for the ramp the closed form prefers and its two
 * neighbours in RAMPS (the dense evaluation is the costly part; the ratio of the two bounds
 * changes little from one ramp to the next). */
static void schedule_candidate(candidate_t* candidate, const options_t* options,
                               const real_t* actuators, const real_t* phase0, int warp,
                               int dense) {
  frozen_t* frozen = &candidate->frozen;
  rows_t rows;
  int r, i, rated = 0, bounded = 0, smooth, tried, first, last, best = -1;
  fill_rows(actuators, &rows);
  for (r = 0; r < NR; ++r) {
    rated |= real_finite(options->rate_limits[r]);
    bounded |= real_finite(options->limits[r]) || real_finite(options->rate_limits[r]);
  }
  smooth = options->smooth == GRADFLOW_SMOOTH_AUTO ? rated : options->smooth;
  tried = warp && smooth ? (rated ? NRAMPS : 1) : 0;
  first = tried > 0 ? 0 : -1;  /* smoothed: every interval is warped; -1: no warp */
  last = tried > 0 ? tried - 1 : -1;
  if (bounded && dense && tried > 1) {  /* the closed form's choice, then its neighbours */
    real_t least = 0;
    for (i = 0; i < tried; ++i) {
      const real_t stretch = ramp_stretch(candidate, options, &rows, phase0, i + 1, 0);
      if (i == 0 || stretch < least) { least = stretch; best = i; }
    }
    first = best > 0 ? best - 1 : 0;
    last = best < tried - 1 ? best + 1 : tried - 1;
  }
  for (i = first; i <= last; ++i) {
    const real_t stretch = bounded
        ? ramp_stretch(candidate, options, &rows, phase0, i + 1, dense) : 1;
    if (i == first || stretch < frozen->stretch) {  /* ties: the gentler ramp, tried first */
      frozen->stretch = stretch;
      frozen->ramp = i < 0 ? 0 : RAMPS[i];
    }
  }
  frozen->scale = 1 / frozen->stretch;
  frozen->plateau = frozen->ramp > 0 ? 1 / (1 - frozen->ramp) : 1;
}

/* One interval's schedule with the closed-form bounds (the classical solution's: no warp). */
GRADFLOW_INTERNAL void schedule(frozen_t* frozen, const options_t* options,
                                const real_t* actuators, const real_t* ff_bound,
                                const real_t* ff_rate, int warp) {
  candidate_t candidate;
  memcpy(&candidate.frozen, frozen, sizeof *frozen);
  memcpy(candidate.ff_bound, ff_bound, sizeof(real_t) * NU);
  memcpy(candidate.ff_rate, ff_rate, sizeof(real_t) * NU);
  schedule_candidate(&candidate, options, actuators, NULL, warp, 0);
  memcpy(frozen, &candidate.frozen, sizeof *frozen);
}

/* The time law at r = sigma / (stretch eps_j) in [0, 1]: the nominal share s(r) (tau =
 * eps_j s) and the factor s'(r) / stretch the controls are multiplied by. */
GRADFLOW_INTERNAL void time_law(const frozen_t* frozen, real_t r, real_t* share, real_t* rate) {
  real_t ds, dds;
  if (!(frozen->ramp > 0)) { *share = r; *rate = frozen->scale; return; }
  warp_at(frozen->ramp, r, share, &ds, &dds);
  *rate = ds * frozen->scale;
}
