/*
 * The four-element muscle-tendon complex (MTC) in C: force law (thesis Eqs 7.3-7.13, Haeufle et al.
 * 2014), Zajac and Hatze activation dynamics (Eq 2.2/3.1, 3.2-3.5) and the isometric equilibrium
 * (Eq 2.13).
 *
 * This is the second implementation of the model's equations; the first is hillmj/kernels.py
 * (numba). It exists so that the MuJoCo engine plugin hillmj.muscle (hill_muscle.c) runs without
 * Python. It mirrors kernels.py operation by operation (the same branch decisions, root formulas
 * and power shortcuts), so the two agree to rounding; tests/test_mujoco_plugin.py holds them to
 * 1e-12 relative on the Haeufle MATLAB reference grids and on random states. Keep it that way in
 * the force law: near the pole of the force-velocity hyperbola (v_CE -> b_rel l_CE,opt) one ulp
 * of difference anywhere upstream of v_CE grows to about 1e-8 in F_CE on some of those random states, so a
 * reordered expression or a reciprocal instead of a quotient breaks the equality. The one
 * departure is the compact Hatze rate's w^(1 + 1/nu) at nu = 3, w cbrt(w) with the plugin's own
 * hm_cbrt instead of pow (a few ulp, outside the force law).
 *
 * Parameter arrays use the packed layout of hillmj.kernels.pack: p[HM_N_MTC + 1] are the 19 MTC
 * parameters in hillmj.params.MTC_PARAMETER_NAMES order plus the eccentric-branch flag; a[HM_N_ACT]
 * holds q0 and then tau, beta (Zajac) or l_rho, rho_c, m, nu (Hatze). SI units: m, s, N.
 */
#ifndef HILLMJ_HILL_MODEL_H_
#define HILLMJ_HILL_MODEL_H_

#include <math.h>
#include <stdint.h>
#include <string.h>

/* the evaluation's helpers are inlined into one function even where that function grows large:
 * the plugin compiles them with constant power kinds (hill_muscle.c, cb_act_dot) */
#define HM_INLINE static inline __attribute__((always_inline))

/* MTC parameter indices (hillmj.params.MTC_PARAMETER_NAMES order) */
enum {
  HM_L_SEE0 = 0, HM_DU_NLL, HM_DF_SEE0, HM_DU_L,
  HM_F_PEE, HM_L_PEE0_REL, HM_NU_PEE,
  HM_DW_ASC, HM_DW_DES, HM_NU_ASC, HM_NU_DES, HM_F_MAX, HM_L_OPT,
  HM_A_REL0, HM_B_REL0,
  HM_D_SE, HM_R_SE,
  HM_S_E, HM_F_E,
  HM_N_MTC,                 /* 19 */
  HM_ECC_FLAG = HM_N_MTC    /* p[19]: 1 = eccentric branch on, 0 = concentric hyperbola for all v */
};

/* activation kinds and parameter indices */
enum { HM_ZAJAC = 0, HM_HATZE_COMPACT = 1, HM_HATZE_GAMMA = 2 };
enum { HM_Q0 = 0, HM_TAU = 1, HM_BETA = 2 };
enum { HM_L_RHO = 1, HM_RHO_C = 2, HM_M = 3, HM_NU = 4 };
enum { HM_N_ACT = 5 };

/* branch of the force law */
enum { HM_CONCENTRIC = 0, HM_ECCENTRIC = 1, HM_NO_REAL_ROOT = 2 };

typedef struct {
  double f_mtc;   /* F_MTC = F_SEE + F_SDE [N] */
  double v_ce;    /* dl_CE/dt [m/s] */
  double f_see;   /* [N] */
  double f_pee;   /* [N] */
  double f_isom;  /* [-] */
  double f_ce;    /* [N] */
  double f_sde;   /* [N] */
  int branch;     /* HM_CONCENTRIC, HM_ECCENTRIC or HM_NO_REAL_ROOT (v_CE := 0) */
} hm_forces;

/* The cube root of x, for x^(4/3) = x cbrt(x) in the compact Hatze rate (w^(1 + 1/nu) with the
 * presets' nu = 3), where libm's pow costs about 125 instructions and its cbrt is no faster.
 *
 * Written for this plugin (not taken from a libm): x = 2^e m with m in [1, 2) read off the bits and
 * e = 3k + j, j in {0, 1, 2}, so cbrt(x) = 2^k cbrt(M) with M = 2^j m (exact). A polynomial gives
 * r ~ M^(-1/3): the degree-6 interpolant of m^(-1/3) at the 7 Chebyshev nodes of [1, 2], in
 * powers of m - 1.5 (relative error <= 1.1e-6; tests/test_mujoco_plugin.py re-derives the
 * coefficients), times 2^(-j/3). Then c = M r^2 ~ cbrt(M) and, with h = 1 - c r (= 1 - M r^3 up to
 * rounding), cbrt(M) = c (1 - h)^(-2/3) = c (1 + 2h/3 + 5h^2/9 + ...): |h| < 3.4e-6, so the
 * truncated series errs by < (40/81) |h|^3 < 2e-17, and the rounding of c and of c r enters
 * the result damped by 1/3 and 2/3. No division, no table but 2^(-1/3) and 2^(-2/3).
 * Tested against libm's cbrt and cbrtl (tests/test_mujoco_plugin.py states the bounds).
 * x <= 0, subnormal, infinite or NaN x go to libm (the plugin never asks for those). */
HM_INLINE double hm_cbrt(double x) {
  if (!(x >= 0x1p-1022 && x <= 0x1.fffffffffffffp+1023)) return cbrt(x);
  uint64_t bits;
  memcpy(&bits, &x, sizeof bits);
  int e = (int)(bits >> 52) - 1023;  /* x > 0: no sign bit */
  uint64_t mbits = (bits & 0x000fffffffffffffULL) | 0x3ff0000000000000ULL;
  double m;
  memcpy(&m, &mbits, sizeof m);
  int k = (e + 3069) / 3 - 1023;  /* floor(e / 3): e + 3069 > 0 */
  int j = e - 3 * k;
  static const double two_minus_j_third[3] = {1.0, 0.79370052598409979, 0.6299605249474366};
  double t = m - 1.5;
  double t2 = t * t;
  double p = (0.87358046473629891 + -0.19413940970302526 * t) +
             t2 * ((0.086285938220020938 + -0.044408136375042637 * t) +
                   t2 * ((0.024652299555233344 + -0.016902168224330029 * t) + t2 * 0.010066718649569128));
  double r = p * two_minus_j_third[j];
  double big_m = m * (double)(1 << j);
  double c = (big_m * r) * r;
  double h = 1.0 - c * r;
  c = c + c * (h * (2.0 / 3.0 + (5.0 / 9.0) * h));
  uint64_t sbits = (uint64_t)(k + 1023) << 52;  /* 2^k, |k| <= 341 */
  double scale;
  memcpy(&scale, &sbits, sizeof scale);
  return c * scale;
}

/* how power(x, e) computes x^e: the multiplications kernels.power uses for the presets' exponents,
 * decided once per parameter set instead of per call (hm_power_kind); and x cbrt(x) for 4/3, the
 * exponent 1 + 1/nu of the compact Hatze rate at nu = 3, where kernels.py calls pow (the results
 * differ by a few ulp, see hm_cbrt) */
enum { HM_POW_3 = 0, HM_POW_4, HM_POW_2_5, HM_POW_2, HM_POW_1_5, HM_POW_4_3, HM_POW_GENERAL };

static inline int hm_power_kind(double e) {
  if (e == 3.0) return HM_POW_3;
  if (e == 4.0) return HM_POW_4;
  if (fabs(e - 2.5) <= 1e-14) return HM_POW_2_5;
  if (e == 2.0) return HM_POW_2;
  if (fabs(e - 1.5) <= 1e-14) return HM_POW_1_5;
  if (fabs(e - 4.0 / 3.0) <= 1e-14) return HM_POW_4_3;
  return HM_POW_GENERAL;
}

/* x^e for x >= 0 (kernels.power) with kind = hm_power_kind(e), for T = double (hm_power) and for
 * two lanes (hm_power_v2, below: e per lane, one kind for both), with the square root, cube root
 * and pow of T */
#define HM_DEFINE_POWER(NAME, T, SQRT, CBRT, POW)  \
  HM_INLINE T NAME(T x, T e, int kind) {          \
    switch (kind) {                               \
      case HM_POW_3: return x * x * x;            \
      case HM_POW_4: {                            \
        T y = x * x;                              \
        return y * y;                             \
      }                                           \
      case HM_POW_2_5: return x * x * SQRT(x);    \
      case HM_POW_2: return x * x;                \
      case HM_POW_1_5: return x * SQRT(x);        \
      case HM_POW_4_3: return x * CBRT(x);        \
      default: return POW(x, e);                  \
    }                                             \
  }

HM_DEFINE_POWER(hm_power, double, sqrt, hm_cbrt, pow)

/* the parameter-only subexpressions of the force law, computed once per parameter set with the
 * same operations as hm_force_law would (so the results are bit-identical) */
typedef struct {
  double l_pee0;      /* L_PEE,0 l_CE,opt [m] */
  double pee_span;    /* l_CE,opt (1 + dW_des - L_PEE,0) [m] */
  double l_nll;       /* (1 + dU_nll) l_SEE,0 [m] */
  double see_toe;     /* dU_nll l_SEE,0 [m] */
  double nu_see;      /* dU_nll / dU_l */
  double see_lin;     /* dU_l l_SEE,0 [m] */
  double d_se_max;    /* D_SE F_max a_rel,0 / (l_CE,opt b_rel,0) [N s/m] */
  double f_pee_max;   /* F_max F_PEE [N] */
  double a_rel_4;     /* a_rel,0 / 4 (as a_rel,0 0.25) */
  double one_r_se;    /* 1 - R_SE */
  int pow_des, pow_asc, pow_pee, pow_see;  /* hm_power_kind of nu_des, nu_asc, nu_PEE, nu_SEE */
  int eccentric;      /* p[HM_ECC_FLAG] > 0.5 */
  double l_see_rigid; /* l_SEE at F_SEE = F_max, l_SEE,0 (1 + strain): a rigid tendon's length [m] */
} hm_derived;

void hm_derive(const double* p, hm_derived* dv);

/* the force law at one state (l_CE, l_MTC [m], v_MTC [m/s], activity q) */
void hm_force_law(double l_ce, double l_mtc, double v_mtc, double q, const double* p, hm_forces* out);

/* root of c2 v^2 + c1 v + c0 = 0 with the sign of the square root given by plus; the form
 * 2 c0/(-c1 -/+ sqrt) where it avoids cancellation (kernels._quadratic_root). Returns 0 for a
 * negative discriminant (then *v = 0). */
HM_INLINE int hm_quadratic_root(double c2, double c1, double c0, int plus, double* v) {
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

/* q F_isom is floored in b_rel,e = b_rel (1 - F_e) / (S_e (1 + a_rel/(q F_isom))) because F_isom
 * underflows towards zero at very short l_CE (kernels.QF_ECC_MIN) */
#define HM_QF_ECC_MIN 1e-12

/* The parts of the force law whose arithmetic is the same for one state (T = double, parameters p
 * and dv of one muscle) and for two at once (T = hm_v2, below, with the two muscles' parameters
 * lane-packed: hm_pair; GCC's vector types take the same operators, a double constant broadcast
 * to both lanes). One text defines both versions, so the scalar law and the two-lane law perform
 * the same operations in the same order and cannot drift apart. DV is the derived quantities'
 * type, hm_derived or hm_derived_v2. */
#define HM_DEFINE_LAW_PARTS(SUFFIX, T, DV)                                                                  \
  /* the eccentric Hill constants (Eq 7.8, 7.9 with S_e, F_e) from the concentric a_rel, b_rel */          \
  HM_INLINE void hm_eccentric_constants##SUFFIX(T a_rel, T b_rel, T qf, T qf_e, const T* p, T* a, T* b) {  \
    *b = b_rel * (1.0 - p[HM_F_E]) / (p[HM_S_E] * (1.0 + a_rel / qf_e));                                   \
    *a = -p[HM_F_E] * qf;                                                                                   \
  }                                                                                                         \
  /* c2 v^2 + c1 v + c0 = 0: the force balance of CE, PEE, SEE and SDE for v_CE (Eq 2.11/7.13) with     \
   * the Hill constants (a, b); fpn = F_PEE / F_max */                                                      \
  HM_INLINE void hm_balance##SUFFIX(T a, T b, T qf, T fpn, T f_see, T f_pee, T v_mtc, const T* p,          \
                                    const DV* dv, T* c2, T* c1, T* c0) {                                    \
    T l_opt = p[HM_L_OPT], f_max = p[HM_F_MAX], d_se_max = dv->d_se_max;                                  \
    T r_se = p[HM_R_SE], one_r_se = dv->one_r_se;                                                          \
    T d0 = l_opt * b * d_se_max * (r_se + one_r_se * (qf + fpn));                                          \
    *c2 = d_se_max * (r_se - (a - fpn) * one_r_se);                                                        \
    *c1 = -(*c2 * v_mtc + d0 + f_see - f_pee + f_max * a);                                                 \
    *c0 = d0 * v_mtc + l_opt * b * (f_see - f_pee - f_max * qf);                                           \
  }                                                                                                         \
  /* F_CE (Eq 7.5) and F_SDE (Eq 7.12) at v_CE = v with the branch's Hill constants (a, b) */             \
  HM_INLINE void hm_ce_sde##SUFFIX(T a, T b, T qf, T f_pee, T v, T v_mtc, const T* p, const DV* dv,       \
                                   T* f_ce, T* f_sde) {                                                     \
    T l_opt = p[HM_L_OPT], f_max = p[HM_F_MAX], d_se_max = dv->d_se_max;                                  \
    T r_se = p[HM_R_SE], one_r_se = dv->one_r_se;                                                          \
    *f_ce = f_max * ((qf + a) / (1.0 - v / (b * l_opt)) - a);                                              \
    *f_sde = d_se_max * (one_r_se * (*f_ce + f_pee) / f_max + r_se) * (v_mtc - v);                         \
  }

HM_DEFINE_LAW_PARTS(, double, hm_derived)

/* the force law's results into *out (hm_forces, or hm_forces_v2 for two lanes), with the MTC's
 * force F_MTC = F_SEE + F_SDE (Eq 7.3) */
#define HM_STORE_RESULTS(out, v, f_see, f_pee, f_isom, f_ce, f_sde, branch_value) \
  do {                                                                            \
    (out)->f_mtc = (f_see) + (f_sde);                                             \
    (out)->v_ce = (v);                                                            \
    (out)->f_see = (f_see);                                                       \
    (out)->f_pee = (f_pee);                                                       \
    (out)->f_isom = (f_isom);                                                     \
    (out)->f_ce = (f_ce);                                                         \
    (out)->f_sde = (f_sde);                                                       \
    (out)->branch = (branch_value);                                               \
  } while (0)

/* F_isom (Eq 7.4) at l_rel = l_CE / l_CE,opt; *desc: whether the descending limb applies */
HM_INLINE double hm_isometric_force(double l_rel, double l_ce, const double* p, const hm_derived* dv, int* desc) {
  double x = l_rel - 1.0;
  *desc = l_ce >= p[HM_L_OPT];
  return *desc ? exp(-hm_power(fabs(x / p[HM_DW_DES]), p[HM_NU_DES], dv->pow_des))
               : exp(-hm_power(fabs(x / p[HM_DW_ASC]), p[HM_NU_ASC], dv->pow_asc));
}

/* F_PEE, Eq 7.10 */
HM_INLINE double hm_pee_force(double l_ce, const double* p, const hm_derived* dv) {
  if (!(l_ce >= dv->l_pee0)) return 0.0;
  double r = (l_ce - dv->l_pee0) / dv->pee_span;
  return dv->f_pee_max * hm_power(r, p[HM_NU_PEE], dv->pow_pee);
}

/* the concentric Hill constants a_rel, b_rel (Eq 7.8, 7.9) */
HM_INLINE void hm_hill_constants(double q, double f_isom, int desc, const double* p, const hm_derived* dv,
                                 double* a_rel, double* b_rel) {
  *a_rel = dv->a_rel_4 * (1.0 + 3.0 * q);
  if (desc) *a_rel *= f_isom;
  *b_rel = p[HM_B_REL0] * (3.0 + 4.0 * q) / 7.0;
}

/* The force law with the parameter-only subexpressions precomputed by hm_derive and l_rel =
 * l_CE / l_CE,opt computed by the caller (the plugin shares it with the activation). Inline, so the
 * plugin's evaluation compiles into one function; hm_force_law is this with dv derived per call. */
HM_INLINE void hm_force_law_inline(double l_rel, double l_ce, double l_mtc, double v_mtc, double q,
                                       const double* p, const hm_derived* dv, hm_forces* out) {
  double f_max = p[HM_F_MAX];

  /* F_isom, Eq 7.4; PEE, Eq 7.10 */
  int desc;
  double f_isom = hm_isometric_force(l_rel, l_ce, p, dv, &desc);
  double f_pee = hm_pee_force(l_ce, p, dv);

  /* SEE, Eq 7.11 with argument l_SEE = l_MTC - l_CE */
  double l_see = l_mtc - l_ce;
  double l_see0 = p[HM_L_SEE0];
  double f_see;
  if (l_see <= l_see0) {
    f_see = 0.0;
  } else if (l_see < dv->l_nll) {
    f_see = p[HM_DF_SEE0] * hm_power((l_see - l_see0) / dv->see_toe, dv->nu_see, dv->pow_see);
  } else {
    f_see = p[HM_DF_SEE0] * (1.0 + (l_see - dv->l_nll) / dv->see_lin);
  }

  /* Hill constants, Eq 7.8, 7.9 */
  double a_rel, b_rel;
  hm_hill_constants(q, f_isom, desc, p, dv, &a_rel, &b_rel);
  double qf = q * f_isom;

  double fpn = f_pee / f_max;

  /* CE velocity from the quadratic force balance (Eq 2.11/7.13), concentric (-sqrt) root */
  double a = a_rel, b = b_rel, c2, c1, c0, v;
  hm_balance(a, b, qf, fpn, f_see, f_pee, v_mtc, p, dv, &c2, &c1, &c0);
  int ok = hm_quadratic_root(c2, c1, c0, 0, &v);
  int branch = ok ? HM_CONCENTRIC : HM_NO_REAL_ROOT;
  if (v > 0.0 && dv->eccentric) {
    /* eccentric Hill constants and re-solve with the physical +sqrt root (never "the root
     * nearest 0") */
    double qf_e = qf > HM_QF_ECC_MIN ? qf : HM_QF_ECC_MIN;
    hm_eccentric_constants(a_rel, b_rel, qf, qf_e, p, &a, &b);
    hm_balance(a, b, qf, fpn, f_see, f_pee, v_mtc, p, dv, &c2, &c1, &c0);
    ok = hm_quadratic_root(c2, c1, c0, 1, &v);
    branch = ok ? HM_ECCENTRIC : HM_NO_REAL_ROOT;
  }

  /* CE force with the branch's Hill constants (Eq 7.5), SDE (Eq 7.12), MTC (Eq 7.3) */
  double f_ce, f_sde;
  hm_ce_sde(a, b, qf, f_pee, v, v_mtc, p, dv, &f_ce, &f_sde);
  HM_STORE_RESULTS(out, v, f_see, f_pee, f_isom, f_ce, f_sde, branch);
}

/* The force law of the rigid-tendon form (hillmj.kernels.rigid_force_law): the SEE held at its
 * length at F_max, l_SEE = dv->l_see_rigid, so l_CE = l_MTC - l_SEE (computed by the caller, with
 * l_rel = l_CE / l_CE,opt) and v_CE = v_MTC; the SDE, in parallel with a tendon that does not
 * stretch, carries no force, and the force balance (Eq 7.3) is solved by the explicit F_CE(v_CE) of
 * Eq 7.5: F_MTC = F_CE(l_CE, v_MTC, q) + F_PEE(l_CE), the concentric hyperbola for v < 0 and the
 * eccentric one for v >= 0 (the configuration requires the eccentric branch: the concentric
 * hyperbola's pole at v = b_rel l_CE,opt lies in reach of v_MTC). A path that shortens faster than
 * the CE can (v_MTC below -b_rel l_CE,opt q F_isom / a_rel, where Eq 7.5 turns negative) leaves an
 * elastic tendon slack; the rigid form gives F_CE = 0 there, as the slack tendon would carry.
 * branch: HM_CONCENTRIC or HM_ECCENTRIC. *df_dv: dF_MTC/dv_MTC [N s/m], the slope of the branch's
 * hyperbola (0 where F_CE = 0): the damping the MTC puts on what it moves. */
HM_INLINE void hm_force_law_rigid_inline(double l_rel, double l_ce, double v_mtc, double q, const double* p,
                                         const hm_derived* dv, hm_forces* out, double* df_dv) {
  int desc;
  double f_isom = hm_isometric_force(l_rel, l_ce, p, dv, &desc);
  double f_pee = hm_pee_force(l_ce, p, dv);
  double a_rel, b_rel;
  hm_hill_constants(q, f_isom, desc, p, dv, &a_rel, &b_rel);
  double qf = q * f_isom;
  double a = a_rel, b = b_rel;
  int ecc = v_mtc >= 0.0 && dv->eccentric;
  if (ecc) {
    double qf_e = qf > HM_QF_ECC_MIN ? qf : HM_QF_ECC_MIN;
    hm_eccentric_constants(a_rel, b_rel, qf, qf_e, p, &a, &b);
  }
  double f_ce, f_sde;
  hm_ce_sde(a, b, qf, f_pee, v_mtc, v_mtc, p, dv, &f_ce, &f_sde);
  /* d/dv of F_max ((qf + a) / (1 - v / (b l_CE,opt)) - a) */
  double bl = b * p[HM_L_OPT], den = 1.0 - v_mtc / bl;
  *df_dv = f_ce > 0.0 ? p[HM_F_MAX] * (qf + a) / (bl * den * den) : 0.0;
  if (f_ce < 0.0) f_ce = 0.0;
  double f_see = f_ce + f_pee;  /* the rigid tendon carries the whole force; f_sde = 0 (v_SEE = 0) */
  f_sde = 0.0;
  HM_STORE_RESULTS(out, v_mtc, f_see, f_pee, f_isom, f_ce, f_sde, ecc ? HM_ECCENTRIC : HM_CONCENTRIC);
}

/* the rigid-tendon force law at one state (l_MTC [m], v_MTC [m/s], activity q) and its dF_MTC/dv_MTC */
void hm_force_law_rigid(double l_mtc, double v_mtc, double q, const double* p, hm_forces* out, double* df_dv);

/* ------------------------------------------------------------------------------------------ */
/* The force law for two states at once (two actuators of one instance), for the plugin's bank of
 * muscles. The evaluation is a chain of dependent divisions, square roots and an exp; one state
 * at a time, the CPU waits on it. With both states in the two lanes of a vector every operation
 * is the scalar one per lane (IEEE add, mul, div and sqrt round alike in vector and scalar
 * form), branches become selections between both sides computed as in hm_force_law_inline, and
 * exp, pow and hm_cbrt stay scalar calls per lane: the results are bit-identical to two calls of
 * hm_force_law_inline (tests/test_mujoco_plugin.py checks it on the MATLAB grids and on random
 * states of both branches, for equal and for different parameters per lane), at about the cost
 * of one. Each lane has its own parameters (hm_pair, packed once per pair of actuators); what the
 * lanes must share is the power kinds (hm_pairable), since a kind selects code, not numbers. */
typedef double hm_v2 __attribute__((vector_size(16)));
typedef long long hm_m2 __attribute__((vector_size(16)));  /* lane masks: all ones or zero */

HM_INLINE hm_v2 hm_v2_select(hm_m2 mask, hm_v2 yes, hm_v2 no) {
  return (hm_v2)(((hm_m2)yes & mask) | ((hm_m2)no & ~mask));
}

HM_INLINE hm_v2 hm_v2_sqrt(hm_v2 x) {
#if defined(__SSE2__)
  return (hm_v2)__builtin_ia32_sqrtpd(x);
#else
  return (hm_v2){sqrt(x[0]), sqrt(x[1])};
#endif
}

HM_INLINE hm_v2 hm_v2_fabs(hm_v2 x) {
  return (hm_v2)((hm_m2)x & (hm_m2){0x7fffffffffffffffLL, 0x7fffffffffffffffLL});
}

/* hm_derived's numbers of two parameter sets, one per lane (see hm_derived) */
typedef struct {
  hm_v2 l_pee0, pee_span, l_nll, see_toe, nu_see, see_lin, d_se_max, f_pee_max, a_rel_4, one_r_se;
  hm_m2 eccentric;  /* per lane: all ones where the eccentric branch is on */
} hm_derived_v2;

/* hm_derived's power kinds, one for both lanes (hm_pairable); apart from the numbers, so that a
 * caller can give constants (the plugin's compiled variants) without copying a pair */
typedef struct {
  int des, asc, pee, see;
} hm_powers;

/* the parameters of two muscles for hm_force_law_x2, lane k holding muscle k's */
typedef struct {
  hm_v2 p[HM_N_MTC + 1];
  hm_derived_v2 dv;
  hm_powers pw;
} hm_pair;

/* whether two parameter sets can share a two-lane evaluation: the same power kinds */
int hm_pairable(const hm_derived* d0, const hm_derived* d1);

/* the pair of two parameter sets (p, dv) for hm_force_law_x2; hm_pairable(d0, d1) must hold */
void hm_pack_pair(const double* p0, const hm_derived* d0, const double* p1, const hm_derived* d1, hm_pair* out);

HM_DEFINE_LAW_PARTS(_v2, hm_v2, hm_derived_v2)

/* hm_power per lane for x >= 0 (the same products; libm and hm_cbrt per lane) */
HM_INLINE hm_v2 hm_cbrt_v2(hm_v2 x) { return (hm_v2){hm_cbrt(x[0]), hm_cbrt(x[1])}; }
HM_INLINE hm_v2 hm_pow_v2(hm_v2 x, hm_v2 e) { return (hm_v2){pow(x[0], e[0]), pow(x[1], e[1])}; }
HM_DEFINE_POWER(hm_power_v2, hm_v2, hm_v2_sqrt, hm_cbrt_v2, hm_pow_v2)

/* hm_quadratic_root per lane: the same formula per lane, chosen by the sign of c1; v = 0 where
 * the discriminant is negative (*real is then 0) */
HM_INLINE hm_v2 hm_quadratic_root_v2(hm_v2 c2, hm_v2 c1, hm_v2 c0, int plus, hm_m2* real) {
  hm_v2 disc = c1 * c1 - 4.0 * c2 * c0;
  hm_v2 zero = {0.0, 0.0};
  *real = ~(disc < 0.0);  /* as hm_quadratic_root: a NaN discriminant gives a NaN root */
  hm_v2 s = hm_v2_sqrt(hm_v2_select(*real, disc, zero));
  hm_m2 stable = plus ? c1 > 0.0 : c1 < 0.0;  /* where 2 c0 / (-c1 -/+ s) avoids cancellation */
  hm_v2 num = hm_v2_select(stable, 2.0 * c0, plus ? -c1 + s : -c1 - s);
  hm_v2 den = hm_v2_select(stable, plus ? -c1 - s : -c1 + s, 2.0 * c2);
  return hm_v2_select(*real, num / den, zero);
}

/* hm_forces of two states, one per lane; branch holds HM_CONCENTRIC, HM_ECCENTRIC or HM_NO_REAL_ROOT */
typedef struct {
  hm_v2 f_mtc, v_ce, f_see, f_pee, f_isom, f_ce, f_sde;
  hm_m2 branch;
} hm_forces_v2;

/* lane k of a two-lane result */
HM_INLINE void hm_forces_lane(const hm_forces_v2* f, int k, hm_forces* out) {
  out->f_mtc = f->f_mtc[k];
  out->v_ce = f->v_ce[k];
  out->f_see = f->f_see[k];
  out->f_pee = f->f_pee[k];
  out->f_isom = f->f_isom[k];
  out->f_ce = f->f_ce[k];
  out->f_sde = f->f_sde[k];
  out->branch = (int)f->branch[k];
}

/* hm_force_law_inline for the states of lanes 0 and 1 (arguments as there, one per lane, and the
 * pair's parameters p = hm_pair.p, dv = hm_pair.dv, pw = hm_pair.pw); a caller that reads only some
 * of the results (the plugin: F_MTC, v_CE, branch) lets the compiler drop the others */
HM_INLINE void hm_force_law_x2(hm_v2 l_rel, hm_v2 l_ce, hm_v2 l_mtc, hm_v2 v_mtc, hm_v2 q, const hm_v2* p,
                               const hm_derived_v2* dv, hm_powers pw, hm_forces_v2* out) {
  hm_v2 l_opt = p[HM_L_OPT];
  hm_v2 f_max = p[HM_F_MAX];
  hm_v2 zero = {0.0, 0.0};

  /* F_isom, Eq 7.4: the descending or ascending limb's width and exponent per lane */
  hm_v2 x = l_rel - 1.0;
  hm_m2 desc = l_ce >= l_opt;
  hm_v2 y = hm_v2_fabs(x / hm_v2_select(desc, p[HM_DW_DES], p[HM_DW_ASC]));
  hm_v2 z = hm_v2_select(desc, hm_power_v2(y, p[HM_NU_DES], pw.des), hm_power_v2(y, p[HM_NU_ASC], pw.asc));
  hm_v2 f_isom = {exp(-z[0]), exp(-z[1])};

  /* PEE, Eq 7.10 (r >= 0 where it is used; clamped so the other lane computes no NaN) */
  hm_m2 pee_on = l_ce >= dv->l_pee0;
  hm_v2 r = hm_v2_select(pee_on, (l_ce - dv->l_pee0) / dv->pee_span, zero);
  hm_v2 f_pee = hm_v2_select(pee_on, dv->f_pee_max * hm_power_v2(r, p[HM_NU_PEE], pw.pee), zero);

  /* SEE, Eq 7.11: slack, nonlinear toe or linear, per lane */
  hm_v2 l_see = l_mtc - l_ce;
  hm_v2 l_see0 = p[HM_L_SEE0];
  hm_m2 taut = ~(l_see <= l_see0);
  hm_m2 toe = l_see < dv->l_nll;
  hm_v2 t = hm_v2_select(taut, (l_see - l_see0) / dv->see_toe, zero);
  hm_v2 f_toe = p[HM_DF_SEE0] * hm_power_v2(t, dv->nu_see, pw.see);
  hm_v2 f_lin = p[HM_DF_SEE0] * (1.0 + (l_see - dv->l_nll) / dv->see_lin);
  hm_v2 f_see = hm_v2_select(taut, hm_v2_select(toe, f_toe, f_lin), zero);

  /* Hill constants, Eq 7.8, 7.9 */
  hm_v2 a_rel = dv->a_rel_4 * (1.0 + 3.0 * q);
  a_rel = hm_v2_select(desc, a_rel * f_isom, a_rel);
  hm_v2 b_rel = p[HM_B_REL0] * (3.0 + 4.0 * q) / 7.0;
  hm_v2 qf = q * f_isom;

  hm_v2 fpn = f_pee / f_max;

  /* CE velocity, concentric (-sqrt) root */
  hm_v2 a = a_rel, b = b_rel, c2, c1, c0;
  hm_balance_v2(a, b, qf, fpn, f_see, f_pee, v_mtc, p, dv, &c2, &c1, &c0);
  hm_m2 real;
  hm_v2 v = hm_quadratic_root_v2(c2, c1, c0, 0, &real);
  /* eccentric where v > 0 in the lanes whose muscle has the branch */
  hm_m2 ecc = (v > 0.0) & dv->eccentric;
  if (ecc[0] | ecc[1]) {
    /* eccentric constants and the +sqrt root, taken in those lanes */
    hm_v2 qf_e = hm_v2_select(qf > HM_QF_ECC_MIN, qf, (hm_v2){HM_QF_ECC_MIN, HM_QF_ECC_MIN});
    hm_v2 a_e, b_e, c2_e, c1_e, c0_e;
    hm_eccentric_constants_v2(a_rel, b_rel, qf, qf_e, p, &a_e, &b_e);
    hm_balance_v2(a_e, b_e, qf, fpn, f_see, f_pee, v_mtc, p, dv, &c2_e, &c1_e, &c0_e);
    hm_m2 real_e;
    hm_v2 v_e = hm_quadratic_root_v2(c2_e, c1_e, c0_e, 1, &real_e);
    a = hm_v2_select(ecc, a_e, a);
    b = hm_v2_select(ecc, b_e, b);
    v = hm_v2_select(ecc, v_e, v);
    real = (ecc & real_e) | (~ecc & real);
  }

  /* CE force (Eq 7.5), SDE (Eq 7.12), MTC (Eq 7.3) */
  hm_v2 f_ce, f_sde;
  hm_ce_sde_v2(a, b, qf, f_pee, v, v_mtc, p, dv, &f_ce, &f_sde);
  /* the branch per lane; HM_CONCENTRIC = 0 where neither mask is set */
  HM_STORE_RESULTS(out, v, f_see, f_pee, f_isom, f_ce, f_sde, (~real & HM_NO_REAL_ROOT) | (real & ecc & HM_ECCENTRIC));
}

/* Hatze's length dependency rho(l_rel) (Eq 3.4) */
double hm_rho(double l_rel, const double* a);

/* the parameter-only subexpressions of the activation dynamics, computed once per parameter set
 * (hm_act_derive) with the same operations as hm_activity and hm_activation_rate would */
typedef struct {
  int kind;
  int pow_nu;         /* hm_power_kind(nu) */
  int pow_w;          /* hm_power_kind(w_exp) */
  double one_q0;      /* 1 - q0 */
  double m_q0;        /* m / (1 - q0) [1/s] */
  double w_exp;       /* 1 + 1/nu */
  double u_max;       /* (1 - q0)^(1/nu): u at q = 1 */
  double zajac_den;   /* tau (1 - q0) [s] */
} hm_act_derived;

void hm_act_derive(int kind, const double* a, hm_act_derived* ad);

HM_INLINE double hm_rho_inline(double l_rel, const double* a) {
  return a[HM_RHO_C] * l_rel * (a[HM_L_RHO] - 1.0) / (a[HM_L_RHO] - l_rel);
}

/* u^nu of the compact Hatze form (0 for u <= 0): q - q0 before the bound, shared by the activity
 * and the rate */
HM_INLINE double hm_compact_power(double state, const double* a, const hm_act_derived* ad) {
  return state > 0.0 ? hm_power(state, a[HM_NU], ad->pow_nu) : 0.0;
}

/* activity q at l_rel = l_CE / l_CE,opt; un = hm_compact_power(state) for the compact form */
HM_INLINE double hm_activity_inline(double state, double l_rel, double un, const double* a,
                                        const hm_act_derived* ad) {
  if (ad->kind == HM_ZAJAC) return state;
  /* u^nu <= 1 - q0: q = 1 is the bound an integrator may overshoot (see hm_activation_rate); the
   * plugin's state check (hill_muscle.c, state_code) relies on this min keeping q in [q0, 1] */
  if (ad->kind == HM_HATZE_COMPACT) return a[HM_Q0] + (un < ad->one_q0 ? un : ad->one_q0);
  double rg = state > 0.0 ? pow(hm_rho_inline(l_rel, a) * state, a[HM_NU]) : 0.0;
  return (a[HM_Q0] + rg) / (1.0 + rg);
}

/* the activation rate at l_rel; un = hm_compact_power(state) for the compact form */
HM_INLINE double hm_activation_rate_inline(double state, double sigma, double l_rel, double un, const double* a,
                                               const hm_act_derived* ad) {
  if (ad->kind == HM_ZAJAC) {
    double q0 = a[HM_Q0], beta = a[HM_BETA];
    double d = state - q0;
    return (sigma * ad->one_q0 - sigma * (1.0 - beta) * d - beta * d) / ad->zajac_den;
  }
  if (ad->kind == HM_HATZE_GAMMA) return a[HM_M] * (sigma - state);
  /* compact Hatze ODE (Eq 3.5) in u = (q - q0)^(1/nu), Lipschitz at u = 0 (kernels.activation_rate) */
  double u = state > 0.0 ? state : 0.0;
  double w = ad->one_q0 - un;
  /* Beyond q = 1 (u^nu > 1 - q0), where only a step of a fixed-step integrator can take u (RK4 at
   * 1 ms under sigma 0 -> 1 does), the ODE has no meaning and, in u, would push u further out;
   * relax u back to the bound at rate m instead, continuous with the zero rate at the bound */
  if (!(w > 0.0)) return -a[HM_M] * (u - ad->u_max);
  return ad->m_q0 * (sigma * hm_rho_inline(l_rel, a) * hm_power(w, ad->w_exp, ad->pow_w) - w * u);
}

/* activity q from the integrated activation variable (q, u = (q-q0)^(1/nu) or gamma) */
double hm_activity(double state, double l_ce, double l_opt, int kind, const double* a);

/* the activation variable that gives activity q (inverse of hm_activity) */
double hm_state_from_activity(double q, double l_ce, double l_opt, int kind, const double* a);

/* time derivative of the activation variable at stimulation sigma */
double hm_activation_rate(double state, double sigma, double l_ce, double l_opt, int kind, const double* a);

/* steady activation at constant sigma: the activation variable and q* (Eq 2.3, 2.6) */
void hm_steady_activation(double sigma, double l_ce, double l_opt, int kind, const double* a,
                          double* state, double* q);

/* Phi(l_CE) = F_SEE - F_PEE - F_max q* F_isom (Eq 2.13) at l_MTC and constant sigma */
double hm_equilibrium_residual(double l_ce, double l_mtc, double sigma, const double* p, int kind,
                               const double* a);

/* The stable isometric equilibrium at l_MTC and sigma, as hillmj.find_equilibrium finds it (Phi
 * sampled on (0, l_MTC - l_SEE,0], each sign change refined by Brent's method); with several stable
 * roots the lowest. Returns 0 and writes l_CE, the activation variable and q*, or -1 if Phi has no
 * root there (l_MTC <= l_SEE,0, or Phi <= 0 already at the shortest CE). */
int hm_equilibrium(double l_mtc, double sigma, const double* p, int kind, const double* a,
                   double* l_ce, double* state, double* q);

/* what hm_rest_state found */
enum { HM_REST_TAUT = 0, HM_REST_SLACK = 1 };

/* The state a muscle starts from at l_MTC and constant sigma: the isometric equilibrium
 * (hm_equilibrium, HM_REST_TAUT) or, where none exists because the tendon cannot be stretched, the
 * slack rest state (HM_REST_SLACK): l_CE = min(l_PEE,0, l_MTC) with the steady activation at
 * sigma. Returns -1 only for a non-positive or non-finite l_MTC. */
int hm_rest_state(double l_mtc, double sigma, const double* p, int kind, const double* a, double* l_ce,
                  double* state, double* q);

#endif  /* HILLMJ_HILL_MODEL_H_ */
