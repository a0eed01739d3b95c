/* ------------------------------------------------------------------------------------
 * gradflow-codegen: obstacles in the law (compiled against the package's <name>_model.h;
 * included by gradflow_controller.c): the clearance at a state, and safe sampling, which
 * scales a_j down until the interval's reach toward every obstacle stays within
 * GRADFLOW_SAFE_FRACTION of that obstacle's distance (docs/method.md, obstacles).
 * ---------------------------------------------------------------------------------- */
#include "gradflow_common.h"

#if NOBS > 0
/* Per bracket entry, the swing of its second waveform's integral (in units of 1 / W). */
static const real_t SECOND_REACH[NB + 1] = TABLE_SECOND_REACH;

/* The signed distances at (x, t) (the workspace's edge first, when there is one), their
 * gradients in the position (NOBS x NPOS, column-major), and the position rows of F and of
 * the fields (column-major). */
static int safety_terms(work_t* work, const real_t* p, const real_t* x, real_t t,
                        real_t* distances, real_t* normals, real_t* F_pos, real_t* fields_pos) {
  work->arg[0] = x; work->arg[1] = &t; work->arg[2] = p;
  work->res[0] = distances; work->res[1] = normals; work->res[2] = F_pos;
  work->res[3] = fields_pos;
  if (GRADFLOW_MODEL(safety)(work->arg, work->res, work->iw, work->w, 0))
    return GRADFLOW_STATUS_NONFINITE;
  return finite_all(distances, NOBS) ? GRADFLOW_STATUS_OK : GRADFLOW_STATUS_NONFINITE;
}

/* |column k of a position block (NPOS rows, column-major)|. */
static real_t column_norm(const real_t* block, int k) {
  real_t squared = 0;
  int i;
  for (i = 0; i < NPOS; ++i) squared += block[k * NPOS + i] * block[k * NPOS + i];
  return real_sqrt(squared);
}

/* The dithers' reach at lambda a: E[0] sqrt(lambda) + E[1] cbrt(lambda) + E[2] lambda^(1/4)
 * (a degree-d dither's amplitude grows like |a|^(1/d)). */
static real_t dither_reach(const real_t* E, real_t lambda) {
  return real_sqrt(lambda) * E[0] + real_cbrt(lambda) * E[1] + real_sqrt(real_sqrt(lambda)) * E[2];
}

/* The largest lambda in [0, 1] with lambda S + dither_reach(E, lambda) <= room. */
static real_t largest_share(real_t S, const real_t* E, real_t room) {
  real_t low = 0, high = 1;
  int i;
  if (!(room > 0)) return 0;
  if (S + dither_reach(E, 1) <= room) return 1;
  for (i = 0; i < 60; ++i) {  /* the reach grows with lambda: bisect */
    const real_t mid = (low + high) / 2;
    if (mid * S + dither_reach(E, mid) <= room) low = mid;
    else high = mid;
  }
  return low;
}

/* The largest lambda in [0, 1] for which interval j with lambda a keeps its reach toward
 * every obstacle within GRADFLOW_SAFE_FRACTION of that obstacle's distance: reach_i(lambda)
 * = lambda S_i + dither_reach(E, lambda), S_i = eps max(0, -step . n_i) the sampled step
 * toward obstacle i (step = F_pos a; a step away from it cannot reach it), E[d - 2] the
 * excursions of the degree-d dithers (amplitude times |f_pos| times the swing of the
 * waveform's integral: they swing both ways). */
static real_t safe_share(const real_t* a, real_t eps, const real_t* distances,
                         const real_t* normals, const real_t* F_pos, const real_t* fields_pos) {
  frozen_t unit;
  real_t step[NPOS + 1], length = 0, E[3] = {0, 0, 0}, share = 1;
  int i, k, b;
  for (i = 0; i < NPOS; ++i) {
    step[i] = 0;
    for (k = 0; k < NX; ++k) step[i] += F_pos[k * NPOS + i] * a[k];
    length += step[i] * step[i];
  }
  length = eps * real_sqrt(length);
  freeze(a, eps, &unit);
  for (b = 0; b < NB; ++b) {
    const real_t w = (real_t)TWO_PI * KAPPA[b];  /* radians per eps */
    const real_t first = real_fabs(unit.amp_first[b]) * column_norm(fields_pos, FIRST[b]) / w;
    const real_t second = real_fabs(unit.amp_second[b]) * column_norm(fields_pos, SECOND[b])
                          * SECOND_REACH[b] / w;
    E[DEGREE[b] - 2] += eps * (first + second);
  }
  for (k = 0; k < NOBS; ++k) {
    const real_t room = (real_t)GRADFLOW_SAFE_FRACTION * distances[k];
    real_t toward = 0;
    if (length + dither_reach(E, 1) <= room) continue;  /* out of reach whatever the direction */
    for (i = 0; i < NPOS; ++i) toward -= step[i] * normals[i * NOBS + k];
    toward = eps * (toward > 0 ? toward : 0);
    if (toward + dither_reach(E, 1) > room) {
      const real_t limit = largest_share(toward, E, room);
      if (limit < share) share = limit;
    }
  }
  return share;
}
#endif

/* a scaled down for safe sampling at (x, t): unchanged without obstacles. */
static int safe_sampling(work_t* work, const real_t* p, const real_t* x, real_t t, real_t eps,
                         real_t* a) {
#if NOBS > 0
  real_t distances[NOBS], normals[NOBS * NPOS], F_pos[NPOS * NX], fields_pos[NPOS * NU];
  real_t share;
  int i;
  const int status = safety_terms(work, p, x, t, distances, normals, F_pos, fields_pos);
  if (status) return status;
  share = safe_share(a, eps, distances, normals, F_pos, fields_pos);
  for (i = 0; i < NX; ++i) a[i] *= share;
#else
  (void)work; (void)p; (void)x; (void)t; (void)eps; (void)a;
#endif
  return GRADFLOW_STATUS_OK;
}

/* The smallest signed distance to an obstacle at (x, t) and which one (0: the workspace's
 * edge when the model has one, else the first disk); INFINITY and -1 without obstacles. */
GRADFLOW_INTERNAL int clearance(work_t* work, const real_t* p, const real_t* x, real_t t,
                                real_t* nearest_distance, int* nearest) {
#if NOBS > 0
  real_t distances[NOBS], normals[NOBS * NPOS], F_pos[NPOS * NX], fields_pos[NPOS * NU];
  int i;
  const int status = safety_terms(work, p, x, t, distances, normals, F_pos, fields_pos);
  if (status) return status;
  *nearest_distance = distances[0];
  *nearest = 0;
  for (i = 1; i < NOBS; ++i)
    if (distances[i] < *nearest_distance) { *nearest_distance = distances[i]; *nearest = i; }
#else
  (void)work; (void)p; (void)x; (void)t;
  *nearest_distance = (real_t)INFINITY;
  *nearest = -1;
#endif
  return GRADFLOW_STATUS_OK;
}
