/* linkedftc: software in the loop.  The exported controller (linkedftc_controller.h), compiled
 * as its own library, against the exported plant (linkedftc_plant.h), the loop of a run:
 * at step k (time k dt) the controller samples when k is a multiple of n_s, measuring
 * y = z + noise_k; the plant advances one step with the held torques and the true gains of
 * step k.  Both with their lfc_default_params / lfp_default_params: the scenario's values.
 *
 *   sil INPUTS OUTPUT STEPS LOG_EVERY
 *
 * INPUTS (doubles, native byte order): z(0)[LFP_N_Z], then per step noise[LFC_N_Y],
 * sigma[LFP_N_U] and, when the file is that long, stuck[LFP_N_U].  OUTPUT: every LOG_EVERY
 * steps the row t, z[LFP_N_Z] (at the step's start), tau[LFP_N_U] (applied), the active law
 * (1-based), out[LFC_N_OUT], the columns of a run's trajectory.  Exit 0, 2 for bad arguments. */
#include <stdio.h>
#include <stdlib.h>

#include "linkedftc_controller.h"
#include "linkedftc_plant.h"

int main(int argc, char **argv) {
  static lfc_state c;
  static lfp_state plant;
  lfc_params cp;
  lfp_params pp;
  double z0[LFP_N_Z], y[LFC_N_Y], u[LFC_N_U], tau[LFP_N_U], sigma[LFP_N_U], stuck[LFP_N_U], out[LFC_N_OUT];
  double t, row_law;
  long k, steps, log_every, n_s, n_cols, size;
  int i, law = 1, stuck_cols;
  FILE *in, *res;
  if (argc != 5) {
    fprintf(stderr, "usage: sil INPUTS OUTPUT STEPS LOG_EVERY\n");
    return 2;
  }
  steps = atol(argv[3]);
  log_every = atol(argv[4]);
  in = fopen(argv[1], "rb");
  res = fopen(argv[2], "wb");
  if (!in || !res || steps < 1 || log_every < 1) {
    fprintf(stderr, "sil: cannot open the files, or bad STEPS / LOG_EVERY\n");
    return 2;
  }
  fseek(in, 0, SEEK_END);
  size = ftell(in) / (long)sizeof(double) - LFP_N_Z;
  fseek(in, 0, SEEK_SET);
  n_cols = size / steps;
  stuck_cols = n_cols == LFC_N_Y + 2 * LFP_N_U;
  if (size != steps * n_cols || (n_cols != LFC_N_Y + LFP_N_U && !stuck_cols)) {
    fprintf(stderr, "sil: INPUTS holds %ld values after z(0), not STEPS rows\n", size);
    return 2;
  }
  lfc_default_params(&cp);
  lfp_default_params(&pp);
  if (fread(z0, sizeof(double), LFP_N_Z, in) != LFP_N_Z || lfc_init(&c, &cp) || lfp_init(&plant, &pp, z0)) {
    fprintf(stderr, "sil: cannot start\n");
    return 2;
  }
  n_s = (long)cp.sampling.n_s;
  for (i = 0; i < LFP_N_U; ++i) stuck[i] = 0;
  for (k = 0; k < steps; ++k) {
    t = (double)k * cp.sampling.dt;
    if (fread(y, sizeof(double), LFC_N_Y, in) != LFC_N_Y || fread(sigma, sizeof(double), LFP_N_U, in) != LFP_N_U
        || (stuck_cols && fread(stuck, sizeof(double), LFP_N_U, in) != LFP_N_U)) {
      fprintf(stderr, "sil: INPUTS ended early\n");
      return 2;
    }
    if (k % n_s == 0) {
      for (i = 0; i < LFC_N_Y; ++i) y[i] = plant.z[i] + y[i]; /* the measurement: the state plus noise */
      lfc_step(&c, t, y, u, &law);
    }
    if (k % log_every == 0) {
      fwrite(&t, sizeof(double), 1, res);
      fwrite(plant.z, sizeof(double), LFP_N_Z, res);
    }
    lfp_step(&plant, u, sigma, stuck, tau);
    if (k % log_every == 0) {
      row_law = law;
      lfc_outputs(&c, out);
      fwrite(tau, sizeof(double), LFP_N_U, res);
      fwrite(&row_law, sizeof(double), 1, res);
      fwrite(out, sizeof(double), LFC_N_OUT, res);
    }
  }
  fclose(in);
  return fclose(res) != 0;
}
