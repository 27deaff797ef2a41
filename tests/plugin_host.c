/* A plain MuJoCo host for tests/test_mujoco_plugin.py: no Python, no hillmj code but the plugin.
 *
 *   plugin_host PLUGIN_LIBRARY MODEL.xml T_END DT_SAMPLE T_ON T_OFF
 *
 * loads the plugin library, compiles the model, sets ctrl[0] = 1 on [T_ON, T_OFF) and 0 otherwise,
 * steps to T_END and prints "t force warnings" every DT_SAMPLE seconds, force being
 * -actuator_force[0] (the muscle's F_MTC) of a forward pass at that time.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <mujoco/mujoco.h>

int main(int argc, char** argv) {
  if (argc != 7) {
    fprintf(stderr, "usage: %s PLUGIN_LIBRARY MODEL.xml T_END DT_SAMPLE T_ON T_OFF\n", argv[0]);
    return 2;
  }
  mj_loadPluginLibrary(argv[1]);
  char err[1000] = "";
  mjModel* m = mj_loadXML(argv[2], NULL, err, sizeof(err));
  if (!m) {
    fprintf(stderr, "could not load %s: %s\n", argv[2], err);
    return 1;
  }
  mjData* d = mj_makeData(m);
  double h = m->opt.timestep, t_end = atof(argv[3]), dt = atof(argv[4]);
  double t_on = atof(argv[5]), t_off = atof(argv[6]);
  long n_steps = lround(t_end / h), every = lround(dt / h);
  for (long n = 0; n <= n_steps; n++) {
    double t = n * h;
    d->ctrl[0] = (t >= t_on - 1e-12 && t < t_off - 1e-12) ? 1.0 : 0.0;
    if (n % every == 0) {
      mj_forward(m, d);
      int warnings = 0;
      for (int k = 0; k < mjNWARNING; k++) warnings += d->warning[k].number;
      printf("%.6f %.17g %d\n", t, -d->actuator_force[0], warnings);
    }
    if (n < n_steps) mj_step(m, d);
  }
  mj_deleteData(d);
  mj_deleteModel(m);
  return 0;
}
