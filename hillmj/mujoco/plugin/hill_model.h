/*
 * The four-element muscle-tendon complex (MTC) in C: force law (thesis Eqs 7.3-7.13, Haeufle et al.
 * 2014), Zajac and Hatze activation dynamics (Eq 2.2/3.1, 3.2-3.5) and the isometric equilibrium
 * (Eq 2.13).
 *
 * This is the second implementation of the model's equations; the first is hillmj/kernels.py
 * (numba). It exists so that the MuJoCo engine plugin hillmj.muscle (hill_muscle.c) runs without
 * Python. It mirrors kernels.py operation by operation (the same branch decisions, root formulas
 * and power shortcuts), so the two agree to rounding; tests/test_mujoco_plugin.py holds them to
 * 1e-12 relative on the Haeufle MATLAB reference grids and on random states.
 *
 * Parameter arrays use the packed layout of hillmj.kernels.pack: p[HM_N_MTC + 1] are the 19 MTC
 * parameters in hillmj.params.MTC_PARAMETER_NAMES order plus the eccentric-branch flag; a[HM_N_ACT]
 * holds q0 and then tau, beta (Zajac) or l_rho, rho_c, m, nu (Hatze). SI units: m, s, N.
 */
#ifndef HILLMJ_HILL_MODEL_H_
#define HILLMJ_HILL_MODEL_H_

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
} hm_derived;

void hm_derive(const double* p, hm_derived* dv);

/* the force law at one state (l_CE, l_MTC [m], v_MTC [m/s], activity q) */
void hm_force_law(double l_ce, double l_mtc, double v_mtc, double q, const double* p, hm_forces* out);

/* the same with the parameter-only subexpressions precomputed by hm_derive */
void hm_force_law_derived(double l_ce, double l_mtc, double v_mtc, double q, const double* p, const hm_derived* dv,
                          hm_forces* out);

/* Hatze's length dependency rho(l_rel) (Eq 3.4) */
double hm_rho(double l_rel, const double* a);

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
