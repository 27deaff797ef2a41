<!--
  hillmj rig: isotonic contraction against a servo lever (thesis Ch 5.1.2, Fig 5.2).

  The MTC (spatial tendon "mtc", Hill actuator "mtc") runs along +x from a fixed origin clamp
  to the lever. The lever is a carriage on a slide joint: the linear equivalent of a rotary
  servo lever, whose inertia appears as the carriage mass I_lever/r_lever^2 at the MTC
  attachment, and which keeps the load's line of action on the MTC exactly (a rotary lever's
  moment arm would vary with its angle). Units: m, kg, s, N.

  Geometry: the lever starts at x = 0, the origin clamp at x = -l_MTC0 (set per experiment
  by hillmj.mujoco.LeverRig), so l_MTC = l_MTC0 + x.

  The experiment (hillmj.Isotonic, driven by hillmj.mujoco.run):
    1. the load motor "load" pulls the lever towards +x (lengthening the MTC) with F_ext;
       the stop (upper joint limit at x = 0) holds the initial length while F_MTC < F_ext;
    2. once F_MTC exceeds F_ext the lever leaves the stop and the MTC shortens isotonically;
    3. at t_ramp stimulation ends, the load motor is switched off and the velocity servo
       "servo" (actuator group 3, disabled until then) drives the lever back to the stop at
       the ramp velocity, under a position loop closed by the rig (hillmj.mujoco.LeverRig).

  Apparatus (hillmj.mujoco.LeverApparatus); the values below are the ideal setting:
    ideal      light lever (5 g: light enough that its inertia force is ~0.01 N, heavy
               enough that the muscle's own damping, integrated explicitly, stays stable at
               0.1 ms), no friction, stiff servo (kv = 1e6 N s/m, integrated implicitly by
               implicitfast), nearly hard stop: reproduces the reference model.
    realistic  heavier lever, Coulomb friction on the guide, a servo of finite gain.
-->
<mujoco model="hillmj_lever">
  <compiler angle="radian" autolimits="true"/>
  <!-- implicitfast: the servo's velocity feedback (kv) is integrated implicitly, so a stiff
       servo is stable; the muscle states are integrated by (explicit) Euler. -->
  <option timestep="1e-4" integrator="implicitfast" gravity="0 0 -9.81" actuatorgroupdisable="3"/>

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
  </default>

  <worldbody>
    <light pos="0 -0.2 0.3" dir="0 0.5 -1"/>
    <geom name="bench" type="box" pos="-0.03 0 -0.016" size="0.09 0.03 0.002" rgba="0.3 0.32 0.36 1"/>

    <body name="origin_clamp" pos="-0.0615 0 0">
      <geom type="box" pos="-0.004 0 -0.006" size="0.004 0.008 0.01"/>
      <site name="origin" pos="0 0 0"/>
    </body>

    <!-- guide of the lever carriage and the stop block at x = 0 -->
    <geom name="guide" type="box" pos="-0.005 0 -0.0115" size="0.025 0.004 0.0025" rgba="0.45 0.47 0.5 1"/>
    <geom name="stop" type="box" pos="0.0105 0 -0.004" size="0.0015 0.006 0.005" rgba="0.75 0.3 0.2 1"/>

    <body name="lever" pos="0 0 0">
      <!-- stop: the upper limit x <= 0 (the MTC cannot be lengthened beyond l_MTC0 by the load);
           the lower limit only bounds the travel. The 1 nm margin engages the stop already at
           x = 0, where the lever starts, instead of one step later. -->
      <joint name="lever" type="slide" axis="1 0 0" range="-0.03 0" limited="true" margin="1e-9"
             solreflimit="0.0002 1" solimplimit="0.9999 0.9999 0.001"
             frictionloss="0" damping="0" armature="0"/>
      <!-- effective lever mass at the attachment, I_lever / r_lever^2 -->
      <geom name="lever" type="box" pos="0.0045 0 -0.002" size="0.0045 0.007 0.007" mass="0.005"
            rgba="0.2 0.45 0.75 1"/>
      <geom name="lever_arm" type="capsule" fromto="0.009 0 0 0.009 0 0.03" size="0.0015" mass="0"
            rgba="0.2 0.45 0.75 1"/>
      <site name="insertion" pos="0 0 0"/>
    </body>
  </worldbody>

  <tendon>
    <spatial name="mtc" width="0.0015" rgba="0.8 0.25 0.25 1">
      <site site="origin"/>
      <site site="insertion"/>
    </spatial>
  </tendon>

  <actuator>
    <!-- the Hill muscle: ctrl = stimulation sigma, act = (activation variable, l_CE),
         force = -F_MTC on the tendon. Keys left out take the plugin's defaults, the piglet
         soleus of thesis Ch 7 with Hatze activation Lambda_start (docs/mujoco.md) -->
    <plugin name="mtc" plugin="hillmj.muscle" tendon="mtc" actdim="2" dyntype="user"
            ctrllimited="true" ctrlrange="0 1">
      <config key="activation" value="hatze"/>
    </plugin>
    <!-- the set load F_ext [N], pulling towards +x (lengthening the MTC) -->
    <motor name="load" joint="lever" gear="1" ctrllimited="true" ctrlrange="0 2000" group="2"/>
    <!-- velocity servo [m/s] for the lengthening ramp; kv [N s/m] -->
    <velocity name="servo" joint="lever" kv="1e6" ctrllimited="true" ctrlrange="-1 1" group="3"/>
  </actuator>

  <sensor>
    <actuatorfrc name="mtc_force" actuator="mtc"/>
    <jointpos name="lever_position" joint="lever"/>
  </sensor>
</mujoco>
