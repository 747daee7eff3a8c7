/* linkedftc ${version}: the plant of scenario '${scenario}' (model '${model}'): the robots (7), (50)
 * under the applied torques tau = sigma u (19), one fixed-step RK4 step per call, as in
 * `linkedftc simulate`.  Generated: do not edit; export again instead.
 * No dynamic memory, no mutable globals, nothing but <math.h>; the state is the caller's. */
#ifndef LINKEDFTC_PLANT_H
#define LINKEDFTC_PLANT_H

#ifdef __cplusplus
extern "C" {
#endif

/* State z[LFP_N_Z]: q then eta. */
${z_lines}
/* Torques u[LFP_N_U], robot 1 first (and the applied tau, the same order). */
${u_lines}
/* Wheel speeds B^T S eta, lfp_wheel_speeds(): wheel_speed[LFP_N_U]. */
${wheel_lines}
#define LFP_N_Z ${n_z}
#define LFP_N_U ${n_u}
#define LFP_N_PARAMS ${n_params}
#define LFP_N_P ${n_p}
#define LFP_SZ_W ${sz_w}
#define LFP_SZ_IW ${sz_iw}

typedef struct lfp_params {
${param_struct}} lfp_params;

typedef struct lfp_state {
  double z[LFP_N_Z];
  double p[LFP_N_P];
  double dt;
  double w[LFP_SZ_W];
  long long iw[LFP_SZ_IW];
} lfp_state;

void lfp_default_params(lfp_params *p);
/* -1 when every parameter is within its bound, else the index of the first that is not. */
int lfp_check_params(const lfp_params *p);
const char *lfp_parameter_name(int index);
const char *lfp_parameter_bound(int index);
/* 0, or 1 + the index of the first parameter out of its bound. */
int lfp_init(lfp_state *s, const lfp_params *p, const double z0[LFP_N_Z]);
/* One step dt with the commanded torques u held, sigma the true gain of each wheel (1 healthy,
 * 0 failed, in between a partial fault) and stuck the torque of each stuck motor (0 if none):
 * writes the applied torques tau (may be NULL). */
void lfp_step(lfp_state *s, const double u[LFP_N_U], const double sigma[LFP_N_U], const double stuck[LFP_N_U],
              double tau[LFP_N_U]);
/* The wheels' angular speeds at the present state. */
void lfp_wheel_speeds(lfp_state *s, double wheel_speed[LFP_N_U]);

#ifdef __cplusplus
}
#endif

#endif /* LINKEDFTC_PLANT_H */
