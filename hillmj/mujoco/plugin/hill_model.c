/*
 * The MTC force law, activation dynamics and isometric equilibrium in C (see hill_model.h).
 *
 * Every function mirrors its namesake in hillmj/kernels.py, expression by expression, so that both
 * round alike: keep the two in step when either changes (the equality tests will tell).
 */
#include "hill_model.h"

#include <math.h>

/* q F_isom is floored in b_rel,e = b_rel (1 - F_e) / (S_e (1 + a_rel/(q F_isom))) because F_isom
 * underflows towards zero at very short l_CE (kernels.QF_ECC_MIN) */
static const double QF_ECC_MIN = 1e-12;

/* x^e for x >= 0, with multiplications for the exponents the presets use (kernels.power) */
static inline double power(double x, double e) {
  if (e == 3.0) return x * x * x;
  if (e == 4.0) {
    double y = x * x;
    return y * y;
  }
  if (fabs(e - 2.5) <= 1e-14) return x * x * sqrt(x);
  if (e == 2.0) return x * x;
  if (fabs(e - 1.5) <= 1e-14) return x * sqrt(x);
  return pow(x, e);
}

/* root of c2 v^2 + c1 v + c0 = 0 with the sign of the square root given by plus; the form
 * 2 c0/(-c1 -/+ sqrt) where it avoids cancellation (kernels._quadratic_root). Returns 0 for a
 * negative discriminant (then *v = 0). */
static int quadratic_root(double c2, double c1, double c0, int plus, double* v) {
  double disc = c1 * c1 - 4.0 * c2 * c0;
  if (disc < 0.0) {
    *v = 0.0;
    return 0;
  }
  double s = sqrt(disc);
  if (plus) {
    *v = c1 > 0.0 ? 2.0 * c0 / (-c1 - s) : (-c1 + s) / (2.0 * c2);
  } else {
    *v = c1 < 0.0 ? 2.0 * c0 / (-c1 + s) : (-c1 - s) / (2.0 * c2);
  }
  return 1;
}

void hm_derive(const double* p, hm_derived* dv) {
  double l_opt = p[HM_L_OPT];
  dv->l_pee0 = p[HM_L_PEE0_REL] * l_opt;
  dv->pee_span = l_opt * (1.0 + p[HM_DW_DES] - p[HM_L_PEE0_REL]);
  dv->l_nll = (1.0 + p[HM_DU_NLL]) * p[HM_L_SEE0];
  dv->see_toe = p[HM_DU_NLL] * p[HM_L_SEE0];
  dv->nu_see = p[HM_DU_NLL] / p[HM_DU_L];
  dv->see_lin = p[HM_DU_L] * p[HM_L_SEE0];
  dv->d_se_max = p[HM_D_SE] * p[HM_F_MAX] * p[HM_A_REL0] / (l_opt * p[HM_B_REL0]);
}

void hm_force_law(double l_ce, double l_mtc, double v_mtc, double q, const double* p, hm_forces* out) {
  hm_derived dv;
  hm_derive(p, &dv);
  hm_force_law_derived(l_ce, l_mtc, v_mtc, q, p, &dv, out);
}

void hm_force_law_derived(double l_ce, double l_mtc, double v_mtc, double q, const double* p, const hm_derived* dv,
                          hm_forces* out) {
  double l_opt = p[HM_L_OPT];
  double f_max = p[HM_F_MAX];

  /* F_isom, Eq 7.4 */
  double x = l_ce / l_opt - 1.0;
  int desc = l_ce >= l_opt;
  double f_isom = desc ? exp(-power(fabs(x / p[HM_DW_DES]), p[HM_NU_DES]))
                       : exp(-power(fabs(x / p[HM_DW_ASC]), p[HM_NU_ASC]));

  /* PEE, Eq 7.10 */
  double f_pee = 0.0;
  if (l_ce >= dv->l_pee0) {
    double r = (l_ce - dv->l_pee0) / dv->pee_span;
    f_pee = f_max * p[HM_F_PEE] * power(r, p[HM_NU_PEE]);
  }

  /* SEE, Eq 7.11 with argument l_SEE = l_MTC - l_CE */
  double l_see = l_mtc - l_ce;
  double l_see0 = p[HM_L_SEE0];
  double f_see;
  if (l_see <= l_see0) {
    f_see = 0.0;
  } else if (l_see < dv->l_nll) {
    f_see = p[HM_DF_SEE0] * power((l_see - l_see0) / dv->see_toe, dv->nu_see);
  } else {
    f_see = p[HM_DF_SEE0] * (1.0 + (l_see - dv->l_nll) / dv->see_lin);
  }

  /* Hill constants, Eq 7.8, 7.9 */
  double a_rel = p[HM_A_REL0] * 0.25 * (1.0 + 3.0 * q);
  if (desc) a_rel *= f_isom;
  double b_rel = p[HM_B_REL0] * (3.0 + 4.0 * q) / 7.0;
  double qf = q * f_isom;

  double d_se_max = dv->d_se_max;
  double r_se = p[HM_R_SE];
  double fpn = f_pee / f_max;

  /* CE velocity from the quadratic force balance (Eq 2.11/7.13), concentric (-sqrt) root */
  double a = a_rel, b = b_rel;
  double d0 = l_opt * b * d_se_max * (r_se + (1.0 - r_se) * (qf + fpn));
  double c2 = d_se_max * (r_se - (a - fpn) * (1.0 - r_se));
  double c1 = -(c2 * v_mtc + d0 + f_see - f_pee + f_max * a);
  double c0 = d0 * v_mtc + l_opt * b * (f_see - f_pee - f_max * qf);
  double v;
  int ok = quadratic_root(c2, c1, c0, 0, &v);
  int branch = ok ? HM_CONCENTRIC : HM_NO_REAL_ROOT;
  if (v > 0.0 && p[HM_ECC_FLAG] > 0.5) {
    /* eccentric Hill constants and re-solve with the physical +sqrt root (never "the root
     * nearest 0") */
    double qf_e = qf > QF_ECC_MIN ? qf : QF_ECC_MIN;
    b = b_rel * (1.0 - p[HM_F_E]) / (p[HM_S_E] * (1.0 + a_rel / qf_e));
    a = -p[HM_F_E] * qf;
    d0 = l_opt * b * d_se_max * (r_se + (1.0 - r_se) * (qf + fpn));
    c2 = d_se_max * (r_se - (a - fpn) * (1.0 - r_se));
    c1 = -(c2 * v_mtc + d0 + f_see - f_pee + f_max * a);
    c0 = d0 * v_mtc + l_opt * b * (f_see - f_pee - f_max * qf);
    ok = quadratic_root(c2, c1, c0, 1, &v);
    branch = ok ? HM_ECCENTRIC : HM_NO_REAL_ROOT;
  }

  /* CE force with the branch's Hill constants (Eq 7.5), SDE (Eq 7.12), MTC (Eq 7.3) */
  double f_ce = f_max * ((qf + a) / (1.0 - v / (b * l_opt)) - a);
  double f_sde = d_se_max * ((1.0 - r_se) * (f_ce + f_pee) / f_max + r_se) * (v_mtc - v);
  out->f_mtc = f_see + f_sde;
  out->v_ce = v;
  out->f_see = f_see;
  out->f_pee = f_pee;
  out->f_isom = f_isom;
  out->f_ce = f_ce;
  out->f_sde = f_sde;
  out->branch = branch;
}

double hm_rho(double l_rel, const double* a) {
  return a[HM_RHO_C] * l_rel * (a[HM_L_RHO] - 1.0) / (a[HM_L_RHO] - l_rel);
}

double hm_activity(double state, double l_ce, double l_opt, int kind, const double* a) {
  if (kind == HM_ZAJAC) return state;
  if (kind == HM_HATZE_COMPACT) {
    /* u^nu <= 1 - q0: q = 1 is the bound an integrator may overshoot (see hm_activation_rate) */
    double r = state > 0.0 ? power(state, a[HM_NU]) : 0.0;
    return a[HM_Q0] + (r < 1.0 - a[HM_Q0] ? r : 1.0 - a[HM_Q0]);
  }
  double rg = state > 0.0 ? pow(hm_rho(l_ce / l_opt, a) * state, a[HM_NU]) : 0.0;
  return (a[HM_Q0] + rg) / (1.0 + rg);
}

double hm_state_from_activity(double q, double l_ce, double l_opt, int kind, const double* a) {
  if (kind == HM_ZAJAC) return q;
  double d = q - a[HM_Q0] > 0.0 ? q - a[HM_Q0] : 0.0;
  if (kind == HM_HATZE_COMPACT) return pow(d, 1.0 / a[HM_NU]);
  /* (rho gamma)^nu = (q - q0)/(1 - q) */
  return pow(d / (1.0 - q), 1.0 / a[HM_NU]) / hm_rho(l_ce / l_opt, a);
}

double hm_activation_rate(double state, double sigma, double l_ce, double l_opt, int kind, const double* a) {
  double q0 = a[HM_Q0];
  if (kind == HM_ZAJAC) {
    double tau = a[HM_TAU], beta = a[HM_BETA];
    double d = state - q0;
    return (sigma * (1.0 - q0) - sigma * (1.0 - beta) * d - beta * d) / (tau * (1.0 - q0));
  }
  if (kind == HM_HATZE_GAMMA) return a[HM_M] * (sigma - state);
  /* compact Hatze ODE (Eq 3.5) in u = (q - q0)^(1/nu), Lipschitz at u = 0 (kernels.activation_rate) */
  double nu = a[HM_NU];
  double u = state > 0.0 ? state : 0.0;
  double w = 1.0 - q0 - power(u, nu);
  /* Beyond q = 1 (u^nu > 1 - q0), where only a step of a fixed-step integrator can take u (RK4 at
   * 1 ms under sigma 0 -> 1 does), the ODE has no meaning and, in u, would push u further out;
   * relax u back to the bound at rate m instead, continuous with the zero rate at the bound */
  if (!(w > 0.0)) return -a[HM_M] * (u - pow(1.0 - q0, 1.0 / nu));
  return a[HM_M] / (1.0 - q0) * (sigma * hm_rho(l_ce / l_opt, a) * pow(w, 1.0 + 1.0 / nu) - w * u);
}

void hm_steady_activation(double sigma, double l_ce, double l_opt, int kind, const double* a,
                          double* state, double* q) {
  double q0 = a[HM_Q0];
  if (kind == HM_ZAJAC) {
    double beta = a[HM_BETA];
    *q = (sigma + beta * q0 - beta * sigma * q0) / (beta + sigma - beta * sigma);
    *state = *q;
    return;
  }
  double rs = sigma > 0.0 ? pow(hm_rho(l_ce / l_opt, a) * sigma, a[HM_NU]) : 0.0;
  *q = (q0 + rs) / (1.0 + rs);
  *state = kind == HM_HATZE_GAMMA ? sigma : pow(*q - q0, 1.0 / a[HM_NU]);
}

double hm_equilibrium_residual(double l_ce, double l_mtc, double sigma, const double* p, int kind,
                               const double* a) {
  if (kind != HM_ZAJAC && l_ce / p[HM_L_OPT] >= a[HM_L_RHO]) return -INFINITY;
  double state, q;
  hm_steady_activation(sigma, l_ce, p[HM_L_OPT], kind, a, &state, &q);
  hm_forces f;
  hm_force_law(l_ce, l_mtc, 0.0, q, p, &f);
  return f.f_see - f.f_pee - p[HM_F_MAX] * q * f.f_isom;
}

/* Brent's method for Phi(l_CE) = 0 on [lo, hi] with f_lo f_hi < 0 (kernels._brent_equilibrium) */
static double brent(double lo, double hi, double f_lo, double f_hi, double l_mtc, double sigma,
                    const double* p, int kind, const double* a, double xtol) {
  double xa = lo, xb = hi, fa = f_lo, fb = f_hi;
  double xc = xa, fc = fa;
  double d = xb - xa, e = xb - xa;
  for (int it = 0; it < 200; it++) {
    if (fb * fc > 0.0) {
      xc = xa;
      fc = fa;
      d = e = xb - xa;
    }
    if (fabs(fc) < fabs(fb)) {
      xa = xb; xb = xc; xc = xa;
      fa = fb; fb = fc; fc = fa;
    }
    double tol = 2.0 * 2.220446049250313e-16 * fabs(xb) + 0.5 * xtol;
    double m = 0.5 * (xc - xb);
    if (fabs(m) <= tol || fb == 0.0) return xb;
    if (fabs(e) >= tol && fabs(fa) > fabs(fb)) {
      double s = fb / fa, pp, qq;
      if (xa == xc) {
        pp = 2.0 * m * s;
        qq = 1.0 - s;
      } else {
        double qa = fa / fc, r = fb / fc;
        pp = s * (2.0 * m * qa * (qa - r) - (xb - xa) * (r - 1.0));
        qq = (qa - 1.0) * (r - 1.0) * (s - 1.0);
      }
      if (pp > 0.0) qq = -qq; else pp = -pp;
      double lim1 = 3.0 * m * qq - fabs(tol * qq), lim2 = fabs(e * qq);
      if (2.0 * pp < (lim1 < lim2 ? lim1 : lim2)) {
        e = d;
        d = pp / qq;
      } else {
        d = m;
        e = m;
      }
    } else {
      d = m;
      e = m;
    }
    xa = xb;
    fa = fb;
    if (fabs(d) > tol) xb += d; else xb += m > 0.0 ? tol : -tol;
    fb = hm_equilibrium_residual(xb, l_mtc, sigma, p, kind, a);
  }
  return xb;
}

/* the point i of numpy.linspace(lo, hi, n) */
static inline double grid_point(double lo, double hi, int n, int i) {
  return i == n - 1 ? hi : i * ((hi - lo) / (n - 1)) + lo;
}

/* the lowest stable root of Phi bracketed on linspace(lo, hi, n); 0 if none */
static int lowest_stable_root(double lo, double hi, int n, double l_mtc, double sigma, const double* p,
                              int kind, const double* a, double* root) {
  double x_prev = 0.0, f_prev = 0.0;
  int have_prev = 0;
  for (int i = 0; i < n; i++) {
    double x = grid_point(lo, hi, n, i);
    double f = hm_equilibrium_residual(x, l_mtc, sigma, p, kind, a);
    if (f == 0.0) continue;
    if (have_prev && (f_prev > 0.0) != (f > 0.0) && f_prev > 0.0) {
      *root = brent(x_prev, x, f_prev, f, l_mtc, sigma, p, kind, a, 1e-15);
      return 1;
    }
    x_prev = x;
    f_prev = f;
    have_prev = 1;
  }
  return 0;
}

int hm_equilibrium(double l_mtc, double sigma, const double* p, int kind, const double* a,
                   double* l_ce, double* state, double* q) {
  const int n_coarse = 129, n_scan = 4096;
  double hi = l_mtc - p[HM_L_SEE0];
  if (!(hi > 0.0)) return -1;
  double pole = kind != HM_ZAJAC ? p[HM_L_OPT] * a[HM_L_RHO] : INFINITY;
  /* q*(l_CE) is undefined at and beyond the pole of Hatze's rho(l_rel) */
  if (sigma > 0.0 && hi >= pole) hi = pole * (1.0 - 1e-9);
  double lo = hi * 1e-6;
  if (!(hm_equilibrium_residual(lo, l_mtc, sigma, p, kind, a) > 0.0)) return -1;
  /* a strictly falling Phi on the coarse grid has its one root there; otherwise scan finely */
  int monotone = 1;
  double prev = hm_equilibrium_residual(lo, l_mtc, sigma, p, kind, a);
  for (int i = 1; i < n_coarse && monotone; i++) {
    double cur = hm_equilibrium_residual(grid_point(lo, hi, n_coarse, i), l_mtc, sigma, p, kind, a);
    monotone = cur < prev;
    prev = cur;
  }
  double root;
  if (!lowest_stable_root(lo, hi, monotone ? n_coarse : n_scan, l_mtc, sigma, p, kind, a, &root)) return -1;
  *l_ce = root;
  hm_steady_activation(sigma, root, p[HM_L_OPT], kind, a, state, q);
  return 0;
}

int hm_rest_state(double l_mtc, double sigma, const double* p, int kind, const double* a, double* l_ce,
                  double* state, double* q) {
  if (hm_equilibrium(l_mtc, sigma, p, kind, a, l_ce, state, q) == 0) return HM_REST_TAUT;
  if (!(l_mtc > 0.0) || !isfinite(l_mtc)) return -1;
  /* No l_CE stretches the tendon against the CE's own force (l_MTC hardly exceeds l_SEE,0 or is
   * shorter): the slack muscle has no equilibrium, since its basic activity q0 keeps shortening
   * the CE at creep speed. An unloaded fibre rests at its slack length l_PEE,0, the longest length
   * at which it carries no passive force; it cannot be longer than the path, so l_CE is at most
   * l_MTC (the collapsed bound of the dynamics). */
  double l_pee0 = p[HM_L_PEE0_REL] * p[HM_L_OPT];
  *l_ce = l_pee0 < l_mtc ? l_pee0 : l_mtc;
  hm_steady_activation(sigma, *l_ce, p[HM_L_OPT], kind, a, state, q);
  return HM_REST_SLACK;
}

