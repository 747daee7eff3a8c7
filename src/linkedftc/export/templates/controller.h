/* linkedftc ${version}: the multiple-model fault-tolerant controller of scenario '${scenario}'
 * (Ma, Cocquempot, El Najjar, Jiang, AMCS 2017), exported as C99 by
 * `linkedftc export controller ${scenario}`.  Generated: do not edit; export again instead.
 *
 * Model '${model}', tracking law '${law}', monitor '${monitor}', allocation: ${allocation}.
 * The bank of ${n_laws} laws (active law k = sigma(k), wheels ${wheel_list}):
${bank_lines}
 * ${sampling_text}
 *
 * Use (no dynamic memory, no mutable globals, nothing but <math.h>; the state is yours):
 *
 *   lfc_params p; lfc_state s; double u[LFC_N_U]; int law;
 *   lfc_default_params(&p);              the scenario's values; change any field
 *   if (lfc_init(&s, &p) != 0) ...       a parameter out of its bound: see lfc_check_params
 *   at every sample k = 0, 1, 2, ...     every T_s = n_s dt, at time t_k = k n_s dt:
 *     lfc_step(&s, t_k, y, u, &law);     y: the measurement; u: the torques to apply until the next sample
 *
 * The first lfc_step starts the filters at its measurement (eta_tilde_k = 0), as a run does.
 * One lfc_step evaluates every law of the bank (about 1 us on a desktop x86-64: linkedftc's `make bench`).
 */
#ifndef LINKEDFTC_CONTROLLER_H
#define LINKEDFTC_CONTROLLER_H

#ifdef __cplusplus
extern "C" {
#endif

/* Measurement y[LFC_N_Y]: the model's measured signals, q then eta, in this order. */
${y_lines}
/* Commanded torques u[LFC_N_U], robot 1 first (a failed wheel's is exactly 0). */
${u_lines}
/* What else a sample decides, lfc_outputs(): out[LFC_N_OUT], as a run logs it. */
${out_lines}
#define LFC_N_Y ${n_y}
#define LFC_N_U ${n_u}
#define LFC_N_LAWS ${n_laws}
#define LFC_N_OUT ${n_out}
#define LFC_N_PARAMS ${n_params}
#define LFC_N_P ${n_P}
#define LFC_N_BLOCK ${n_block}
#define LFC_SZ_W ${sz_w}
#define LFC_SZ_IW ${sz_iw}

/* The parameters (lfc_default_params: the scenario's values).  Each: unit, bound, meaning. */
typedef struct lfc_params {
${param_struct}} lfc_params;

/* The controller's state: the caller owns it (static, on the stack, anywhere). */
typedef struct lfc_state {
  double P[LFC_N_P];         /* the numbers of the closed loop's P input (loop/structure.py) */
  double block[LFC_N_BLOCK]; /* filters (59), monitor, law states, held outputs, delay buffers */
  double active;             /* the active law, 0-based */
  double since;              /* s since the last switch */
  double mu0;                /* the monitor's memory at the start */
  int started;               /* 0 until the first lfc_step */
  double w[LFC_SZ_W];        /* work arrays of the generated code */
  long long iw[LFC_SZ_IW];
} lfc_state;

/* The scenario's values of every parameter. */
void lfc_default_params(lfc_params *p);
/* -1 when every parameter is within its bound, else the index of the first that is not
 * (lfc_parameter_name and lfc_parameter_bound say which and why). */
int lfc_check_params(const lfc_params *p);
const char *lfc_parameter_name(int index);
const char *lfc_parameter_bound(int index);
/* Checks p (as lfc_check_params) and resets s to the start: 0, or 1 + the index of the first
 * parameter out of its bound (s is then left unusable). */
int lfc_init(lfc_state *s, const lfc_params *p);
/* One sample at time t [s] with measurement y: the torques u to hold until the next sample and
 * the active law (1-based) in *active_law (may be NULL).  Returns 1 when the law switched at
 * this sample, 0 otherwise, -1 when a torque is not finite (the state is then not to be trusted). */
int lfc_step(lfc_state *s, double t, const double y[LFC_N_Y], double u[LFC_N_U], int *active_law);
/* What the last lfc_step decided besides u, in the LFC_OUT_* order. */
void lfc_outputs(const lfc_state *s, double out[LFC_N_OUT]);
#ifdef __cplusplus
}
#endif

#endif /* LINKEDFTC_CONTROLLER_H */
