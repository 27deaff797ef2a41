<!--
  hillmj rig: pulley and mass, for quick-release and concentric contractions
  (thesis Ch 5.1.3 / 5.1.4, Figs 5.3, 5.4).

  The MTC (spatial tendon "mtc", Hill actuator "mtc") runs along +x from a fixed origin clamp
  to a hook on a horizontal guide. A rope (spatial tendon "rope") runs from the hook over a
  pulley to a mass on a vertical guide: when the MTC lengthens the mass descends.
  Units: m, kg, s, N.

  Geometry: the hook starts at x = 0 and the origin clamp at x = -l_MTC0 (set per experiment
  by hillmj.mujoco.PulleyRig), so l_MTC = l_MTC0 + x_hook. The rope leaves the hook
  horizontally, tangent to the top of the pulley, and hangs vertically: its length is
  constant + (-x_hook) + (-z_mass), exactly linear in both.

  Quick release (hillmj.QuickRelease): the clamp (equality "clamp") holds the hook while the
  fully stimulated muscle reaches its equilibrium; the rig switches it off at t_release.
  Concentric (hillmj.Concentric): no clamp; the mass rests on the table (contact between
  geoms "table" and "mass") until F_MTC exceeds its weight, then the muscle lifts it.

  Apparatus (hillmj.mujoco.PulleyApparatus); the values below are the ideal setting:
    ideal      inextensible rope (equality "rope_rigid", nearly hard), massless frictionless
               pulley, light hook (0.1 g), frictionless guides: reproduces the reference model
               (there the mass hangs directly at the MTC end).
    realistic  a rope of finite stiffness that can go slack (a tendon spring with a dead
               band below its rest length), a pulley with inertia I and axle friction torque
               (acting on the rope's motion as the armature I/r^2 and the friction
               force tau/r on the mass guide), guide friction and a heavier hook.
  The mass itself (the protocol's mass) is set by the rig for each experiment.
-->
<mujoco model="hillmj_pulley">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="1e-4" integrator="RK4" gravity="0 0 -9.81"/>

  <extension>
    <!-- the Hill muscle engine plugin: python -m mujoco.viewer loads it when started through
         hillmj (docs/mujoco.md); other hosts load hillmj.mujoco.PLUGIN_LIBRARY -->
    <plugin plugin="hillmj.muscle"/>
  </extension>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <!-- a light background for the videos -->
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.95 0.96 0.98" rgb2="0.72 0.77 0.85" width="64" height="64"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0" rgba="0.62 0.64 0.68 1"/>
    <!-- sites are attachment points, hidden in renderings (group 4) -->
    <site size="0.001" rgba="0.9 0.9 0.2 1" group="4"/>
    <!-- the only contact pair: mass on table, frictionless, nearly hard and inelastic -->
    <default class="contact">
      <geom contype="2" conaffinity="2" condim="1" solref="0.0002 1" solimp="0.9999 0.9999 0.001" margin="0"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 -0.25 0.3" dir="0 0.5 -1"/>
    <geom name="bench" type="box" pos="-0.03 0 -0.016" size="0.055 0.03 0.002" rgba="0.3 0.32 0.36 1"/>

    <body name="origin_clamp" pos="-0.0615 0 0">
      <geom type="box" pos="-0.004 0 -0.006" size="0.004 0.008 0.01"/>
      <site name="origin" pos="0 0 0"/>
    </body>

    <geom name="hook_guide" type="box" pos="0 0 -0.0075" size="0.02 0.003 0.0015" rgba="0.45 0.47 0.5 1"/>
    <body name="hook" pos="0 0 0">
      <joint name="hook" type="slide" axis="1 0 0" frictionloss="0" damping="0"/>
      <geom name="hook" type="box" size="0.0025 0.004 0.004" mass="0.0001" rgba="0.2 0.45 0.75 1"/>
      <site name="hook" pos="0 0 0"/>
    </body>

    <!-- pulley of radius 8 mm, its top tangent to the rope at z = 0; the sidesite makes the
         rope wrap over its upper right quarter -->
    <geom name="pulley" type="cylinder" pos="0.03 0 -0.008" size="0.008 0.004" zaxis="0 1 0" rgba="0.55 0.5 0.4 1"/>
    <geom name="pulley_post" type="box" pos="0.03 0.007 -0.041" size="0.002 0.002 0.033" rgba="0.45 0.47 0.5 1"/>
    <site name="pulley_side" pos="0.045 0 0.006"/>

    <!-- vertical guide and the mass -->
    <geom name="mass_guide" type="box" pos="0.038 0.012 -0.05" size="0.002 0.002 0.045" rgba="0.45 0.47 0.5 1"/>
    <body name="mass" pos="0.038 0 -0.05">
      <joint name="mass" type="slide" axis="0 0 1" frictionloss="0" damping="0" armature="0"/>
      <geom name="mass" class="contact" type="box" size="0.008 0.008 0.01" mass="0.2" rgba="0.75 0.55 0.2 1"/>
      <site name="rope_end" pos="0 0 0.01"/>
    </body>

    <!-- table: its top touches the bottom of the mass at the start (z = -0.06) -->
    <geom name="table" class="contact" type="box" pos="0.038 0 -0.065" size="0.02 0.02 0.005" rgba="0.35 0.3 0.25 1"/>
  </worldbody>

  <tendon>
    <spatial name="mtc" width="0.0015" rgba="0.8 0.25 0.25 1">
      <site site="origin"/>
      <site site="hook"/>
    </spatial>
    <!-- the rope; in the realistic setting a spring acting only above its rest length (taut) -->
    <spatial name="rope" width="0.0004" rgba="0.9 0.9 0.85 1" stiffness="0" damping="0">
      <site site="hook"/>
      <geom geom="pulley" sidesite="pulley_side"/>
      <site site="rope_end"/>
    </spatial>
  </tendon>

  <equality>
    <!-- inextensible rope: the rope keeps its initial length -->
    <tendon name="rope_rigid" tendon1="rope" solref="0.0002 1" solimp="0.9999 0.9999 0.001"/>
    <!-- quick-release clamp on the hook, opened at t_release -->
    <joint name="clamp" joint1="hook" polycoef="0 0 0 0 0" solref="0.0002 1" solimp="0.9999 0.9999 0.001"/>
  </equality>

  <actuator>
    <!-- the Hill muscle: ctrl = stimulation sigma, act = (activation variable, l_CE),
         force = -F_MTC on the tendon. Keys left out take the plugin's defaults, the piglet
         soleus of thesis Ch 7 with Hatze activation Lambda_start (docs/mujoco.md) -->
    <plugin name="mtc" plugin="hillmj.muscle" tendon="mtc" actdim="2" dyntype="user"
            ctrllimited="true" ctrlrange="0 1">
      <config key="activation" value="hatze"/>
    </plugin>
  </actuator>

  <sensor>
    <actuatorfrc name="mtc_force" actuator="mtc"/>
    <jointpos name="mass_height" joint="mass"/>
  </sensor>
</mujoco>
