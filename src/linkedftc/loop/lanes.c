/* linkedftc: the lane time loop, W runs of one loop structure at once (loop/lanes.py).
 *
 * Included after the emitted lf_lane_step (which defines LF_W, vd and vl).  Every array is in
 * lane layout: element i of lane l at [i * LF_W + l].  Lane l runs steps i0 .. i0 + limit[l] - 1
 * of its own run, step i at time (i0 + i) * dt[l], inputs U[(i * n_u + j) * LF_W + l], and
 * stops exactly where loop.c stops a scalar run: at the first step the step function flags
 * (status 2, 3, ...), or whose new state, or the row it logs, is not finite (status 1).  A
 * stopped lane keeps its last committed state and logs nothing more; the other lanes go on
 * (its vector slot is still computed, and ignored).  Rows go to each lane's own buffer
 * logs[l * max_rows * n_log ...], switching events (step, new law) to events[l * max_events * 2 ...]
 * (only lanes that run are written: a lane with limit 0 needs no slot).  A lane whose status is
 * non-zero on entry does not run.  done[l]: the steps lane l committed.
 *
 * While no running lane stops or reaches its limit (nearly every step), a step is committed
 * with whole vectors: one test of every lane, the state blended in by the mask of running lanes.
 */
#include <stdlib.h>

static inline vl lf_not_finite(vd v) {
  const vl exp_mask = (vl){0} + 0x7ff0000000000000LL;
  return ((vl)v & exp_mask) == exp_mask;
}

/* The lanes that run step i (-1) or not (0), and the first step from i on at which one of them
 * reaches its limit (n when none does within the call). */
static vl lf_running(const int* status, const long* limit, long i, long n, long* until) {
  vl run = (vl){0};
  long l;
  *until = n;
  for (l = 0; l < LF_W; ++l)
    if (status[l] == 0 && i < limit[l]) {
      run[l] = -1;
      if (limit[l] < *until) *until = limit[l];
    }
  return run;
}

void lf_run_lanes(double* x, long n_x, const double* P, const double* U, long n_u, long n, long i0,
                  const double* dt, const long* limit, long log_every, double* logs, long max_rows, long n_log,
                  long* n_logs, long* events, long max_events, long* n_events, int* status, long* done) {
  double* x_next = aligned_alloc(64, sizeof(vd) * (n_x > 0 ? n_x : 1));
  double* row = aligned_alloc(64, sizeof(vd) * (n_log > 0 ? n_log : 1));
  double* flags = aligned_alloc(64, sizeof(vd) * 2);
  double tl[LF_W];
  const double* arg[4];
  double* res[3];
  long i, j, l, until;
  for (l = 0; l < LF_W; ++l) done[l] = 0;
  vl run = lf_running(status, limit, 0, n, &until);
  for (i = 0; i < n; ++i) {
    long step = i0 + i;
    int logged = step % log_every == 0, any = 0;
    if (i >= until) run = lf_running(status, limit, i, n, &until);
    for (l = 0; l < LF_W; ++l) any |= run[l] != 0;
    if (!any) break;
    for (l = 0; l < LF_W; ++l) tl[l] = (double)step * dt[l];
    arg[0] = x; arg[1] = P; arg[2] = tl; arg[3] = U + i * n_u * LF_W;
    res[0] = x_next; res[1] = row; res[2] = flags;
    lf_lane_step(arg, res);
    /* per lane: a geometric stop, a non-finite state (or logged row) */
    vl bad = (vl){0};
    for (j = 0; j < n_x; ++j) bad |= lf_not_finite(LF_LOAD(x_next + j * LF_W));
    if (logged)
      for (j = 0; j < n_log; ++j) bad |= lf_not_finite(LF_LOAD(row + j * LF_W));
    vl stop = (bad | (LF_LOAD(flags) != 0.0)) & run;
    int stops = 0;
    for (l = 0; l < LF_W; ++l) stops |= stop[l] != 0;
    for (l = 0; l < LF_W; ++l) {
      if (!run[l]) continue;
      if (stops && stop[l]) {
        status[l] = flags[l] != 0 ? (int)flags[l] : 1;
        continue;
      }
      if (logged && n_logs[l] < max_rows) {
        double* dst = logs + (l * max_rows + n_logs[l]) * n_log;
        for (j = 0; j < n_log; ++j) dst[j] = row[j * LF_W + l];
        ++n_logs[l];
      }
      if (flags[LF_W + l] != 0 && n_events[l] < max_events) {
        long* e = events + 2 * (l * max_events + n_events[l]);
        e[0] = step; e[1] = (long)x_next[(n_x - 2) * LF_W + l]; ++n_events[l];
      }
      ++done[l];
    }
    vl commit = run & ~stop;
    for (j = 0; j < n_x; ++j) {
      vl a = (vl)LF_LOAD(x + j * LF_W), b = (vl)LF_LOAD(x_next + j * LF_W);
      LF_STORE(x + j * LF_W, (vd)((b & commit) | (a & ~commit)));
    }
    if (stops) until = i + 1;  /* the running lanes change: recompute them at the next step */
  }
  free(x_next); free(row); free(flags);
}
