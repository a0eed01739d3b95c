/* ------------------------------------------------------------------------------------
 * gradflow-codegen: pi_eps-solutions (included by gradflow_loop.c), for a group of
 * members stepped together: one member for a single run, up to GRADFLOW_LANES in a batch,
 * whose RK4 steps then run in one call of the lane kernel (<name>_lanes.c: the same step
 * over the lanes, with vector sin and cos where the machine has them). An interval whose
 * laws are all unwarped and not held runs in the lanes from its first step to its last
 * (lanes_interval): states, controls and efforts stay there. Every member keeps its own
 * schedule, clock, hold and failure: a member whose clock has run out or that failed stops
 * stepping (its lane is filled with a running member's values and ignored).
 * ---------------------------------------------------------------------------------- */

/* A member's run: where its output goes (set by the caller) and its state between steps. */
typedef struct {
  const double* x0;
  const double* noise;  /* NULL, or (intervals x NX) errors added to the sampled states */
  double *t_out, *x_out, *u_out, *fault;
  const schedule_t* out;
  double* feedforward;  /* the interval's feedforward at its 2 substeps + 1 stage times */
  frozen_t frozen;
  double x[NX], next[NX], u[NU + 1], u_next[NU + 1], u4[NU + 1];
  double elapsed, tj, h;  /* elapsed: the schedule's length so far, in eps */
  long row, nominal, intervals;  /* nominal: the schedule's eps since t0; intervals run */
  int holding, state, status;
  guard_t guard;
} member_t;

#define MEMBER_RUNNING 0
#define MEMBER_ENDED 1   /* its own clock reached the end */
#define MEMBER_FAILED 2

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

/* Whether the run keeps the row at the start of step s of an interval. */
static int kept(const run_t* run, int s) {
  return run->keep == GRADFLOW_KEEP_ALL || (run->keep == GRADFLOW_KEEP_SAMPLES && s == 0);
}

static void fail(member_t* m, int status, double t, const double* x) {
  m->status = failed(m->out, m->row, status, t, x, m->fault);
  m->state = MEMBER_FAILED;
}

/* Interval j of a running member: its sampling instant t_j = t0 + eps (c_0 n_0 + ... +
 * c_{j-1} n_{j-1}) (c: the stretch, 1 without limits; n: the nominal eps, 1 unless adaptive
 * sampling chose a longer interval), the law frozen there and the step c_j n_j h. Under
 * limits or adaptive sampling the member ends at the first t_j at or after the unlimited
 * run's end, so it has at most `intervals` intervals. */
static void start_interval(const run_t* run, loop_work_t* work, member_t* m, long j) {
  const double t_end = run->t0 + (double)run->intervals * run->eps;
  double measured[NX];
  int k, status;
  m->tj = run->t0 + m->elapsed * run->eps;
  if (run->own_clock && m->tj >= t_end - GRADFLOW_SAMPLE_TOLERANCE * run->eps) {
    m->state = MEMBER_ENDED;
    return;
  }
  memcpy(measured, m->x, sizeof(double) * NX);
  for (k = 0; m->noise && k < NX; ++k) measured[k] += m->noise[j * NX + k];
  status = sample(run, work, measured, m->tj, run->t0 + (double)m->nominal * run->eps,
                  &m->holding, &m->frozen, m->feedforward);
  if (status) {
    fail(m, status, m->tj, m->x);
    return;
  }
  m->h = m->frozen.stretch * (run->h * (double)m->frozen.units);
  if (m->out->t_samples) m->out->t_samples[j] = m->tj;
  if (m->out->stretch) m->out->stretch[j] = m->frozen.stretch;
  stage_controls(run, &m->frozen, m->feedforward, 0, m->u_next);
}

/* One RK4 step of one member as one straight-line CasADi function (a frozen: the controls
 * at t, t + h/2, t + h are known in advance); u2 is the control at the step's midpoint. */
static int member_step(const run_t* run, loop_work_t* work, member_t* m, double t,
                       const double* u2) {
  work->arg[0] = m->x; work->arg[1] = &t; work->arg[2] = &m->h; work->arg[3] = run->plant_p;
  work->arg[4] = m->u; work->arg[5] = u2; work->arg[6] = m->u4; work->res[0] = m->next;
  return GRADFLOW_MODEL(step_pi)(work->arg, work->res, work->iw, work->w, 0)
      ? GRADFLOW_STATUS_NONFINITE : GRADFLOW_STATUS_OK;
}

/* A group's arguments of the lane kernel, member-innermost (value k of lane l at
 * [k * GRADFLOW_LANES + l]), and the frozen laws of its interval for the stage controls of
 * every lane at once: when every running member's interval is unwarped and not held
 * (`direct`), the controls at stage i are rate (slow + feedforward + amp_first first_i +
 * amp_second second_i) with the dither table's row i, as frozen_controls() computes them,
 * and the whole interval runs in the lanes (lanes_interval). Idle lanes (a member that
 * ended or failed) carry a running member's values. */
typedef struct {
  double x[NX * GRADFLOW_LANES], t[GRADFLOW_LANES], h[GRADFLOW_LANES], tj[GRADFLOW_LANES];
  double p[NP * GRADFLOW_LANES + 1], u1[NU * GRADFLOW_LANES], u2[NU * GRADFLOW_LANES];
  double u4[NU * GRADFLOW_LANES], next[NX * GRADFLOW_LANES];
  double slow[NU * GRADFLOW_LANES], first[(NB + 1) * GRADFLOW_LANES];
  double second[(NB + 1) * GRADFLOW_LANES], rate[GRADFLOW_LANES];
  double effort[(NU + 1) * GRADFLOW_LANES];  /* direct packs: each lane's member's effort */
  const double* feedforward[GRADFLOW_LANES];  /* each lane's member's, or NULL */
  int lane_of[GRADFLOW_LANES];  /* the member each lane carries */
  int direct, fed;  /* fed: a lane has a feedforward */
} lane_pack_t;

#if HAS_LANES
/* Rows k < rows of lane l of member-innermost values, into out. */
static GRADFLOW_LANE_INLINE void lane_gather(const double* lanes, int rows, int l,
                                             double* out) {
  int k;
  for (k = 0; k < rows; ++k) out[k] = lanes[k * GRADFLOW_LANES + l];
}

/* Rows k < rows of values into lane l of member-innermost lanes. */
static GRADFLOW_LANE_INLINE void lane_scatter(const double* values, int rows, int l,
                                              double* lanes) {
  int k;
  for (k = 0; k < rows; ++k) lanes[k * GRADFLOW_LANES + l] = values[k];
}

/* The interval's part of the pack: which member each lane carries, the plant's
 * parameters and (when direct) the frozen laws. */
static void pack_interval(const run_t* run, const member_t* group, int count,
                          lane_pack_t* pack) {
  int l, first = 0;
  while (first < count && group[first].state != MEMBER_RUNNING) ++first;
  pack->direct = first < count;
  pack->fed = 0;
  for (l = 0; l < GRADFLOW_LANES; ++l) {
    const int i = l < count && group[l].state == MEMBER_RUNNING ? l : first;
    const member_t* m = &group[i < count ? i : 0];
    const frozen_t* frozen = &m->frozen;
    pack->lane_of[l] = i;
    pack->tj[l] = m->tj;
    pack->h[l] = m->h;
    pack->feedforward[l] = m->feedforward;
    pack->fed |= pack->feedforward[l] != NULL;
    if (frozen->ramp > 0 || frozen->held) pack->direct = 0;
    lane_scatter(run->plant_p, NP, l, pack->p);
    lane_scatter(frozen->slow, NU, l, pack->slow);
    lane_scatter(frozen->amp_first, NB, l, pack->first);
    lane_scatter(frozen->amp_second, NB, l, pack->second);
    pack->rate[l] = frozen->scale;
  }
}

/* The stage-i controls of every lane from the dither table (direct packs only). */
static GRADFLOW_LANE_INLINE void lane_controls(const run_t* run, const lane_pack_t* pack,
                                               int i, double* restrict u) {
  double firsts[NB + 1], seconds[NB + 1];
  int l, k, b;
  memcpy(firsts, run->firsts + i * NB, sizeof(double) * NB);
  memcpy(seconds, run->seconds + i * NB, sizeof(double) * NB);
  if (!pack->fed)  /* (+ 0 as frozen_controls adds it: the lanes are the scalar law's) */
    for (k = 0; k < NU * GRADFLOW_LANES; ++k) u[k] = pack->slow[k] + 0.0;
  for (k = 0; pack->fed && k < NU; ++k)
    for (l = 0; l < GRADFLOW_LANES; ++l) {
      const double* ff = pack->feedforward[l];
      u[k * GRADFLOW_LANES + l] = pack->slow[k * GRADFLOW_LANES + l]
                                  + (ff ? ff[i * NU + k] : 0);
    }
  for (b = 0; b < NB; ++b)
    for (l = 0; l < GRADFLOW_LANES; ++l) {
      u[FIRST[b] * GRADFLOW_LANES + l] += pack->first[b * GRADFLOW_LANES + l] * firsts[b];
      u[SECOND[b] * GRADFLOW_LANES + l] += pack->second[b * GRADFLOW_LANES + l] * seconds[b];
    }
  for (k = 0; k < NU; ++k)
    for (l = 0; l < GRADFLOW_LANES; ++l) u[k * GRADFLOW_LANES + l] *= pack->rate[l];
}

/* The lane kernel's RK4 step of the pack (its states x, stage controls u1, u2, u4 and the
 * step's start times t) into next. */
static GRADFLOW_LANE_INLINE void lanes_kernel(loop_work_t* work, lane_pack_t* pack) {
  const double* arg[7];
  double* res[1];
  arg[0] = pack->x; arg[1] = pack->t; arg[2] = pack->h; arg[3] = pack->p;
  arg[4] = pack->u1; arg[5] = pack->u2; arg[6] = pack->u4; res[0] = pack->next;
  GRADFLOW_MODEL(step_pi_lanes)(arg, res, work->lanes);
}

/* The RK4 step s of every running member of a pack that is not direct, in one call of the
 * lane kernel: the members' states and stage controls (u2: each member's midpoint control,
 * m->u4 its end control) go in, every running member gets its next state. */
static void lanes_step(loop_work_t* work, member_t* group, int count, int s,
                       lane_pack_t* pack, double (*u2)[NU + 1]) {
  int l;
  for (l = 0; l < GRADFLOW_LANES; ++l) {
    const member_t* m = &group[pack->lane_of[l]];
    lane_scatter(m->x, NX, l, pack->x);
    lane_scatter(m->u, NU, l, pack->u1);
    lane_scatter(u2[pack->lane_of[l]], NU, l, pack->u2);
    lane_scatter(m->u4, NU, l, pack->u4);
    pack->t[l] = m->tj + (double)s * m->h;
  }
  lanes_kernel(work, pack);
  for (l = 0; l < count; ++l)
    if (group[l].state == MEMBER_RUNNING) lane_gather(pack->next, NX, l, group[l].next);
}

/* Lane `to` of a direct pack takes lane `from`'s member, state and law (a member failed). */
static void lane_copy(lane_pack_t* pack, int from, int to) {
  double* const rows[] = {pack->x, pack->next, pack->u1, pack->u4, pack->slow, pack->first,
                          pack->second};
  const int sizes[] = {NX, NX, NU, NU, NU, NB, NB};
  int r, k;
  for (r = 0; r < 7; ++r)
    for (k = 0; k < sizes[r]; ++k)
      rows[r][k * GRADFLOW_LANES + to] = rows[r][k * GRADFLOW_LANES + from];
  pack->t[to] = pack->t[from]; pack->h[to] = pack->h[from]; pack->tj[to] = pack->tj[from];
  pack->rate[to] = pack->rate[from];
  pack->feedforward[to] = pack->feedforward[from];
  pack->lane_of[to] = pack->lane_of[from];
}

/* What account() adds for each lane's step-start control u1, in the lanes. */
static GRADFLOW_LANE_INLINE void lanes_account(lane_pack_t* pack) {
  double squared[GRADFLOW_LANES] = {0};
  int k, l;
  for (k = 0; k < NU; ++k)
    for (l = 0; l < GRADFLOW_LANES; ++l) {
      const double u = pack->u1[k * GRADFLOW_LANES + l];
      double* const peak = &pack->effort[k * GRADFLOW_LANES + l];
      if (fabs(u) > *peak) *peak = fabs(u);
      squared[l] += u * u;
    }
  for (l = 0; l < GRADFLOW_LANES; ++l)
    pack->effort[NU * GRADFLOW_LANES + l] += squared[l] * pack->h[l];
}

/* Whether every value of lane l in next is finite (x * 0 is NaN exactly when x is not
 * finite), for all lanes at once. */
static GRADFLOW_LANE_INLINE int lanes_finite(const lane_pack_t* pack, int* finite) {
  double zero[GRADFLOW_LANES] = {0};
  int k, l, all = 1;
  for (k = 0; k < NX; ++k)
    for (l = 0; l < GRADFLOW_LANES; ++l) zero[l] += pack->next[k * GRADFLOW_LANES + l] * 0.0;
  for (l = 0; l < GRADFLOW_LANES; ++l) all &= finite[l] = zero[l] == 0.0;
  return all;
}

/* Member m takes its state and effort back from lane l of a direct pack. */
static GRADFLOW_LANE_INLINE void lane_hand_back(const lane_pack_t* pack, member_t* m, int l) {
  lane_gather(pack->x, NX, l, m->x);
  if (m->out->effort) lane_gather(pack->effort, NU + 1, l, m->out->effort);
}

/* Member m (lane l) fails in a step of a direct pack: its state before the step is its
 * last good one, its effort so far is its own; its lane then carries a running member's. */
static void lane_fail(const lane_pack_t* pack, member_t* m, int l, int status, double t) {
  lane_hand_back(pack, m, l);
  fail(m, status, t, m->x);
}

/* After step s of a direct pack whose lanes are not all finite, or that keeps the step's
 * row or has obstacles: per member what a run records and checks (its output row, a finite
 * state, the obstacles); a failed member's lane takes a running member's. Returns whether
 * a member still runs. */
static int lanes_checks(const run_t* run, loop_work_t* work, member_t* group, int count,
                        int s, lane_pack_t* pack, const int* finite) {
  int l, status, running = 0, live = -1;
  for (l = 0; l < count; ++l) {
    member_t* m = &group[l];
    const double t = pack->t[l];
    if (m->state != MEMBER_RUNNING) continue;
    if (kept(run, s)) {
      lane_gather(pack->x, NX, l, m->x);
      lane_gather(pack->u1, NU, l, m->u);
      record(m->row++, t, m->x, m->u, m->t_out, m->x_out, m->u_out);
    }
    status = finite[l] ? GRADFLOW_STATUS_OK : GRADFLOW_STATUS_NONFINITE;
    if (!status && NOBS > 0) {
      lane_gather(pack->next, NX, l, m->next);
      status = guard_step(run, work, &m->guard, m->next, t + pack->h[l], 0, m->fault);
    }
    if (status) lane_fail(pack, m, l, status, t + pack->h[l]);
    else live = l;
    running += m->state == MEMBER_RUNNING;
  }
  for (l = 0; running && l < GRADFLOW_LANES; ++l)
    if (pack->lane_of[l] >= count || group[pack->lane_of[l]].state != MEMBER_RUNNING)
      lane_copy(pack, live, l);
  return running;
}

/* The interval of a direct pack in the lanes: the states, controls and efforts go in once;
 * each RK4 step forms its stage controls, steps and accounts every lane, then records and
 * checks member by member; the running members take their states back at the end. */
GRADFLOW_LANE_CLONES
static void lanes_interval(const run_t* run, loop_work_t* work, member_t* group, int count,
                           lane_pack_t* pack) {
  static const double NO_EFFORT[NU + 1] = {0};
  int finite[GRADFLOW_LANES], l, s;
  for (l = 0; l < GRADFLOW_LANES; ++l) {
    const member_t* m = &group[pack->lane_of[l]];
    lane_scatter(m->x, NX, l, pack->x);
    lane_scatter(m->u_next, NU, l, pack->u1);
    lane_scatter(m->out->effort ? m->out->effort : NO_EFFORT, NU + 1, l, pack->effort);
  }
  for (s = 0; s < run->substeps; ++s) {
    lane_controls(run, pack, 2 * s + 1, pack->u2);
    lane_controls(run, pack, 2 * s + 2, pack->u4);
    for (l = 0; l < GRADFLOW_LANES; ++l) pack->t[l] = pack->tj[l] + (double)s * pack->h[l];
    lanes_kernel(work, pack);
    lanes_account(pack);
    if ((!lanes_finite(pack, finite) || kept(run, s) || NOBS > 0)
        && !lanes_checks(run, work, group, count, s, pack, finite))
      return;
    memcpy(pack->x, pack->next, sizeof pack->x);
    memcpy(pack->u1, pack->u4, sizeof pack->u1);
  }
  for (l = 0; l < count; ++l) {
    member_t* m = &group[l];
    if (m->state != MEMBER_RUNNING) continue;
    lane_hand_back(pack, m, l);
    lane_gather(pack->u1, NU, l, m->u_next);
  }
}
#endif

/* Step s of the interval for every running member, unless the interval runs in the lanes:
 * its controls at the step's stages, the RK4 step (the lane kernel's, or member by member),
 * then per member what a run records and checks (its effort, its output row, a finite
 * state, the obstacles). */
static void group_step(const run_t* run, loop_work_t* work, member_t* group, int count,
                       int s, lane_pack_t* pack) {
  double u2[GRADFLOW_LANES][NU + 1];
  int i, status;
  for (i = 0; i < count; ++i) {
    member_t* m = &group[i];
    if (m->state != MEMBER_RUNNING) continue;
    memcpy(m->u, m->u_next, sizeof(double) * NU);  /* u_next becomes the control at the end */
    stage_controls(run, &m->frozen, m->feedforward, 2 * s + 1, u2[i]);
    stage_controls(run, &m->frozen, m->feedforward, 2 * s + 2, m->u4);
  }
#if HAS_LANES
  if (pack) lanes_step(work, group, count, s, pack, u2);
#endif
  for (i = 0; i < count; ++i) {
    member_t* m = &group[i];
    const double t = m->tj + (double)s * m->h;
    if (m->state != MEMBER_RUNNING) continue;
    status = pack ? GRADFLOW_STATUS_OK : member_step(run, work, m, t, u2[i]);
    if (status) {
      fail(m, status, t, m->x);
      continue;
    }
    memcpy(m->u_next, m->u4, sizeof(double) * NU);
    account(m->out->effort, m->u, m->h);
    if (kept(run, s)) record(m->row++, t, m->x, m->u, m->t_out, m->x_out, m->u_out);
    if (!finite_all(m->next, NX)) {
      fail(m, GRADFLOW_STATUS_NONFINITE, t + m->h, m->x);
      continue;
    }
    status = guard_step(run, work, &m->guard, m->next, t + m->h, 0, m->fault);
    if (status) {
      fail(m, status, t + m->h, m->x);
      continue;
    }
    memcpy(m->x, m->next, sizeof(double) * NX);
  }
}

/* The last row of a member that did not fail: the state at the end and the control that
 * continues the last interval (or, with no interval, the law sampled there). */
static void finish(const run_t* run, loop_work_t* work, member_t* m) {
  int status;
  m->tj = run->t0 + m->elapsed * run->eps;
  if (m->intervals == 0) {
    status = sample(run, work, m->x, m->tj, run->t0, &m->holding, &m->frozen, m->feedforward);
    if (status) {
      fail(m, status, m->tj, m->x);
      return;
    }
  }
  stage_controls(run, &m->frozen, m->feedforward, m->intervals ? 2 * run->substeps : 0, m->u);
  if (run->keep == GRADFLOW_KEEP_FINAL) m->row = 0;
  record(m->row, m->tj, m->x, m->u, m->t_out, m->x_out, m->u_out);
  if (m->out->t_samples) m->out->t_samples[m->intervals] = m->tj;
  if (m->out->used) *m->out->used = m->intervals;
  m->status = finished(m->out, m->row);
}

/* The pi_eps-solutions of a group of members (count <= GRADFLOW_LANES; lanes: step them
 * with the lane kernel), interval by interval in step; each member's status in its own. */
static void integrate_pi(const run_t* run, loop_work_t* work, member_t* group, int count,
                         int lanes) {
  lane_pack_t pack;
  long j;
  int i, s, running;
  lanes = HAS_LANES && lanes;
  pack.direct = 0;
  for (i = 0; i < count; ++i) {
    member_t* m = &group[i];
    memcpy(m->x, m->x0, sizeof(double) * NX);
    memset(&m->frozen, 0, sizeof m->frozen);
    memset(&m->guard, 0, sizeof m->guard);
    m->elapsed = 0.0; m->row = 0; m->nominal = 0; m->intervals = 0; m->holding = 0;
    m->state = MEMBER_RUNNING;
    m->status = guard_step(run, work, &m->guard, m->x, run->t0, 1, m->fault);
    if (m->status) fail(m, m->status, run->t0, m->x);
  }
  for (j = 0; j < run->intervals; ++j) {
    for (i = 0, running = 0; i < count; ++i) {
      if (group[i].state == MEMBER_RUNNING) start_interval(run, work, &group[i], j);
      running += group[i].state == MEMBER_RUNNING;
    }
    if (!running) break;
#if HAS_LANES
    if (lanes) pack_interval(run, group, count, &pack);
    if (lanes && pack.direct) lanes_interval(run, work, group, count, &pack);
    else
#endif
      for (s = 0; s < run->substeps; ++s)
        group_step(run, work, group, count, s, lanes ? &pack : NULL);
    for (i = 0; i < count; ++i) {
      member_t* m = &group[i];
      if (m->state != MEMBER_RUNNING) continue;
      if (m->out->u_end) memcpy(m->out->u_end + j * NU, m->u_next, sizeof(double) * NU);
      m->elapsed += m->frozen.stretch * (double)m->frozen.units;
      m->nominal += m->frozen.units;
      m->intervals = j + 1;
    }
  }
  for (i = 0; i < count; ++i)
    if (group[i].state != MEMBER_FAILED) finish(run, work, &group[i]);
}
