/* linkedftc: the closed-loop time loop around the CasADi-generated step lf_step.
 *
 * Runs n steps from state x (updated in place), step i at time (i0 + i) * dt, per-step
 * inputs U[i * n_u ...].  Writes a log row every log_every steps (counted from step 0 of
 * the whole run), records (step, new law) at each switch, and stops at the first step
 * whose state the step function flags (status 2, 3: the geometric stops of closed_loop.py)
 * or whose new state, or the row it logs, is not finite (status 1).  The non-finite test is
 * here, in C, because CasADi simplifies its symbolic forms (s - s != 0) to a constant.  A
 * stopped step is neither logged nor committed: x and the rows end at the last finite state.
 * Returns the number of steps done.
 */
#include <stdlib.h>
#include <string.h>

#ifndef casadi_real
#define casadi_real double
#endif
#ifndef casadi_int
#define casadi_int long long int
#endif

int lf_step(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);
int lf_step_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);
casadi_int lf_step_n_out(void);

/* 1 when every v[0..n) is finite: no exponent field all ones (inf, NaN).  Integer tests, so
 * that the loop vectorises without -ffast-math (a floating-point reduction would not). */
static int all_finite(const double* v, long n) {
  const unsigned long long exp_mask = 0x7ff0000000000000ULL;
  unsigned long long bad = 0, u;
  long k;
  for (k = 0; k < n; ++k) { memcpy(&u, v + k, sizeof u); bad |= (u & exp_mask) == exp_mask; }
  return bad == 0;
}

long lf_run(double* x, long n_x, const double* P, const double* U, long n_u, long n, long i0, double dt,
            long log_every, double* logs, long n_log, long* n_logs, long* events, long max_events,
            long* n_events, int* status) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  lf_step_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = malloc(sizeof(casadi_real*) * (sz_arg > 4 ? sz_arg : 4));
  casadi_real** res = malloc(sizeof(casadi_real*) * (sz_res > 3 ? sz_res : 3));
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  double* x_next = malloc(sizeof(double) * n_x);
  double* row = malloc(sizeof(double) * n_log);
  double flags[2], t;
  long i;
  *status = 0;
  for (i = 0; i < n; ++i) {
    long step = i0 + i;
    t = (double)step * dt;
    arg[0] = x; arg[1] = P; arg[2] = &t; arg[3] = U + i * n_u;
    res[0] = x_next; res[1] = row; res[2] = flags;
    lf_step(arg, res, iw, w, 0);
    if (flags[0] != 0) { *status = (int)flags[0]; break; }
    if (!all_finite(x_next, n_x)) { *status = 1; break; }
    if (step % log_every == 0) {
      if (!all_finite(row, n_log)) { *status = 1; break; }
      memcpy(logs + (*n_logs) * n_log, row, sizeof(double) * n_log); ++*n_logs;
    }
    if (flags[1] != 0 && *n_events < max_events) {
      events[2 * *n_events] = step; events[2 * *n_events + 1] = (long)x_next[n_x - 2]; ++*n_events;
    }
    memcpy(x, x_next, sizeof(double) * n_x);
  }
  free(arg); free(res); free(iw); free(w); free(x_next); free(row);
  return i;
}
