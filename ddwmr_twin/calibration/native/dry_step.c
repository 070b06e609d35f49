/*
 * The fit's per-sample recursion with dry friction on the two motor shafts
 * (ddwmr_twin.calibration.native_sim; the same algorithm as calibration/dry_sim.py):
 *
 *   x_{k+1} = Phi_k x_k + Gam_k w_k + GamE_k e_k,
 *
 * e_k (2 friction torques, held over the sample) chosen so that at the end of the sample each
 * shaft either turns with e_s = -tau_s sgn(omega_s) or is at rest with |e_s| <= tau_s: the 2-D
 * complementarity problem, solved by trying the previous sample's mode first, then all nine.
 * Matrices are row-major; a stride of 0 reuses one matrix for every sample.
 */

#include <math.h>

static const int kModes[9][2] = {{1, 1}, {1, -1}, {1, 0}, {-1, 1}, {-1, -1}, {-1, 0},
                                 {0, 1}, {0, -1}, {0, 0}};

/* the friction torques of mode (s0, s1) given the free speeds f and their response g;
   0 if the mode is not consistent */
static int try_mode(int s0, int s1, const double f[2], const double g[2][2],
                    const double tau[2], double e[2]) {
  e[0] = -tau[0] * s0;
  e[1] = -tau[1] * s1;
  if (s0 == 0 && s1 == 0) {
    double det = g[0][0] * g[1][1] - g[0][1] * g[1][0];
    if (det == 0.0) return 0;
    e[0] = -(g[1][1] * f[0] - g[0][1] * f[1]) / det;
    e[1] = -(-g[1][0] * f[0] + g[0][0] * f[1]) / det;
  } else if (s0 == 0) {
    e[0] = -(f[0] + g[0][1] * e[1]) / g[0][0];
  } else if (s1 == 0) {
    e[1] = -(f[1] + g[1][0] * e[0]) / g[1][1];
  }
  const int s[2] = {s0, s1};
  for (int k = 0; k < 2; k++) {
    if (s[k] == 0) {
      if (fabs(e[k]) > tau[k] * (1.0 + 1e-9)) return 0;
    } else {
      double w = f[k] + g[k][0] * e[0] + g[k][1] * e[1];
      if (w * s[k] < 0.0) return 0;
    }
  }
  return 1;
}

int ddwmr_dry_sim(int nsteps, int n, int m, const double* phi, long phi_stride,
                  const double* gam, long gam_stride, const double* game, long game_stride,
                  const double* w, int r0, int r1, double tau0, double tau1, double* x) {
  const double tau[2] = {tau0, tau1};
  const int rows[2] = {r0, r1};
  int mode[2] = {0, 0};
  double xf[64];
  if (n > 64) return -1;
  for (int k = 0; k < nsteps; k++) {
    const double* p = phi + k * phi_stride;
    const double* gm = gam + k * gam_stride;
    const double* ge = game + k * game_stride;
    const double* xk = x + (long)k * n;
    const double* wk = w + (long)k * m;
    double* xn = x + (long)(k + 1) * n;
    for (int i = 0; i < n; i++) {
      double acc = 0.0;
      for (int j = 0; j < n; j++) acc += p[i * n + j] * xk[j];
      for (int j = 0; j < m; j++) acc += gm[i * m + j] * wk[j];
      xf[i] = acc;
    }
    double f[2] = {xf[r0], xf[r1]};
    double g[2][2] = {{ge[r0 * 2], ge[r0 * 2 + 1]}, {ge[r1 * 2], ge[r1 * 2 + 1]}};
    double e[2] = {0.0, 0.0};
    int found = try_mode(mode[0], mode[1], f, g, tau, e);
    for (int q = 0; q < 9 && !found; q++) {
      if (try_mode(kModes[q][0], kModes[q][1], f, g, tau, e)) {
        mode[0] = kModes[q][0];
        mode[1] = kModes[q][1];
        found = 1;
      }
    }
    if (!found) {                       /* on the edge of two modes (rounding): hold both */
      mode[0] = 0;
      mode[1] = 0;
      try_mode(0, 0, f, g, tau, e);
    }
    for (int i = 0; i < n; i++) xn[i] = xf[i] + ge[i * 2] * e[0] + ge[i * 2 + 1] * e[1];
    for (int s = 0; s < 2; s++) {
      if (mode[s] == 0) xn[rows[s]] = 0.0;
    }
  }
  return 0;
}
