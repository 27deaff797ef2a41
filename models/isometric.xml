<!--
  hillmj rig: clamped isometric contraction (thesis Ch 5.1.1, Fig 5.1).

  The muscle-tendon complex (MTC) is a spatial tendon from a fixed origin clamp to a force
  transducer. One Hill muscle (actuator "mtc") pulls on it. Units: m, kg, s, N.

  Geometry: the MTC lies along +x. The transducer sits at x = 0; the origin clamp at
  x = -l_MTC0, set per experiment by hillmj.mujoco.IsometricRig (it moves the clamp, as an
  experimenter moves the micromanipulator that holds the bone).

  Apparatus (hillmj.mujoco.IsometricApparatus):
    ideal      the transducer is rigid: its slide joint is locked by the equality
               "transducer_lock", so l_MTC is exactly constant (the reference model).
    realistic  the lock is off and the transducer is a spring (stiffness, damping): the MTC
               shortens by F/k while it contracts and the reading rings at the transducer's
               resonance.
  The values below are the ideal setting; the rig object applies the chosen apparatus.
-->
<mujoco model="hillmj_isometric">
  <compiler angle="radian" autolimits="true"/>
  <!-- RK4 integrates the muscle states (act) with 4th order; 0.1 ms resolves the transducer
       resonance of the realistic setting. See docs/readme/mujoco.md for the accuracy study. -->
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
    <!-- the apparatus parts do not collide with each other -->
    <geom contype="0" conaffinity="0" rgba="0.62 0.64 0.68 1"/>
    <!-- sites are attachment points, hidden in renderings (group 4) -->
    <site size="0.001" rgba="0.9 0.9 0.2 1" group="4"/>
  </default>

  <worldbody>
    <light pos="0 -0.2 0.3" dir="0 0.5 -1"/>
    <!-- base plate of the apparatus -->
    <geom name="bench" type="box" pos="-0.04 0 -0.016" size="0.09 0.03 0.002" rgba="0.3 0.32 0.36 1"/>

    <!-- origin clamp (muscle origin, e.g. the bone screwed to the apparatus); x set per experiment -->
    <body name="origin_clamp" pos="-0.0615 0 0">
      <geom type="box" pos="-0.004 0 -0.006" size="0.004 0.008 0.01"/>
      <site name="origin" pos="0 0 0"/>
    </body>

    <!-- rail of the transducer carriage -->
    <geom name="rail" type="box" pos="0.006 0 -0.0115" size="0.012 0.004 0.0025" rgba="0.45 0.47 0.5 1"/>
    <!-- force transducer: a carriage on a slide joint along the MTC -->
    <body name="transducer" pos="0 0 0">
      <!-- mass 10 g; stiffness/damping are the transducer spring (0 in the ideal setting) -->
      <joint name="transducer" type="slide" axis="1 0 0" stiffness="0" damping="0"/>
      <geom name="transducer" type="box" pos="0.004 0 -0.002" size="0.004 0.007 0.007" mass="0.01"
            rgba="0.2 0.45 0.75 1"/>
      <site name="insertion" pos="0 0 0"/>
    </body>
  </worldbody>

  <tendon>
    <!-- the MTC: its length is l_MTC, its velocity v_MTC -->
    <spatial name="mtc" width="0.0015" rgba="0.8 0.25 0.25 1">
      <site site="origin"/>
      <site site="insertion"/>
    </spatial>
  </tendon>

  <equality>
    <!-- rigid transducer: holds the carriage at x = 0 (nearly hard: impedance 0.9999, time
         constant 2 timesteps) -->
    <joint name="transducer_lock" joint1="transducer" polycoef="0 0 0 0 0"
           solref="0.0002 1" solimp="0.9999 0.9999 0.001"/>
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
    <jointpos name="transducer_position" joint="transducer"/>
  </sensor>
</mujoco>
