/*
 * The MTC force law, activation dynamics and isometric equilibrium in C (see hill_model.h).
 *
 * Every function mirrors its namesake in hillmj/kernels.py, expression by expression, so that both
 * round alike: keep the two in step when either changes (the equality tests will tell).
 */
#include "hill_model.h"

#include <math.h>
#include <string.h>

void hm_derive(const double* p, hm_derived* dv) {
  double l_opt = p[HM_L_OPT];
  dv->l_pee0 = p[HM_L_PEE0_REL] * l_opt;
  dv->pee_span = l_opt * (1.0 + p[HM_DW_DES] - p[HM_L_PEE0_REL]);
  dv->l_nll = (1.0 + p[HM_DU_NLL]) * p[HM_L_SEE0];
  dv->see_toe = p[HM_DU_NLL] * p[HM_L_SEE0];
  dv->nu_see = p[HM_DU_NLL] / p[HM_DU_L];
  dv->see_lin = p[HM_DU_L] * p[HM_L_SEE0];
  dv->d_se_max = p[HM_D_SE] * p[HM_F_MAX] * p[HM_A_REL0] / (l_opt * p[HM_B_REL0]);
  dv->f_pee_max = p[HM_F_MAX] * p[HM_F_PEE];
  dv->a_rel_4 = p[HM_A_REL0] * 0.25;
  dv->one_r_se = 1.0 - p[HM_R_SE];
  dv->pow_des = hm_power_kind(p[HM_NU_DES]);
  dv->pow_asc = hm_power_kind(p[HM_NU_ASC]);
  dv->pow_pee = hm_power_kind(p[HM_NU_PEE]);
  dv->pow_see = hm_power_kind(dv->nu_see);
  dv->eccentric = p[HM_ECC_FLAG] > 0.5;
  /* the SEE strain at F_SEE = F_max: Eq 7.11 inverted, in its linear or its non-linear part */
  double f = p[HM_F_MAX] / p[HM_DF_SEE0];
  double strain = f >= 1.0 ? p[HM_DU_NLL] + (f - 1.0) * p[HM_DU_L] : p[HM_DU_NLL] * pow(f, p[HM_DU_L] / p[HM_DU_NLL]);
  dv->l_see_rigid = p[HM_L_SEE0] * (1.0 + strain);
}

void hm_force_law(double l_ce, double l_mtc, double v_mtc, double q, const double* p, hm_forces* out) {
  hm_derived dv;
  hm_derive(p, &dv);
  hm_force_law_inline(l_ce / p[HM_L_OPT], l_ce, l_mtc, v_mtc, q, p, &dv, out);
}

int hm_pairable(const hm_derived* d0, const hm_derived* d1) {
  return d0->pow_des == d1->pow_des && d0->pow_asc == d1->pow_asc && d0->pow_pee == d1->pow_pee &&
         d0->pow_see == d1->pow_see;
}

void hm_pack_pair(const double* p0, const hm_derived* d0, const double* p1, const hm_derived* d1, hm_pair* out) {
  memset(out, 0, sizeof(*out));
  for (int k = 0; k <= HM_N_MTC; k++) out->p[k] = (hm_v2){p0[k], p1[k]};
  hm_derived_v2* dv = &out->dv;
#define HM_LANES(field) dv->field = (hm_v2){d0->field, d1->field}
  HM_LANES(l_pee0);
  HM_LANES(pee_span);
  HM_LANES(l_nll);
  HM_LANES(see_toe);
  HM_LANES(nu_see);
  HM_LANES(see_lin);
  HM_LANES(d_se_max);
  HM_LANES(f_pee_max);
  HM_LANES(a_rel_4);
  HM_LANES(one_r_se);
#undef HM_LANES
  out->pw = (hm_powers){d0->pow_des, d0->pow_asc, d0->pow_pee, d0->pow_see};
  dv->eccentric = (hm_m2){d0->eccentric ? -1 : 0, d1->eccentric ? -1 : 0};
}

void hm_force_law_rigid(double l_mtc, double v_mtc, double q, const double* p, hm_forces* out, double* df_dv) {
  hm_derived dv;
  hm_derive(p, &dv);
  double l_ce = l_mtc - dv.l_see_rigid;
  hm_force_law_rigid_inline(l_ce / p[HM_L_OPT], l_ce, v_mtc, q, p, &dv, out, df_dv);
}

double hm_rho(double l_rel, const double* a) { return hm_rho_inline(l_rel, a); }

void hm_act_derive(int kind, const double* a, hm_act_derived* ad) {
  double q0 = a[HM_Q0];
  ad->kind = kind;
  ad->one_q0 = 1.0 - q0;
  if (kind == HM_ZAJAC) {
    ad->pow_nu = ad->pow_w = HM_POW_GENERAL;
    ad->m_q0 = ad->w_exp = ad->u_max = 0.0;
    ad->zajac_den = a[HM_TAU] * (1.0 - q0);
    return;
  }
  double nu = a[HM_NU];
  ad->pow_nu = hm_power_kind(nu);
  ad->m_q0 = a[HM_M] / (1.0 - q0);
  ad->w_exp = 1.0 + 1.0 / nu;
  ad->pow_w = hm_power_kind(ad->w_exp);
  ad->u_max = pow(1.0 - q0, 1.0 / nu);
  ad->zajac_den = 0.0;
}

double hm_activity(double state, double l_ce, double l_opt, int kind, const double* a) {
  hm_act_derived ad;
  hm_act_derive(kind, a, &ad);
  double un = kind == HM_HATZE_COMPACT ? hm_compact_power(state, a, &ad) : 0.0;
  return hm_activity_inline(state, l_ce / l_opt, un, a, &ad);
}

double hm_state_from_activity(double q, double l_ce, double l_opt, int kind, const double* a) {
  if (kind == HM_ZAJAC) return q;
  double d = q - a[HM_Q0] > 0.0 ? q - a[HM_Q0] : 0.0;
  if (kind == HM_HATZE_COMPACT) return pow(d, 1.0 / a[HM_NU]);
  /* (rho gamma)^nu = (q - q0)/(1 - q) */
  return pow(d / (1.0 - q), 1.0 / a[HM_NU]) / hm_rho(l_ce / l_opt, a);
}

double hm_activation_rate(double state, double sigma, double l_ce, double l_opt, int kind, const double* a) {
  hm_act_derived ad;
  hm_act_derive(kind, a, &ad);
  double un = kind == HM_HATZE_COMPACT ? hm_compact_power(state, a, &ad) : 0.0;
  return hm_activation_rate_inline(state, sigma, l_ce / l_opt, un, a, &ad);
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

