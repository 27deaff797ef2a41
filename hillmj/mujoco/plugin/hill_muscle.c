/*
 * hillmj.muscle: the four-element Hill muscle-tendon complex as a MuJoCo engine plugin.
 *
 * A Hill muscle is an actuator plugin on a tendon with two activation states:
 *
 *   <extension><plugin plugin="hillmj.muscle"/></extension>
 *   <actuator>
 *     <plugin name="soleus" plugin="hillmj.muscle" tendon="soleus" actdim="2" dyntype="user"
 *             ctrllimited="true" ctrlrange="0 1">
 *       <config key="f_max" value="30"/>
 *     </plugin>
 *   </actuator>
 *
 *   ctrl    = stimulation sigma, clipped to ctrlrange (if limited) and to [0, 1]
 *   act[0]  = the integrated activation variable: q (Zajac), u = (q - q0)^(1/nu) (Hatze, compact
 *             form) or gamma (Hatze, gamma form)
 *   act[1]  = the contractile-element length l_CE [m] (tendon = rigid: l_MTC - l_SEE(F_max), followed)
 *   act[2]  = with actdim="3" (tendon = rigid only): dF_MTC/dv_MTC [N s/m], written at each evaluation
 *             for MuJoCo's implicit integrators, which read it through an affine gain "0 0 -1"
 *   force   = -F_MTC along the tendon (the MTC pulls); l_MTC and v_MTC are the tendon's length
 *             and velocity.
 *
 * One instance may serve several actuators; the config keys are the flat parameter names of
 * hillmj.Muscle plus activation, hatze_form, eccentric, tendon, l_mtc_ref and initial_sigma
 * (docs/mujoco.md has the table), each a value for all of the instance's actuators or one word per
 * actuator (see config_values), so muscles with parameters of their own (an elastic or a rigid
 * tendon among them) can share one instance. Everything is checked when the model is compiled
 * (unknown keys by MuJoCo's compiler, values and the actuators' shape here), so a running model
 * never meets a bad parameter.
 *
 * Per mjData and instance (plugin_data) the plugin keeps the parsed parameters of each actuator, the
 * pairs of them lane-packed for the two-lane force law, and the force of the last act_dot
 * evaluation, so the force law runs once per model evaluation: MuJoCo asks for act_dot first and
 * for the force after, from the same state. Per actuator the plugin state (plugin_state,
 * HM_NSTATUS numbers) holds counters and the first invalid state met; nothing is process-global but
 * the registration, so any number of mjData can be stepped from any number of threads.
 *
 * Rest start: an actuator whose l_CE is exactly 0 - what mj_resetData and a new mjData leave - is
 * put at its isometric equilibrium at the current l_MTC and stimulation initial_sigma (default 0:
 * the passive equilibrium) before its first rates are computed, or, where a slack tendon leaves no
 * equilibrium, at the slack rest state (hm_rest_state). Any other state is used as it is,
 * including one set on purpose with mj_setState or a rollout's initial state.
 *
 * Slack tendons are normal operation: F_SEE = 0 and the CE follows the CE/PEE/SDE balance; a CE
 * as long as the whole path is carried along by it (v_CE <= v_MTC there, no force; an excess
 * over the path is taken back within one step), and one step never lengthens the CE by more
 * than the tendon's stretch (see evaluate). Counted in the
 * status (slack, collapsed, slack_starts), never an error.
 *
 * Invalid states (non-finite numbers, l_CE <= 0, l_CE at the pole of Hatze's rho, q outside
 * [0, 1], a non-finite force law result, a rest start at l_MTC <= 0) freeze the muscle (zero rates
 * and force) instead of handing NaNs to MuJoCo, and the first one is recorded.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "hill_model.h"

#define HM_EXPORT __attribute__((visibility("default")))

/* -DHM_PLUGIN_NAME='"..."' registers a build under another name, next to the shipped one in one
 * process (tests/test_mujoco_plugin.py, benchmarks/probe_plugin.py) */
#ifndef HM_PLUGIN_NAME
#define HM_PLUGIN_NAME "hillmj.muscle"
#endif
static const char PLUGIN_NAME[] = HM_PLUGIN_NAME;
static int plugin_slot = -1;  /* written once, when the library is loaded */

/* ------------------------------------------------------------------------------------------ */
/* config keys */

enum { T_MTC, T_ACT, T_ZAJAC, T_HATZE, T_EXTRA, T_WORD };
enum { C_POSITIVE, C_NONNEGATIVE, C_ABOVE_ONE, C_UNIT, C_OPEN_UNIT, C_BETA };
enum { X_L_MTC_REF, X_INITIAL_SIGMA, HM_NEXTRA };

typedef struct {
  const char* key;
  int target;         /* where the value goes: p (T_MTC), a (T_ACT/T_ZAJAC/T_HATZE), extra, or a word */
  int index;
  double value;       /* default */
  int check;
  const char* what;   /* symbol and unit, for messages and docs */
} hm_key;

/* word keys (activation, hatze_form, eccentric, tendon) come first; the rest are numbers. The defaults are
 * the piglet soleus of thesis Ch 7 with Hatze activation Lambda_start (hillmj.load_muscle()). */
static const hm_key KEYS[] = {
  {"activation", T_WORD, 0, 0, 0, "activation dynamics: hatze or zajac"},
  {"hatze_form", T_WORD, 1, 0, 0, "Hatze form: compact (Eq 3.5) or gamma (Eq 3.2-3.4)"},
  {"eccentric", T_WORD, 2, 0, 0, "eccentric force-velocity branch: true or false"},
  {"tendon", T_WORD, 3, 0, 0, "tendon: elastic (Eq 7.11) or rigid (l_SEE held at its length at F_max)"},
  {"l_see0", T_MTC, HM_L_SEE0, 0.045, C_POSITIVE, "SEE slack length l_SEE,0, m"},
  {"delta_u_nll", T_MTC, HM_DU_NLL, 0.1825, C_POSITIVE, "relative SEE toe-zone stretch dU_SEE,nll, -"},
  {"delta_f_see0", T_MTC, HM_DF_SEE0, 60.0, C_POSITIVE, "SEE force at the toe-zone end dF_SEE,0, N"},
  {"delta_u_l", T_MTC, HM_DU_L, 0.073, C_POSITIVE, "relative linear SEE stretch dU_SEE,l, -"},
  {"f_pee", T_MTC, HM_F_PEE, 1.0, C_POSITIVE, "PEE force scale F_PEE, -"},
  {"l_pee0_rel", T_MTC, HM_L_PEE0_REL, 0.9, C_POSITIVE, "PEE slack length / l_CE,opt L_PEE,0, -"},
  {"nu_pee", T_MTC, HM_NU_PEE, 2.5, C_POSITIVE, "PEE exponent nu_PEE, -"},
  {"delta_w_asc", T_MTC, HM_DW_ASC, 0.57, C_POSITIVE, "ascending width dW_asc, -"},
  {"delta_w_des", T_MTC, HM_DW_DES, 0.14, C_POSITIVE, "descending width dW_des, -"},
  {"nu_asc", T_MTC, HM_NU_ASC, 4.0, C_POSITIVE, "ascending exponent nu_asc, -"},
  {"nu_des", T_MTC, HM_NU_DES, 3.0, C_POSITIVE, "descending exponent nu_des, -"},
  {"f_max", T_MTC, HM_F_MAX, 30.0, C_POSITIVE, "maximum isometric force F_max, N"},
  {"l_ce_opt", T_MTC, HM_L_OPT, 0.015, C_POSITIVE, "optimal CE length l_CE,opt, m"},
  {"a_rel0", T_MTC, HM_A_REL0, 0.1, C_POSITIVE, "Hill constant a_rel,0, -"},
  {"b_rel0", T_MTC, HM_B_REL0, 1.0, C_POSITIVE, "Hill constant b_rel,0, 1/s"},
  {"d_se", T_MTC, HM_D_SE, 0.3, C_NONNEGATIVE, "damping scale D_SE, -"},
  {"r_se", T_MTC, HM_R_SE, 0.01, C_UNIT, "relative rest damping R_SE, -"},
  {"s_e", T_MTC, HM_S_E, 2.0, C_POSITIVE, "eccentric slope ratio S_e, -"},
  {"f_e", T_MTC, HM_F_E, 1.8, C_ABOVE_ONE, "eccentric force asymptote F_e, -"},
  {"q0", T_ACT, HM_Q0, 0.005, C_OPEN_UNIT, "basic activity q0, -"},
  {"tau", T_ZAJAC, HM_TAU, 0.025, C_POSITIVE, "Zajac activation time constant tau, s"},
  {"beta", T_ZAJAC, HM_BETA, 0.8, C_BETA, "Zajac activation-deactivation ratio beta, -"},
  {"l_rho", T_HATZE, HM_L_RHO, 2.9, C_ABOVE_ONE, "pole of Hatze's rho(l_rel) l_rho, -"},
  {"rho_c", T_HATZE, HM_RHO_C, 7.24, C_POSITIVE, "Hatze's scaled Ca2+ concentration rho_c, -"},
  {"m", T_HATZE, HM_M, 15.0, C_POSITIVE, "Hatze activation frequency constant m, 1/s"},
  {"nu", T_HATZE, HM_NU, 3.0, C_POSITIVE, "Hatze exponent nu, -"},
  {"l_mtc_ref", T_EXTRA, X_L_MTC_REF, 0.0615, C_POSITIVE, "reference MTC length l_MTC,ref, m"},
  {"initial_sigma", T_EXTRA, X_INITIAL_SIGMA, 0.0, C_UNIT, "stimulation of the rest state after a reset, -"},
};
enum { NKEYS = sizeof(KEYS) / sizeof(KEYS[0]) };
static const char* ATTRIBUTES[NKEYS];  /* KEYS[i].key, filled at registration */

typedef struct {
  double p[HM_N_MTC + 1];
  int kind;
  int rigid;          /* tendon = rigid: hm_force_law_rigid_inline, l_CE = l_MTC - l_SEE(F_max) */
  double a[HM_N_ACT];
  double extra[HM_NEXTRA];
  hm_derived dv;      /* the force law's parameter-only subexpressions */
  hm_act_derived ad;  /* the activation dynamics' */
} hm_config;

/* ------------------------------------------------------------------------------------------ */
/* plugin state per actuator: counters and the first invalid state */

enum {
  S_CODE, S_TIME, S_ACT, S_L_CE, S_L_MTC, S_V_MTC, S_SIGMA,
  S_EVALUATIONS, S_ECCENTRIC, S_NO_REAL_ROOT, S_REST_STARTS, S_BAD_CTRL,
  S_SLACK, S_COLLAPSED, S_SLACK_STARTS,
  HM_NSTATUS
};
static const char* const STATUS_FIELDS[HM_NSTATUS] = {
  "code", "time", "activation_state", "l_ce", "l_mtc", "v_mtc", "sigma",
  "evaluations", "eccentric", "no_real_root", "rest_starts", "bad_ctrl",
  "slack", "collapsed", "slack_starts",
};

enum {
  ST_OK, ST_NONFINITE_STATE, ST_CE_LENGTH, ST_HATZE_POLE, ST_ACTIVATION_RANGE, ST_NONFINITE_OUTPUT,
  ST_NO_EQUILIBRIUM, HM_NCODES
};
static const char* const STATUS_TEXT[HM_NCODES] = {
  "ok",
  "a muscle state or the MTC length/velocity is not finite",
  "the CE length is not positive",
  "l_CE/l_CE,opt reached the pole l_rho of Hatze's length dependency rho(l_rel)",
  "the activity q left [0, 1]",
  "the force law returned a non-finite force or CE velocity",
  "no rest state: the MTC length of the rest start is not positive",
};

/* tolerance on q > 1 before it counts as invalid (integration error of a stable run is far below) */
static const double Q_TOLERANCE = 1e-6;

/* ------------------------------------------------------------------------------------------ */
/* messages */

static int nactuators(const mjModel* m, int instance) {
  int n = 0;
  for (int i = 0; i < m->nactuator; i++) n += m->actuator_plugin[i] == instance;
  return n;
}

/* the id of the instance's actuator of rank `rank` (its place among the instance's actuators), or -1 */
static int actuator_of(const mjModel* m, int instance, int rank) {
  for (int i = 0; i < m->nactuator; i++) {
    if (m->actuator_plugin[i] == instance && rank-- == 0) return i;
  }
  return -1;
}

/* "hillmj.muscle instance 'name' (actuator 'a')", a the instance's actuator of rank `rank` */
static void describe_instance(const mjModel* m, int instance, int rank, char* buf, int len) {
  const char* name = mj_id2name(m, mjOBJ_PLUGIN, instance);
  int id = actuator_of(m, instance, rank);
  const char* act = id >= 0 ? mj_id2name(m, mjOBJ_ACTUATOR, id) : NULL;
  char who[128], what[160];
  if (name && name[0]) snprintf(who, sizeof(who), "instance '%s'", name);
  else snprintf(who, sizeof(who), "instance %d", instance);
  if (act && act[0]) snprintf(what, sizeof(what), " (actuator '%s')", act);
  else if (id >= 0) snprintf(what, sizeof(what), " (actuator %d)", id);
  else what[0] = '\0';
  snprintf(buf, len, "%s %s%s", PLUGIN_NAME, who, what);
}

static int vfail(char* err, int len, const mjModel* m, int instance, int rank, const char* fmt, va_list ap) {
  char head[320], body[512];
  describe_instance(m, instance, rank, head, sizeof(head));
  vsnprintf(body, sizeof(body), fmt, ap);
  snprintf(err, len, "%s: %s", head, body);
  return -1;
}

/* -1, with the message in err naming the instance and its first actuator */
static int fail(char* err, int len, const mjModel* m, int instance, const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  vfail(err, len, m, instance, 0, fmt, ap);
  va_end(ap);
  return -1;
}

/* -1, with the message in err naming the instance and its actuator of rank `rank` */
static int fail_at(char* err, int len, const mjModel* m, int instance, int rank, const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  vfail(err, len, m, instance, rank, fmt, ap);
  va_end(ap);
  return -1;
}

/* ------------------------------------------------------------------------------------------ */
/* parsing and checking */

/* Per-actuator values. A key's value is one word for all the instance's actuators or n words
 * separated by white space, one per actuator in actuator order (n: its actuators); a word "-"
 * leaves that actuator's key unset (its default; or, for a key of the other activation model,
 * nothing). So a model with one parameter set per muscle can keep all its muscles in one instance,
 * whose actuators the plugin evaluates two at a time, instead of paying MuJoCo's per-instance
 * dispatch once per muscle. Any key of KEYS may be given so. */

/* the longest word of a value (a shortest round-trip double has at most 24 characters) */
enum { HM_WORD_MAX = 63 };

static int is_space(char ch) { return ch == ' ' || ch == '\t' || ch == '\n' || ch == '\r'; }

static const char* skip_space(const char* s) {
  while (is_space(*s)) s++;
  return s;
}

static const char* skip_word(const char* s) {
  while (*s && !is_space(*s)) s++;
  return s;
}

/* An instance's config read once per key (mj_getPluginConfig walks the instance's whole config),
 * with a cursor per key at the word of the actuator being parsed: parse_config reads the
 * actuators in order and config_next moves on, so n actuators cost one pass over the config. */
typedef struct {
  int n;                  /* the instance's actuators */
  int words[NKEYS];       /* 0 (the key is absent), 1 (one value for all) or n */
  const char* at[NKEYS];  /* the current actuator's word */
} hm_values;

/* the instance's values, positioned at its first actuator; -1 with a message naming instance and
 * key for a count of words that is neither 1 nor n, or a word longer than HM_WORD_MAX */
static int config_values(const mjModel* m, int instance, hm_values* vals, char* err, int len) {
  vals->n = nactuators(m, instance);
  for (int k = 0; k < NKEYS; k++) {
    const char* v = mj_getPluginConfig(m, instance, KEYS[k].key);
    int count = 0;
    v = v ? skip_space(v) : "";
    vals->at[k] = v;
    for (const char* s = v; *s; s = skip_space(s)) {
      const char* end = skip_word(s);
      if (end - s > HM_WORD_MAX)
        return fail(err, len, m, instance, "config key '%s' has a word of %d characters ('%.24s...'): expected "
                    "words of at most %d", KEYS[k].key, (int)(end - s), s, HM_WORD_MAX);
      count++;
      s = end;
    }
    if (count > 1 && vals->n == 1)
      return fail(err, len, m, instance, "config key '%s' = '%s' has %d values, expected 1 (the instance has one "
                  "actuator)", KEYS[k].key, v, count);
    if (count > 1 && count != vals->n)
      return fail(err, len, m, instance,
                  "config key '%s' has %d values, expected 1 (for every actuator of the instance) or %d (one per "
                  "actuator, in actuator order)", KEYS[k].key, count, vals->n);
    vals->words[k] = count;
  }
  return 0;
}

/* the cursors at the next actuator's words */
static void config_next(hm_values* vals) {
  for (int k = 0; k < NKEYS; k++) {
    if (vals->words[k] > 1) vals->at[k] = skip_space(skip_word(vals->at[k]));
  }
}

/* the cursors at the words of the actuator of rank `rank` (from the first actuator's) */
static void config_seek(hm_values* vals, int rank) {
  for (int r = 0; r < rank; r++) config_next(vals);
}

/* the current actuator's value of `key` (a NUL-terminated word in buf), or NULL if it has none */
static const char* config_value(const hm_values* vals, const char* key, char buf[HM_WORD_MAX + 1]) {
  for (int k = 0; k < NKEYS; k++) {
    if (strcmp(KEYS[k].key, key)) continue;
    if (!vals->words[k]) return NULL;
    int n = (int)(skip_word(vals->at[k]) - vals->at[k]);
    memcpy(buf, vals->at[k], n);
    buf[n] = '\0';
    return strcmp(buf, "-") ? buf : NULL;
  }
  return NULL;
}

/* a whole, finite number (surrounding white space allowed) */
static int parse_number(const char* s, double* out) {
  char* end;
  double v = strtod(s, &end);
  if (end == s) return 0;
  while (*end == ' ' || *end == '\t' || *end == '\n') end++;
  if (*end || !isfinite(v)) return 0;
  *out = v;
  return 1;
}

static int word_is(const char* s, const char* word) {
  size_t n = strlen(word);
  if (strncmp(s, word, n)) return 0;
  for (s += n; *s; s++) {
    if (*s != ' ' && *s != '\t' && *s != '\n') return 0;
  }
  return 1;
}

static const char* check_text(int check) {
  switch (check) {
    case C_POSITIVE: return "a number > 0";
    case C_NONNEGATIVE: return "a number >= 0";
    case C_ABOVE_ONE: return "a number > 1";
    case C_UNIT: return "a number in [0, 1]";
    case C_OPEN_UNIT: return "a number in (0, 1)";
    default: return "a number in (0, 1]";
  }
}

static int check_ok(int check, double v) {
  switch (check) {
    case C_POSITIVE: return v > 0.0;
    case C_NONNEGATIVE: return v >= 0.0;
    case C_ABOVE_ONE: return v > 1.0;
    case C_UNIT: return v >= 0.0 && v <= 1.0;
    case C_OPEN_UNIT: return v > 0.0 && v < 1.0;
    default: return v > 0.0 && v <= 1.0;
  }
}

/* the parameters of the instance's actuator of rank `rank` from its config values (vals at its
 * words); -1 with a message naming instance, actuator and key */
static int parse_config(const mjModel* m, int instance, int rank, const hm_values* vals, hm_config* c, char* err,
                        int len) {
  memset(c, 0, sizeof(*c));
  char buf[HM_WORD_MAX + 1];
  const char* v;
  int hatze = 1;
  if ((v = config_value(vals, "activation", buf))) {
    if (word_is(v, "zajac")) hatze = 0;
    else if (!word_is(v, "hatze"))
      return fail_at(err, len, m, instance, rank,
                     "config key 'activation' = '%s' is invalid: expected 'hatze' or 'zajac'", v);
  }
  c->kind = hatze ? HM_HATZE_COMPACT : HM_ZAJAC;
  if ((v = config_value(vals, "hatze_form", buf))) {
    if (!hatze)
      return fail_at(err, len, m, instance, rank,
                     "config key 'hatze_form' = '%s' is invalid with activation = 'zajac': it is a Hatze option", v);
    if (word_is(v, "gamma")) c->kind = HM_HATZE_GAMMA;
    else if (!word_is(v, "compact"))
      return fail_at(err, len, m, instance, rank,
                     "config key 'hatze_form' = '%s' is invalid: expected 'compact' (Eq 3.5) or 'gamma' (Eq "
                     "3.2-3.4)", v);
  }
  c->p[HM_ECC_FLAG] = 1.0;
  if ((v = config_value(vals, "eccentric", buf))) {
    if (word_is(v, "false") || word_is(v, "0")) c->p[HM_ECC_FLAG] = 0.0;
    else if (!(word_is(v, "true") || word_is(v, "1")))
      return fail_at(err, len, m, instance, rank,
                     "config key 'eccentric' = '%s' is invalid: expected 'true' or 'false'", v);
  }
  if ((v = config_value(vals, "tendon", buf))) {
    if (word_is(v, "rigid")) c->rigid = 1;
    else if (!word_is(v, "elastic"))
      return fail_at(err, len, m, instance, rank,
                     "config key 'tendon' = '%s' is invalid: expected 'elastic' or 'rigid'", v);
    if (c->rigid && !(c->p[HM_ECC_FLAG] > 0.5))
      return fail_at(err, len, m, instance, rank,
                  "config key 'tendon' = 'rigid' is invalid with eccentric = 'false': a rigid tendon gives the CE "
                  "the path's velocity, which reaches the pole of the concentric hyperbola at v = b_rel l_CE,opt; "
                  "use the eccentric branch (eccentric = 'true')");
  }
  for (int k = 0; k < NKEYS; k++) {
    const hm_key* key = &KEYS[k];
    if (key->target == T_WORD) continue;
    int applies = key->target != T_ZAJAC && key->target != T_HATZE;
    applies = applies || (key->target == T_ZAJAC) == !hatze;
    double x = key->value;
    if ((v = config_value(vals, key->key, buf))) {
      if (!applies)
        return fail_at(err, len, m, instance, rank,
                       "config key '%s' = '%s' is invalid with activation = '%s': it is a parameter of %s activation",
                       key->key, v, hatze ? "hatze" : "zajac", hatze ? "Zajac" : "Hatze");
      if (!parse_number(v, &x))
        return fail_at(err, len, m, instance, rank, "config key '%s' = '%s' is invalid: expected %s (%s)",
                       key->key, v, check_text(key->check), key->what);
      if (!check_ok(key->check, x))
        return fail_at(err, len, m, instance, rank, "config key '%s' = '%s' is invalid: expected %s (%s)",
                       key->key, v, check_text(key->check), key->what);
    }
    if (!applies) continue;
    if (key->target == T_MTC) c->p[key->index] = x;
    else if (key->target == T_EXTRA) c->extra[key->index] = x;
    else c->a[key->index] = x;
  }
  if (!(c->p[HM_L_PEE0_REL] < 1.0 + c->p[HM_DW_DES]))
    return fail_at(err, len, m, instance, rank,
                   "config key 'l_pee0_rel' = %.17g is invalid: expected a value below 1 + delta_w_des = %.17g (the "
                   "PEE normalisation length l_CE,opt (1 + dW_des) must exceed the PEE slack length)",
                   c->p[HM_L_PEE0_REL], 1.0 + c->p[HM_DW_DES]);
  hm_derive(c->p, &c->dv);
  hm_act_derive(c->kind, c->a, &c->ad);
  return 0;
}

/* the actuators of the instance must have the shape of a Hill muscle */
static int check_actuators(const mjModel* m, int instance, char* err, int len) {
  int n = 0;
  for (int i = 0; i < m->nactuator; i++) {
    if (m->actuator_plugin[i] != instance) continue;
    n++;
    const char* name = mj_id2name(m, mjOBJ_ACTUATOR, i);
    char who[160];
    if (name && name[0]) snprintf(who, sizeof(who), "actuator '%s'", name);
    else snprintf(who, sizeof(who), "actuator %d", i);
    const char* shape = "a Hill muscle is <plugin plugin=\"hillmj.muscle\" tendon=\"...\" actdim=\"2\" dyntype=\"user\"/>";
    if (m->actuator_trntype[i] != mjTRN_TENDON)
      return fail(err, len, m, instance,
                  "%s acts on a transmission of type %d instead of a tendon (the MTC is a tendon: l_MTC is its "
                  "length); %s", who, m->actuator_trntype[i], shape);
    if (m->actuator_actnum[i] != 2 && m->actuator_actnum[i] != 3)
      return fail(err, len, m, instance,
                  "%s has actdim=\"%d\", expected 2 (the activation variable and l_CE; 3 for a rigid tendon with its "
                  "damping for MuJoCo's implicit integrators, see check_instance); %s", who, m->actuator_actnum[i],
                  shape);
    if (m->actuator_dyntype[i] != mjDYN_USER && m->actuator_dyntype[i] != mjDYN_NONE)
      return fail(err, len, m, instance,
                  "%s has a MuJoCo dyntype (%d) that would integrate its states itself; use dyntype=\"user\"; %s",
                  who, m->actuator_dyntype[i], shape);
    if (m->actuator_actlimited[i])
      return fail(err, len, m, instance,
                  "%s has actlimited=\"true\": MuJoCo would clamp both states, including l_CE, to actrange", who);
    if (m->actuator_ctrlnum[i] != 1 || m->actuator_outnum[i] != 1)
      return fail(err, len, m, instance, "%s has %d controls and %d force outputs, expected one of each (sigma, F)",
                  who, m->actuator_ctrlnum[i], m->actuator_outnum[i]);
    const mjtNum* gear = m->actuator_gear + 6 * m->actuator_outadr[i];
    if (gear[0] != 1 || gear[1] || gear[2] || gear[3] || gear[4] || gear[5])
      return fail(err, len, m, instance,
                  "%s has gear \"%g %g %g %g %g %g\", expected the default gear 1 (the force is -F_MTC on the tendon)",
                  who, gear[0], gear[1], gear[2], gear[3], gear[4], gear[5]);
  }
  if (!n)
    return fail(err, len, m, instance,
                "no actuator uses this instance: add <plugin plugin=\"hillmj.muscle\" instance=\"...\" tendon=\"...\" "
                "actdim=\"2\" dyntype=\"user\"/> to <actuator>");
  return 0;
}

/* A third state act[2] holds a rigid muscle's damping dF_MTC/dv_MTC [N s/m], which the plugin writes at
 * each evaluation. MuJoCo's implicit and implicitfast integrators take an actuator's velocity
 * derivative from its gain (gainprm[2] times its last state for an affine gain; a plugin actuator's
 * force is the plugin's alone), so with gain "0 0 -1" they integrate the rigid tendon's force-velocity
 * damping implicitly, as they do a native muscle's. The shape is checked here so that a third state
 * never holds a number MuJoCo would take for something else. Per actuator: i has parameters c. */
static int check_damping_state(const mjModel* m, int instance, int rank, int i, const hm_config* c, char* err,
                               int len) {
  if (m->actuator_actnum[i] != 3) return 0;
  const char* name = mj_id2name(m, mjOBJ_ACTUATOR, i);
  const mjtNum* g = m->actuator_gainprm + mjNGAIN * i;
  int gain_ok = m->actuator_gaintype[i] == mjGAIN_AFFINE && g[0] == 0 && g[1] == 0 && g[2] == -1;
  for (int k = 3; k < mjNGAIN; k++) gain_ok = gain_ok && g[k] == 0;
  if (!c->rigid)
    return fail_at(err, len, m, instance, rank,
                   "actuator '%s' has actdim=\"3\", which is for a rigid tendon (config key tendon = 'rigid'): an "
                   "elastic Hill muscle has actdim=\"2\"", name ? name : "");
  if (!gain_ok)
    return fail_at(err, len, m, instance, rank,
                   "actuator '%s' has actdim=\"3\" (a rigid tendon's damping in act[2]) but not gaintype=\"affine\" "
                   "gainprm=\"0 0 -1\", through which MuJoCo's implicit integrators read that damping",
                   name ? name : "");
  return 0;
}

/* the parameters of each of the instance's actuators into c[rank] (c = NULL: only checked); with
 * shape (the actuators are copied into m), also each actuator's third state against its tendon form
 * (check_damping_state); -1 with a message naming instance, actuator and key */
static int parse_configs(const mjModel* m, int instance, hm_config* c, int shape, char* err, int len) {
  hm_values vals;
  hm_config scratch;
  if (config_values(m, instance, &vals, err, len)) return -1;
  for (int r = 0, i = 0; r < vals.n; r++, i++, config_next(&vals)) {
    hm_config* cr = c ? &c[r] : &scratch;
    if (parse_config(m, instance, r, &vals, cr, err, len)) return -1;
    while (m->actuator_plugin[i] != instance) i++;
    if (shape && check_damping_state(m, instance, r, i, cr, err, len)) return -1;
  }
  return 0;
}

/* the actuators' shape, then each actuator's parameters into c[rank] (as parse_configs) */
static int check_instance(const mjModel* m, int instance, hm_config* c, char* err, int len) {
  if (check_actuators(m, instance, err, len)) return -1;
  return parse_configs(m, instance, c, 1, err, len);
}

/* ------------------------------------------------------------------------------------------ */
/* per-mjData instance data */

/* which compiled evaluation an instance uses (cb_act_dot) */
enum { V_GENERAL = 0, V_PIGLET_HATZE, V_PIGLET_ZAJAC, V_MUS01_HATZE, V_MUS01_ZAJAC, HM_NVARIANTS };

/* The kinds each variant has as constants (HM_CONSTANT_KINDS): the exponents of the presets
 * (hm_power_kind of nu_des, nu_asc, nu_PEE, nu_SEE) with Hatze's compact form at nu = 3 (pow_nu,
 * pow_w) or Zajac. The piglet's (3, 4, 2.5, 2.5) and mus01's (1.5, 3, 2.5, 2.5), which is also
 * every muscle hillmj convert maps. */
static const struct {
  hm_powers pw;
  int act, nu, w;
} VARIANT_KINDS[HM_NVARIANTS] = {
  [V_PIGLET_HATZE] = {{HM_POW_3, HM_POW_4, HM_POW_2_5, HM_POW_2_5}, HM_HATZE_COMPACT, HM_POW_3, HM_POW_4_3},
  [V_PIGLET_ZAJAC] = {{HM_POW_3, HM_POW_4, HM_POW_2_5, HM_POW_2_5}, HM_ZAJAC, 0, 0},
  [V_MUS01_HATZE] = {{HM_POW_1_5, HM_POW_3, HM_POW_2_5, HM_POW_2_5}, HM_HATZE_COMPACT, HM_POW_3, HM_POW_4_3},
  [V_MUS01_ZAJAC] = {{HM_POW_1_5, HM_POW_3, HM_POW_2_5, HM_POW_2_5}, HM_ZAJAC, 0, 0},
};

typedef struct {
  int variant;             /* V_*: a preset's kinds compiled in (VARIANT_KINDS), or the general evaluation */
  int n;                   /* actuators of this instance */
  int* id;                 /* their ids */
  hm_config* c;            /* their parameters */
  hm_pair* pair;           /* actuators 2k and 2k + 1 lane-packed, for the two-lane force law */
  unsigned char* paired;   /* per pair: whether its actuators share a two-lane evaluation */
  double* f_mtc;           /* F_MTC of the last act_dot evaluation, per actuator */
  unsigned char* fresh;    /* whether f_mtc belongs to the current model evaluation */
} hm_instance;

/* the variant whose constant kinds are those of c (V_GENERAL if none is) */
static int variant_of(const hm_config* c) {
  const hm_derived* dv = &c->dv;
  const hm_act_derived* ad = &c->ad;
  for (int v = V_GENERAL + 1; v < HM_NVARIANTS; v++) {
    const hm_powers* pw = &VARIANT_KINDS[v].pw;
    if (dv->pow_des == pw->des && dv->pow_asc == pw->asc && dv->pow_pee == pw->pee && dv->pow_see == pw->see &&
        ad->kind == VARIANT_KINDS[v].act &&
        (ad->kind == HM_ZAJAC || (ad->pow_nu == VARIANT_KINDS[v].nu && ad->pow_w == VARIANT_KINDS[v].w)))
      return v;
  }
  return V_GENERAL;
}

/* whether two actuators' force laws can run in the two lanes of one evaluation: the two-lane law is
 * the elastic tendon's, so a rigid actuator is evaluated alone (with its own law, evaluate) */
static int pairable(const hm_config* a, const hm_config* b) {
  return !a->rigid && !b->rigid && hm_pairable(&a->dv, &b->dv);
}

static void instance_free(hm_instance* h) {
  if (!h) return;
  free(h->id);
  free(h->c);
  free(h->pair);
  free(h->paired);
  free(h->f_mtc);
  free(h->fresh);
  free(h);
}

/* the instance's data for one mjData, its config checked (NULL with the message in err) */
static hm_instance* instance_new(const mjModel* m, int instance, char* err, int len) {
  if (check_actuators(m, instance, err, len)) return NULL;
  int n = nactuators(m, instance);
  hm_instance* h = (hm_instance*)calloc(1, sizeof(hm_instance));
  if (h) {
    h->n = n;
    h->id = (int*)calloc(n, sizeof(int));
    h->c = (hm_config*)calloc(n, sizeof(hm_config));
    h->pair = (hm_pair*)calloc(n / 2 + 1, sizeof(hm_pair));
    h->paired = (unsigned char*)calloc(n / 2 + 1, 1);
    h->f_mtc = (double*)calloc(n, sizeof(double));
    h->fresh = (unsigned char*)calloc(n, 1);
  }
  if (!h || !h->id || !h->c || !h->pair || !h->paired || !h->f_mtc || !h->fresh) {
    instance_free(h);
    snprintf(err, len, "%s: out of memory", PLUGIN_NAME);
    return NULL;
  }
  if (parse_configs(m, instance, h->c, 1, err, len)) {
    instance_free(h);
    return NULL;
  }
  for (int i = 0, k = 0; i < m->nactuator; i++) {
    if (m->actuator_plugin[i] == instance) h->id[k++] = i;
  }
  /* one variant for the instance: the constant kinds where all its actuators have them */
  h->variant = variant_of(&h->c[0]);
  for (int k = 1; k < n; k++) {
    if (variant_of(&h->c[k]) != h->variant) h->variant = V_GENERAL;
  }
  for (int k = 0; k + 1 < n; k += 2) {
    h->paired[k / 2] = pairable(&h->c[k], &h->c[k + 1]);
    if (h->paired[k / 2]) hm_pack_pair(h->c[k].p, &h->c[k].dv, h->c[k + 1].p, &h->c[k + 1].dv, &h->pair[k / 2]);
    /* a pair of two kinds cannot share a variant's constants; a pair unpaired for its tendon form
     * (rigid) keeps the variant: act_dot_all evaluates it one at a time with the variant's kinds */
    else if (!h->c[k].rigid && !h->c[k + 1].rigid) h->variant = V_GENERAL;
  }
  return h;
}

/* ------------------------------------------------------------------------------------------ */
/* evaluation */

/* sigma of actuator i: its (delayed) ctrl, clipped to ctrlrange if limited and to [0, 1] */
HM_INLINE double stimulation(const mjModel* m, const mjData* d, int i, mjtNum* status) {
  int u = m->actuator_ctrladr[i];
  mjtNum s = d->ctrl[u];
  if (m->actuator_delay[i] > 0) {
    mjtNum r;
    const mjtNum* ptr = mj_readCtrl(m, d, i, d->time, &r, m->actuator_history[2 * i + 1]);
    s = ptr ? *ptr : r;
  }
  if (!isfinite(s)) {
    /* MuJoCo warns (mjWARN_BADCTRL) and zeroes its own copy of ctrl; so do we */
    if (status) status[S_BAD_CTRL] += 1.0;
    return 0.0;
  }
  if (m->actuator_ctrllimited[u] && !(m->opt.disableflags & mjDSBL_CLAMPCTRL)) {
    const mjtNum* range = m->actuator_ctrlrange + 2 * u;
    s = s < range[0] ? range[0] : (s > range[1] ? range[1] : s);
  }
  return s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
}

/* x * 0 is 0 for a finite x and NaN otherwise: one test for several numbers */
HM_INLINE int any_nonfinite2(double x, double y) { return isnan(x * 0.0 + y * 0.0); }
HM_INLINE int any_nonfinite3(double x, double y, double z) { return isnan(x * 0.0 + y * 0.0 + z * 0.0); }

/* l_rel = l_CE / l_CE,opt; states_finite: state and l_CE are finite */
HM_INLINE int state_code(int states_finite, double state, double l_ce, double l_rel, double l_mtc, double v_mtc,
                         double q, const hm_config* c, const hm_act_derived* ad) {
  if (!states_finite || any_nonfinite2(l_mtc, v_mtc)) return ST_NONFINITE_STATE;
  if (l_ce <= 0.0) return ST_CE_LENGTH;
  if (ad->kind != HM_ZAJAC && l_rel >= c->a[HM_L_RHO]) return ST_HATZE_POLE;
  /* the compact form's q = q0 + min(u^nu, 1 - q0) of a finite u lies in [q0, 1] (q0 in (0, 1) by the
   * config check; the min is hm_activity_inline's): only u can be out of range */
  if (ad->kind == HM_HATZE_COMPACT) return state < -Q_TOLERANCE ? ST_ACTIVATION_RANGE : ST_OK;
  if (!(q >= 0.0 && q <= 1.0 + Q_TOLERANCE) || (ad->kind != HM_ZAJAC && state < -Q_TOLERANCE))
    return ST_ACTIVATION_RANGE;
  return ST_OK;
}

static void record(mjtNum* status, int code, const mjData* d, double state, double l_ce, double l_mtc,
                   double v_mtc, double sigma) {
  if (status[S_CODE] != ST_OK) return;
  status[S_CODE] = code;
  status[S_TIME] = d->time;
  status[S_ACT] = state;
  status[S_L_CE] = l_ce;
  status[S_L_MTC] = l_mtc;
  status[S_V_MTC] = v_mtc;
  status[S_SIGMA] = sigma;
}

/* One actuator's evaluation, in three steps so that the bank loop (act_dot_all) can run the force
 * law of two actuators at once in between: prepare reads the state (and does the rest start),
 * the force law runs where the state is valid, finish limits v_CE, adds the activation rate,
 * counts and writes. */
typedef struct {
  int i, adr;
  double l_mtc, v_mtc, sigma, state, l_ce, l_rel, un, q;
  double df_dv;  /* a rigid tendon's dF_MTC/dv_MTC, from its force law (0 until evaluated) */
  int code;  /* ST_OK: the force law is to be evaluated */
  int done;  /* the rest start failed: rates and force are zero, nothing else to do */
} hm_lane;

/* dv and ad are c->dv and c->ad or copies of them whose power kinds are constants (cb_act_dot) */
HM_INLINE void prepare(const mjModel* m, mjData* d, const hm_config* c, const hm_act_derived* ad, int i,
                       mjtNum* status, int rates, int rigid, hm_lane* ln) {
  int adr = m->actuator_actadr[i];
  int out = m->actuator_outadr[i];
  ln->i = i;
  ln->adr = adr;
  ln->done = 0;
  ln->df_dv = 0.0;
  ln->l_mtc = d->actuator_length[out];
  ln->v_mtc = d->actuator_velocity[out];
  ln->sigma = stimulation(m, d, i, rates ? status : NULL);
  if (rates && d->act[adr + 1] == 0.0) {
    double l_ce, state, q;
    int rest;
    if (rigid) {
      /* the rigid tendon leaves the CE no length of its own: at rest is its activation */
      l_ce = ln->l_mtc - c->dv.l_see_rigid;
      hm_steady_activation(c->extra[X_INITIAL_SIGMA], l_ce, c->p[HM_L_OPT], c->kind, c->a, &state, &q);
      rest = HM_REST_TAUT;
    } else {
      rest = hm_rest_state(ln->l_mtc, c->extra[X_INITIAL_SIGMA], c->p, c->kind, c->a, &l_ce, &state, &q);
    }
    if (rest >= 0) {
      d->act[adr] = state;
      d->act[adr + 1] = l_ce;
      status[S_REST_STARTS] += 1.0;
      if (rest == HM_REST_SLACK) status[S_SLACK_STARTS] += 1.0;
    } else {
      record(status, ST_NO_EQUILIBRIUM, d, d->act[adr], 0.0, ln->l_mtc, ln->v_mtc, ln->sigma);
      d->act_dot[adr] = d->act_dot[adr + 1] = 0.0;
      ln->done = 1;
      ln->code = ST_NO_EQUILIBRIUM;
      return;
    }
  }
  /* a rigid tendon's CE is where the path puts it; act[1] only follows it (finish) */
  double state = d->act[adr], l_ce = rigid ? ln->l_mtc - c->dv.l_see_rigid : d->act[adr + 1];
  ln->state = state;
  ln->l_ce = l_ce;
  /* l_CE / l_CE,opt for the force law, rho(l_rel) and the pole test; u^nu for q and the rate */
  ln->l_rel = l_ce / c->p[HM_L_OPT];
  ln->un = 0.0;
  ln->q = NAN;
  int finite = !any_nonfinite2(state, l_ce);
  if (finite) {
    if (ad->kind == HM_HATZE_COMPACT) ln->un = hm_compact_power(state, c->a, ad);
    ln->q = hm_activity_inline(state, ln->l_rel, ln->un, c->a, ad);
  }
  ln->code = state_code(finite, state, l_ce, ln->l_rel, ln->l_mtc, ln->v_mtc, ln->q, c, ad);
}

/* F_MTC from the force law's F_MTC, v_CE and branch (read only for a valid state); with rates,
 * writes act_dot. An invalid state is recorded and frozen: zero rates and force. */
HM_INLINE double finish(const mjModel* m, mjData* d, const hm_config* c, const hm_act_derived* ad,
                        const hm_lane* ln, double law_f_mtc, double law_v_ce, int branch, mjtNum* status,
                        int rates, int rigid) {
  if (ln->done) return 0.0;
  int code = ln->code;
  double l_ce = ln->l_ce, l_mtc = ln->l_mtc, v_mtc = ln->v_mtc;
  double f_mtc = 0.0, rate = 0.0, v_ce = 0.0;
  int collapsed = 0;
  if (code == ST_OK) {
    f_mtc = law_f_mtc;
    v_ce = law_v_ce;
    if (!rigid) {
      /* A CE as long as the whole path has a tendon of zero length: it cannot lengthen faster than
       * the path, and a path that shortens carries it along. The slack SEE and the SDE then carry
       * no force (F_SDE ~ v_MTC - v_CE = 0), so the MTC pulls with nothing; the CE's own force
       * meets the collapsed tendon, not the MTC's ends. Short of the bound a slack tendon is plain
       * force-law territory: F_SEE = 0 and v_CE from the CE/PEE/SDE balance. */
      /* A step limiter with the same argument: a tendon stretched beyond what the eccentric CE can
       * hold (F_SEE > F_e q F_max F_isom) makes v_CE grow without bound, and one explicit step
       * would throw the CE far past the path. One step may take up at most the tendon's stretch
       * (then at most the path's slack): the CE yields, it does not jump. A step that leaves the
       * CE longer than the path (the path is not linear in the step) is taken back in the next. */
      double h = m->opt.timestep;
      double gap = l_mtc - l_ce, stretch = gap - c->p[HM_L_SEE0];
      if (gap <= 0.0) {
        double v_cap = v_mtc + gap / h;
        collapsed = v_ce >= v_cap;
        if (collapsed) {
          v_ce = v_cap;
          f_mtc = 0.0;
        }
      } else {
        /* only the CE's own lengthening is limited: a path that shortens may slacken the tendon. The
         * cap is v_pos + take/h > v_pos: a CE no faster than v_pos (or than v_pos + take/(2h), a
         * margin far above rounding) is below it, and only a faster one needs the division */
        double v_pos = v_mtc > 0.0 ? v_mtc : 0.0, take = stretch > 0.0 ? stretch : gap;
        if (v_ce > v_pos && !((v_ce - v_pos) * h < 0.5 * take)) {
          double v_cap = v_pos + take / h;
          if (v_ce > v_cap) v_ce = v_cap;
        }
      }
    }
    rate = hm_activation_rate_inline(ln->state, ln->sigma, ln->l_rel, ln->un, c->a, ad);
    if (any_nonfinite3(f_mtc, v_ce, rate)) {
      code = ST_NONFINITE_OUTPUT;
      f_mtc = rate = v_ce = 0.0;
    } else if (rates && rigid) {
      status[S_EVALUATIONS] += 1.0;
      if (branch == HM_ECCENTRIC) status[S_ECCENTRIC] += 1.0;
      /* F_CE = 0 of a path faster than the CE can shorten: where an elastic tendon would go slack */
      if (!(f_mtc > 0.0)) status[S_SLACK] += 1.0;
      /* act[1] = l_CE rate: v_CE = v_MTC and what the last step left between act[1] and the path's
       * l_CE (the step moves the path with the new velocity, act[1] with the old), so that act[1]
       * is the CE length, as for an elastic tendon, instead of drifting off it */
      v_ce += (l_ce - d->act[ln->adr + 1]) / m->opt.timestep;
    } else if (rates) {
      status[S_EVALUATIONS] += 1.0;
      if (branch == HM_NO_REAL_ROOT) status[S_NO_REAL_ROOT] += 1.0;
      else if (branch == HM_ECCENTRIC) status[S_ECCENTRIC] += 1.0;
      if (l_mtc - l_ce <= c->p[HM_L_SEE0]) status[S_SLACK] += 1.0;
      if (collapsed) status[S_COLLAPSED] += 1.0;
    }
  }
  if (code != ST_OK) record(status, code, d, ln->state, l_ce, l_mtc, v_mtc, ln->sigma);
  if (rates) {
    d->act_dot[ln->adr] = rate;
    d->act_dot[ln->adr + 1] = v_ce;
  }
  if (rates && rigid && m->actuator_actnum[ln->i] == 3) {
    /* act[2] = this state's damping, read by MuJoCo's implicit integrators in the step that follows
     * (check_damping_state); written, not integrated: it is a function of the other states */
    d->act[ln->adr + 2] = code == ST_OK ? ln->df_dv : 0.0;
    d->act_dot[ln->adr + 2] = 0.0;
  }
  return f_mtc;
}

/* F_MTC of actuator i; with rates, also writes act_dot (and does the rest start) */
/* rigid: c->rigid, passed apart so that each call site's evaluation is compiled for one tendon
 * form (a constant there, folded like the presets' power kinds): the elastic muscles' evaluation
 * carries no test of the form */
HM_INLINE double evaluate(const mjModel* m, mjData* d, const hm_config* c, const hm_derived* dv,
                          const hm_act_derived* ad, int i, mjtNum* status, int rates, int rigid) {
  hm_lane ln;
  hm_forces f = {.f_mtc = 0.0};
  prepare(m, d, c, ad, i, status, rates, rigid, &ln);
  if (ln.code == ST_OK && rigid)
    hm_force_law_rigid_inline(ln.l_rel, ln.l_ce, ln.v_mtc, ln.q, c->p, dv, &f, &ln.df_dv);
  else if (ln.code == ST_OK) hm_force_law_inline(ln.l_rel, ln.l_ce, ln.l_mtc, ln.v_mtc, ln.q, c->p, dv, &f);
  return finish(m, d, c, ad, &ln, f.f_mtc, f.v_ce, f.branch, status, rates, rigid);
}

/* evaluate with the tendon form of c, each form's evaluation compiled apart */
HM_INLINE double evaluate_either(const mjModel* m, mjData* d, const hm_config* c, const hm_derived* dv,
                                 const hm_act_derived* ad, int i, mjtNum* status, int rates) {
  return c->rigid ? evaluate(m, d, c, dv, ad, i, status, rates, 1) : evaluate(m, d, c, dv, ad, i, status, rates, 0);
}

/* the force law of one lane whose pair partner's state is invalid: rare, so out of line and with
 * the kinds of c->dv (the same numbers as with constant ones) */
static __attribute__((noinline)) void force_law_alone(const hm_lane* ln, const hm_config* c, hm_forces* f) {
  hm_force_law_inline(ln->l_rel, ln->l_ce, ln->l_mtc, ln->v_mtc, ln->q, c->p, &c->dv, f);
}

/* evaluate for two actuators i and j of one instance (parameters ci, cj, lane-packed in pair; pw
 * = pair->pw or the same kinds as constants), with rates: the force law of both in one pass where
 * both states are valid (hm_force_law_x2; the same numbers as evaluate) */
HM_INLINE void evaluate_pair(const mjModel* m, mjData* d, const hm_config* ci, const hm_config* cj,
                             const hm_act_derived* ai, const hm_act_derived* aj, const hm_pair* pair, hm_powers pw,
                             int i, int j, mjtNum* status_i, mjtNum* status_j, double* f_i, double* f_j) {
  hm_lane ln[2];
  prepare(m, d, ci, ai, i, status_i, 1, 0, &ln[0]);
  prepare(m, d, cj, aj, j, status_j, 1, 0, &ln[1]);
  if (ln[0].code == ST_OK && ln[1].code == ST_OK) {
    hm_forces_v2 fv;
    hm_force_law_x2((hm_v2){ln[0].l_rel, ln[1].l_rel}, (hm_v2){ln[0].l_ce, ln[1].l_ce},
                    (hm_v2){ln[0].l_mtc, ln[1].l_mtc}, (hm_v2){ln[0].v_mtc, ln[1].v_mtc},
                    (hm_v2){ln[0].q, ln[1].q}, pair->p, &pair->dv, pw, &fv);
    *f_i = finish(m, d, ci, ai, &ln[0], fv.f_mtc[0], fv.v_ce[0], (int)fv.branch[0], status_i, 1, 0);
    *f_j = finish(m, d, cj, aj, &ln[1], fv.f_mtc[1], fv.v_ce[1], (int)fv.branch[1], status_j, 1, 0);
    return;
  }
  hm_forces f[2] = {{.f_mtc = 0.0}, {.f_mtc = 0.0}};
  if (ln[0].code == ST_OK) force_law_alone(&ln[0], ci, &f[0]);
  if (ln[1].code == ST_OK) force_law_alone(&ln[1], cj, &f[1]);
  *f_i = finish(m, d, ci, ai, &ln[0], f[0].f_mtc, f[0].v_ce, f[0].branch, status_i, 1, 0);
  *f_j = finish(m, d, cj, aj, &ln[1], f[1].f_mtc, f[1].v_ce, f[1].branch, status_j, 1, 0);
}

static int actuator_disabled(const mjModel* m, int i) {
  if (!m->opt.disableactuator) return 0;
  int group = m->actuator_group[i];
  return group >= 0 && group <= 30 && (m->opt.disableactuator & (1 << group));
}

/* ------------------------------------------------------------------------------------------ */
/* plugin callbacks */

/* whether m holds the shape of the instance's actuators yet (see cb_nstate): the compiler's model
 * is zeroed until they are copied, and a copied Hill actuator has a tendon, states, a control and
 * a force output; one with all of these zero is no Hill muscle either, and init reports it */
static int actuators_copied(const mjModel* m, int instance) {
  int n = 0;
  for (int i = 0; i < m->nactuator; i++) {
    if (m->actuator_plugin[i] != instance) continue;
    n++;
    if (m->actuator_trntype[i] || m->actuator_actnum[i] || m->actuator_dyntype[i] || m->actuator_ctrlnum[i] ||
        m->actuator_outnum[i])
      return 1;
  }
  return !n; /* no actuator uses the instance: actuator_plugin alone says so, and it is copied first */
}

static int cb_nstate(const mjModel* m, int instance) {
  /* The compiler calls this twice: before the actuators are copied into m (only actuator_plugin
   * is), and again with the whole model when it validates it. An error here is the compiler's
   * error, one message; a failing init would make MuJoCo print "plugin->init failed" before the
   * message, which then appears twice. So the config is checked in both calls, the actuators'
   * shape as soon as it is there, and init checks both again for a model edited after compiling.
   * The count of per-actuator values is checked in both calls too: actuator_plugin, which gives
   * the instance's actuators, is there in the first. */
  char err[1024];
  if (parse_configs(m, instance, NULL, 0, err, sizeof(err))) mju_error("%s", err);
  if (actuators_copied(m, instance) &&
      (check_actuators(m, instance, err, sizeof(err)) || parse_configs(m, instance, NULL, 1, err, sizeof(err))))
    mju_error("%s", err);
  return HM_NSTATUS * nactuators(m, instance);
}

static int cb_init(const mjModel* m, mjData* d, int instance) {
  char err[1024];
  hm_instance* h = instance_new(m, instance, err, sizeof(err));
  if (!h) {
    mju_warning("%s", err);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)h;
  return 0;
}

static void cb_destroy(mjData* d, int instance) {
  instance_free((hm_instance*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void cb_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  hm_instance* h = (hm_instance*)plugin_data;
  int n = h ? h->n : nactuators(m, instance);
  memset(plugin_state, 0, sizeof(mjtNum) * HM_NSTATUS * n);
  if (h) memset(h->fresh, 0, h->n);
}

/* A variant's kinds as constants, for variant (a constant where act_dot_all is inlined): the
 * power kinds of a pair (variant_powers), of one actuator's derived quantities and of its
 * activation (in copies of them). hm_power's switch on the kind folds away (about 30 instructions
 * and a switch per power and evaluation). The general variant keeps the kinds as they are; all
 * compute the same numbers. */
HM_INLINE hm_powers variant_powers(int variant, hm_powers pw) {
  return variant == V_GENERAL ? pw : VARIANT_KINDS[variant].pw;
}

HM_INLINE void constant_powers(int variant, hm_derived* dv) {
  hm_powers pw = variant_powers(variant, (hm_powers){dv->pow_des, dv->pow_asc, dv->pow_pee, dv->pow_see});
  dv->pow_des = pw.des, dv->pow_asc = pw.asc, dv->pow_pee = pw.pee, dv->pow_see = pw.see;
}

HM_INLINE void constant_activation(int variant, hm_act_derived* ad) {
  if (variant == V_GENERAL) return;
  ad->kind = VARIANT_KINDS[variant].act;
  if (ad->kind != HM_ZAJAC) ad->pow_nu = VARIANT_KINDS[variant].nu, ad->pow_w = VARIANT_KINDS[variant].w;
}

/* every actuator of the instance with rates, two at a time where their force laws pair (in the
 * constant variants, whose actuators share the kinds, every pair without a rigid tendon) */
HM_INLINE void act_dot_all(const mjModel* m, mjData* d, hm_instance* h, mjtNum* status, int variant) {
  int k = 0;
  for (; k + 1 < h->n; k += 2) {
    const hm_config *ci = &h->c[k], *cj = &h->c[k + 1];
    hm_act_derived ai = ci->ad, aj = cj->ad;
    constant_activation(variant, &ai);
    constant_activation(variant, &aj);
    mjtNum *status_i = status + HM_NSTATUS * k, *status_j = status_i + HM_NSTATUS;
    if (h->paired[k / 2]) {
      const hm_pair* pair = &h->pair[k / 2];
      evaluate_pair(m, d, ci, cj, &ai, &aj, pair, variant_powers(variant, pair->pw), h->id[k], h->id[k + 1],
                    status_i, status_j, &h->f_mtc[k], &h->f_mtc[k + 1]);
    } else {
      /* a pair the two-lane law cannot take (a rigid tendon, or kinds of their own): one at a time */
      hm_derived di = ci->dv, dj = cj->dv;
      constant_powers(variant, &di);
      constant_powers(variant, &dj);
      h->f_mtc[k] = evaluate_either(m, d, ci, &di, &ai, h->id[k], status_i, 1);
      h->f_mtc[k + 1] = evaluate_either(m, d, cj, &dj, &aj, h->id[k + 1], status_j, 1);
    }
    h->fresh[k] = h->fresh[k + 1] = 1;
  }
  if (k < h->n) {
    hm_derived dv = h->c[k].dv;
    hm_act_derived ad = h->c[k].ad;
    constant_powers(variant, &dv);
    constant_activation(variant, &ad);
    h->f_mtc[k] = evaluate_either(m, d, &h->c[k], &dv, &ad, h->id[k], status + HM_NSTATUS * k, 1);
    h->fresh[k] = 1;
  }
}

/* MuJoCo's own x86-64 builds require AVX. The evaluation is also compiled for it and chosen when
 * the library is loaded (an ifunc), so that the plugin still runs on a CPU without AVX. The VEX
 * encoding's three-operand forms and blends take about an eighth fewer instructions per muscle
 * (benchmarks/probe_plugin.py --instructions), which shows in the bank's steps/s. The same
 * operations in the same order (-ffp-contract=off keeps FMA out): the same numbers, bit for bit
 * (tests/test_mujoco_plugin.py). */
#ifndef HM_AVX_CLONES  /* -DHM_AVX_CLONES= builds without the AVX clone (tests/test_mujoco_plugin.py) */
/* glibc only: an ifunc needs the C library's support (musl has none; GCC refuses, clang builds a
 * library that does not load) */
#if defined(__x86_64__) && defined(__GLIBC__) && defined(__has_attribute)
#if __has_attribute(target_clones)
#define HM_AVX_CLONES __attribute__((target_clones("avx", "default")))
#endif
#endif
#endif
#ifndef HM_AVX_CLONES
#define HM_AVX_CLONES
#endif

HM_AVX_CLONES static void cb_act_dot(const mjModel* m, mjData* d, int instance) {
  hm_instance* h = (hm_instance*)d->plugin_data[instance];
  mjtNum* status = d->plugin_state + m->plugin_stateadr[instance];
  /* one compiled evaluation per variant (variant_powers) */
  switch (h->variant) {
    case V_PIGLET_HATZE: act_dot_all(m, d, h, status, V_PIGLET_HATZE); break;
    case V_PIGLET_ZAJAC: act_dot_all(m, d, h, status, V_PIGLET_ZAJAC); break;
    case V_MUS01_HATZE: act_dot_all(m, d, h, status, V_MUS01_HATZE); break;
    case V_MUS01_ZAJAC: act_dot_all(m, d, h, status, V_MUS01_ZAJAC); break;
    default: act_dot_all(m, d, h, status, V_GENERAL);
  }
}

/* evaluate without rates, for cb_compute's rare fallback: out of line, so that cb_compute stays small */
static __attribute__((noinline)) double force_only(const mjModel* m, mjData* d, const hm_config* c, int i,
                                                   mjtNum* status) {
  return evaluate_either(m, d, c, &c->dv, &c->ad, i, status, 0);
}

static void cb_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  if (!(capability_bit & mjPLUGIN_ACTUATOR)) return;
  hm_instance* h = (hm_instance*)d->plugin_data[instance];
  mjtNum* status = d->plugin_state + m->plugin_stateadr[instance];
  for (int k = 0; k < h->n; k++) {
    int i = h->id[k];
    /* MuJoCo calls act_dot first; evaluate here only if it did not (e.g. a caller's own pipeline) */
    double f = h->fresh[k] ? h->f_mtc[k] : force_only(m, d, &h->c[k], i, status + HM_NSTATUS * k);
    h->fresh[k] = 0;
    d->actuator_force[m->actuator_outadr[i]] = actuator_disabled(m, i) ? 0.0 : -f;
  }
}

mjPLUGIN_LIB_INIT(hillmj_muscle) {
  if (mj_version() != mjVERSION_HEADER) {
    /* the plugin reads mjModel/mjData through the struct layout of the headers it was built with */
    mju_warning("%s was built against MuJoCo %d.%d.%d but this process runs MuJoCo %s; it is not registered: "
                "rebuild it (reinstall hillmj) with the MuJoCo it runs with",
                PLUGIN_NAME, mjVERSION_HEADER / 1000000, (mjVERSION_HEADER / 1000) % 1000, mjVERSION_HEADER % 1000,
                mj_versionString());
    return;
  }
  for (int k = 0; k < NKEYS; k++) ATTRIBUTES[k] = KEYS[k].key;
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_ACTUATOR;
  plugin.nattribute = NKEYS;
  plugin.attributes = ATTRIBUTES;
  plugin.nstate = cb_nstate;
  plugin.init = cb_init;
  plugin.destroy = cb_destroy;
  plugin.reset = cb_reset;
  plugin.compute = cb_compute;
  plugin.actuator_act_dot = cb_act_dot;
  plugin_slot = mjp_registerPlugin(&plugin);
}

/* ------------------------------------------------------------------------------------------ */
/* C API: what hillmj's Python side (and any host) can ask the library */

HM_EXPORT int hillmj_built_mujoco_version(void) { return mjVERSION_HEADER; }
HM_EXPORT int hillmj_plugin_slot(void) { return plugin_slot; }

HM_EXPORT int hillmj_nkey(void) { return NKEYS; }
HM_EXPORT const char* hillmj_key(int k) { return k >= 0 && k < NKEYS ? KEYS[k].key : NULL; }
HM_EXPORT const char* hillmj_key_doc(int k) { return k >= 0 && k < NKEYS ? KEYS[k].what : NULL; }
/* the default of a numeric key (NaN for the word keys activation, hatze_form, eccentric, tendon) */
HM_EXPORT double hillmj_key_default(int k) {
  return k >= 0 && k < NKEYS && KEYS[k].target != T_WORD ? KEYS[k].value : NAN;
}

HM_EXPORT int hillmj_nstatus(void) { return HM_NSTATUS; }
HM_EXPORT const char* hillmj_status_field(int k) { return k >= 0 && k < HM_NSTATUS ? STATUS_FIELDS[k] : NULL; }
HM_EXPORT int hillmj_ncodes(void) { return HM_NCODES; }
HM_EXPORT const char* hillmj_status_text(int code) { return code >= 0 && code < HM_NCODES ? STATUS_TEXT[code] : NULL; }

static void config_out(const hm_config* c, double* p, int* kind, double* a, double* extra) {
  memcpy(p, c->p, sizeof(c->p));
  *kind = c->kind;
  memcpy(a, c->a, sizeof(c->a));
  memcpy(extra, c->extra, sizeof(c->extra));
}

/* whether two actuators have the same parameters */
static int same_config(const hm_config* x, const hm_config* y) {
  return x->kind == y->kind && !memcmp(x->p, y->p, sizeof(x->p)) && !memcmp(x->a, y->a, sizeof(x->a)) &&
         !memcmp(x->extra, y->extra, sizeof(x->extra));
}

/* the instance of actuator `actuator` and its rank there; -1 with the message in err for no actuator
 * or one of another kind */
static int actuator_values(const mjModel* m, int actuator, int* instance, int* rank, char* err, int len) {
  if (actuator < 0 || actuator >= m->nu) {
    snprintf(err, len, "%s: no actuator %d (the model has %d)", PLUGIN_NAME, actuator, (int)m->nu);
    return -1;
  }
  *instance = m->actuator_plugin[actuator];
  if (*instance < 0 || m->plugin[*instance] != plugin_slot) {
    const char* name = mj_id2name(m, mjOBJ_ACTUATOR, actuator);
    snprintf(err, len, "%s: actuator '%s' (%d) is not a %s actuator", PLUGIN_NAME, name ? name : "", actuator,
             PLUGIN_NAME);
    return -1;
  }
  *rank = 0;
  for (int i = 0; i < actuator; i++) *rank += m->actuator_plugin[i] == *instance;
  return 0;
}

/* The parameters of actuator `actuator` of a compiled model, as the plugin reads them: p[HM_N_MTC + 1]
 * (hillmj.kernels.pack's layout), kind, a[HM_N_ACT], extra[2] = (l_mtc_ref, initial_sigma). Returns 0,
 * or -1 with the message in err. This is the per-actuator layout of a model's Hill muscles for any
 * host, also one that does not run the plugin (a batched engine reads these rows). */
HM_EXPORT int hillmj_actuator_config(const mjModel* m, int actuator, double* p, int* kind, double* a,
                                     double* extra, char* err, int len) {
  int instance, rank;
  if (actuator_values(m, actuator, &instance, &rank, err, len)) return -1;
  hm_values vals;
  hm_config c;
  if (check_actuators(m, instance, err, len) || config_values(m, instance, &vals, err, len)) return -1;
  config_seek(&vals, rank);
  if (parse_config(m, instance, rank, &vals, &c, err, len)) return -1;
  config_out(&c, p, kind, a, extra);
  return 0;
}

/* the checked configs of every actuator of instance `instance` (n of them; the caller frees them),
 * or NULL with the message in err */
static hm_config* instance_configs(const mjModel* m, int instance, int* n, char* err, int len) {
  if (instance < 0 || instance >= m->nplugin) {
    snprintf(err, len, "%s: no plugin instance %d (the model has %d)", PLUGIN_NAME, instance, (int)m->nplugin);
    return NULL;
  }
  *n = nactuators(m, instance);
  hm_config* c = (hm_config*)calloc(*n > 0 ? *n : 1, sizeof(hm_config));
  if (!c) {
    snprintf(err, len, "%s: out of memory", PLUGIN_NAME);
    return NULL;
  }
  if (check_instance(m, instance, c, err, len)) {
    free(c);
    return NULL;
  }
  return c;
}

/* the parameters of plugin instance `instance` of a compiled model, as hillmj_actuator_config, for an
 * instance whose actuators share them; -1 with the message in err (also for one whose actuators
 * have parameters of their own: read those per actuator) */
HM_EXPORT int hillmj_instance_config(const mjModel* m, int instance, double* p, int* kind, double* a,
                                     double* extra, char* err, int len) {
  int n, rc = 0;
  hm_config* c = instance_configs(m, instance, &n, err, len);
  if (!c) return -1;
  for (int r = 1; r < n && !rc; r++) {
    if (!same_config(&c[0], &c[r]))
      rc = fail_at(err, len, m, instance, r,
                   "its parameters are not those of the instance's first actuator (the config gives values per "
                   "actuator): read them per actuator (hillmj_actuator_config)");
  }
  if (!rc) config_out(&c[0], p, kind, a, extra);
  free(c);
  return rc;
}

/* 1 if actuator `actuator` of a compiled model has a rigid tendon (config key tendon), 0 if elastic,
 * -1 with the message in err (as hillmj_actuator_config) */
HM_EXPORT int hillmj_actuator_rigid(const mjModel* m, int actuator, char* err, int len) {
  hm_config c;
  int instance, rank;
  if (actuator_values(m, actuator, &instance, &rank, err, len)) return -1;
  hm_values vals;
  if (check_actuators(m, instance, err, len) || config_values(m, instance, &vals, err, len)) return -1;
  config_seek(&vals, rank);
  if (parse_config(m, instance, rank, &vals, &c, err, len)) return -1;
  return c.rigid;
}

/* 1 if instance `instance` of a compiled model has a rigid tendon (config key tendon), 0 if elastic,
 * -1 with the message in err for an invalid config or for an instance whose actuators differ in
 * tendon form (read it per actuator: hillmj_actuator_rigid) */
HM_EXPORT int hillmj_instance_rigid(const mjModel* m, int instance, char* err, int len) {
  int n, rc = 0;
  hm_config* c = instance_configs(m, instance, &n, err, len);
  if (!c) return -1;
  for (int r = 1; r < n && !rc; r++) {
    if (c[r].rigid != c[0].rigid)
      rc = fail_at(err, len, m, instance, r,
                   "its tendon form is not that of the instance's first actuator (the config gives values per "
                   "actuator): read it per actuator (hillmj_actuator_rigid)");
  }
  if (!rc) rc = c[0].rigid;
  free(c);
  return rc;
}

/* a force law result as the row (F_MTC, v_CE, F_SEE, F_PEE, F_isom, F_CE, F_SDE, branch) */
static void forces_row(const hm_forces* f, double* o) {
  o[0] = f->f_mtc; o[1] = f->v_ce; o[2] = f->f_see; o[3] = f->f_pee;
  o[4] = f->f_isom; o[5] = f->f_ce; o[6] = f->f_sde; o[7] = f->branch;
}

/* the force law: out = its row (forces_row) */
HM_EXPORT void hillmj_force_law(double l_ce, double l_mtc, double v_mtc, double q, const double* p, double* out) {
  hm_forces f;
  hm_force_law(l_ce, l_mtc, v_mtc, q, p, &f);
  forces_row(&f, out);
}

/* the rigid-tendon force law: out = its row (forces_row) and dF_MTC/dv_MTC (out[8]) */
HM_EXPORT void hillmj_force_law_rigid(double l_mtc, double v_mtc, double q, const double* p, double* out) {
  hm_forces f;
  hm_force_law_rigid(l_mtc, v_mtc, q, p, &f, out + 8);
  forces_row(&f, out);
}

/* the force law of n states (rows l_CE, l_MTC, v_MTC, q) with parameters params[n][HM_N_MTC + 1]
 * (one row per state) evaluated as the bank loop does: states 2k and 2k + 1 in one pass of
 * hm_force_law_x2 where their parameters pair, else (and an odd last one) one at a time, into
 * rows of 8 as hillmj_force_law; returns the number of pairs evaluated in one pass. For the
 * tests that the pairs give the numbers of one state at a time. */
HM_EXPORT int hillmj_force_law_pairs(const double* states, int n, const double* params, double* out) {
  int npaired = 0;
  for (int k = 0; k < n; k += 2) {
    const double* s = states + 4 * k;
    const double* p0 = params + (HM_N_MTC + 1) * k;
    const double* p1 = p0 + HM_N_MTC + 1;
    hm_derived dv[2];
    hm_forces f[2];
    int both = k + 1 < n;
    hm_derive(p0, &dv[0]);
    if (both) hm_derive(p1, &dv[1]);
    if (both && hm_pairable(&dv[0], &dv[1])) {
      hm_pair pair;
      hm_forces_v2 fv;
      hm_pack_pair(p0, &dv[0], p1, &dv[1], &pair);
      hm_force_law_x2((hm_v2){s[0] / p0[HM_L_OPT], s[4] / p1[HM_L_OPT]}, (hm_v2){s[0], s[4]},
                      (hm_v2){s[1], s[5]}, (hm_v2){s[2], s[6]}, (hm_v2){s[3], s[7]}, pair.p, &pair.dv, pair.pw,
                      &fv);
      for (int j = 0; j < 2; j++) hm_forces_lane(&fv, j, &f[j]);
      npaired++;
    } else {
      for (int j = 0; j <= both; j++) {
        const double* sj = s + 4 * j;
        const double* pj = j ? p1 : p0;
        hm_force_law_inline(sj[0] / pj[HM_L_OPT], sj[0], sj[1], sj[2], sj[3], pj, &dv[j], &f[j]);
      }
    }
    for (int j = 0; j <= both; j++) forces_row(&f[j], out + 8 * (k + j));
  }
  return npaired;
}

/* out[k] = cbrt(x[k]) as the plugin computes it (hm_cbrt), for the tests */
HM_EXPORT void hillmj_cbrt(const double* x, double* out, int n) {
  for (int k = 0; k < n; k++) out[k] = hm_cbrt(x[k]);
}

HM_EXPORT double hillmj_activation_rate(double state, double sigma, double l_ce, double l_opt, int kind,
                                        const double* a) {
  return hm_activation_rate(state, sigma, l_ce, l_opt, kind, a);
}

HM_EXPORT double hillmj_activity(double state, double l_ce, double l_opt, int kind, const double* a) {
  return hm_activity(state, l_ce, l_opt, kind, a);
}

/* out = (l_CE, activation variable, q*); returns 0, or -1 if there is no equilibrium */
HM_EXPORT int hillmj_equilibrium(double l_mtc, double sigma, const double* p, int kind, const double* a,
                                 double* out) {
  return hm_equilibrium(l_mtc, sigma, p, kind, a, out, out + 1, out + 2);
}

/* out = (l_CE, activation variable, q) of the rest state; returns 0 (taut equilibrium), 1 (slack
 * rest state) or -1 (l_MTC not positive) */
HM_EXPORT int hillmj_rest_state(double l_mtc, double sigma, const double* p, int kind, const double* a,
                                double* out) {
  return hm_rest_state(l_mtc, sigma, p, kind, a, out, out + 1, out + 2);
}
