/* linkedftc: an example program around the exported controller (see linkedftc_controller.h).
 *
 * Reads one line per sample from standard input, "t y[0] ... y[LFC_N_Y-1]" (time in s, the
 * measurement in the header's order), and writes one line per sample to standard output,
 * "t u[0] ... u[LFC_N_U-1] law" (the torques to hold until the next sample, the active law,
 * 1-based), with 17 significant digits: exactly the doubles the library returned.
 * Exit status: 0 at the end of the input, 2 for a line it cannot read or a parameter
 * out of its bound, 3 when a torque is not finite. */
#include <stdio.h>

#include "linkedftc_controller.h"

int main(void) {
  static lfc_state s; /* static: the state may be large for a stack */
  lfc_params p;
  double t, y[LFC_N_Y], u[LFC_N_U];
  int i, law, bad, status;
  lfc_default_params(&p);
  bad = lfc_init(&s, &p);
  if (bad != 0) {
    fprintf(stderr, "example: parameter %s out of its bound (%s)\n", lfc_parameter_name(bad - 1),
            lfc_parameter_bound(bad - 1));
    return 2;
  }
  while (scanf("%lf", &t) == 1) {
    for (i = 0; i < LFC_N_Y; ++i) {
      if (scanf("%lf", &y[i]) != 1) {
        fprintf(stderr, "example: a line needs t and %d measured values\n", LFC_N_Y);
        return 2;
      }
    }
    status = lfc_step(&s, t, y, u, &law);
    printf("%.17g", t);
    for (i = 0; i < LFC_N_U; ++i) printf(" %.17g", u[i]);
    printf(" %d\n", law);
    if (status < 0) {
      fprintf(stderr, "example: a torque is not finite at t = %g s\n", t);
      return 3;
    }
  }
  return 0;
}
