<!--
  hillmj rig: an antagonist pair on an elbow-like hinge, to show several Hill muscles at once
  and co-contraction.

  The upper arm is fixed and vertical (shoulder above, elbow at the origin). The forearm is a
  segment with mass on a hinge ("elbow"); angle 0 is the forearm horizontal (90 degrees of
  elbow flexion), positive angles flex the elbow (forearm up). Two Hill muscles with the
  human elbow muscle set of Haeufle et al. 2014 ("mus01", F_max 1420 N):
    flexor    from the front of the upper arm to the forearm 4 cm distal of the elbow
              (moment arm about 4 cm), shortens when the elbow flexes;
    extensor  from the back of the upper arm to the olecranon 3 cm behind the axis
              (moment arm about 3 cm), lengthens when the elbow flexes.
  At angle 0 the MTC lengths are 0.256 m (flexor) and 0.245 m (extensor), near l_MTC,ref.
  Gravity pulls the forearm down (2.2 N m at angle 0), so holding it needs the flexor; equal
  co-contraction stiffens the joint without moving it much. Units: m, kg, s, N.

  Apparatus (hillmj.mujoco.ArmApparatus): forearm mass and length, elbow damping.
-->
<mujoco model="hillmj_antagonist">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="2e-4" integrator="RK4" gravity="0 0 -9.81"/>

  <extension>
    <!-- the Hill muscle engine plugin: python -m mujoco.viewer loads it when started through
         hillmj (docs/mujoco.md); other hosts load hillmj.mujoco.PLUGIN_LIBRARY -->
    <!-- both muscles: the human elbow extensor "mus01" of Haeufle et al. 2014 (after Kistemaker
         2006) with that code's Hatze activation (hillmj.load_muscle("mus01")); keys left out
         take the plugin's defaults (docs/mujoco.md) -->
    <plugin plugin="hillmj.muscle">
      <instance name="mus01">
        <config key="activation" value="hatze"/>
        <config key="l_see0" value="0.172"/>
        <config key="delta_u_nll" value="0.0425"/>
        <config key="delta_f_see0" value="568"/>
        <config key="delta_u_l" value="0.017"/>
        <config key="f_pee" value="2"/>
        <config key="delta_w_asc" value="0.35"/>
        <config key="delta_w_des" value="0.35"/>
        <config key="nu_asc" value="3"/>
        <config key="nu_des" value="1.5"/>
        <config key="f_max" value="1420"/>
        <config key="l_ce_opt" value="0.092"/>
        <config key="a_rel0" value="0.25"/>
        <config key="b_rel0" value="2.25"/>
        <config key="f_e" value="1.5"/>
        <config key="rho_c" value="7.2199"/>
        <config key="m" value="11.3"/>
        <config key="l_mtc_ref" value="0.264"/>
      </instance>
    </plugin>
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
    <geom contype="0" conaffinity="0" rgba="0.85 0.72 0.6 1"/>
    <!-- sites are attachment points, hidden in renderings (group 4) -->
    <site size="0.004" rgba="0.9 0.9 0.2 1" group="4"/>
  </default>

  <worldbody>
    <light pos="0 -1 1.2" dir="0 0.7 -0.7"/>
    <camera name="view" pos="0.1 -1.1 0.12" xyaxes="1 0 0 0 0 1" fovy="40"/>
    <!-- upper arm (fixed) with the muscle origins -->
    <geom name="upper_arm" type="capsule" fromto="0 0 0.3 0 0 0.02" size="0.018"/>
    <site name="flexor_origin" pos="0.02 0 0.255"/>
    <site name="extensor_origin" pos="-0.02 0 0.245"/>

    <body name="forearm" pos="0 0 0">
      <joint name="elbow" type="hinge" axis="0 -1 0" range="-0.4 1.4" limited="true" damping="0.05"/>
      <!-- forearm and hand: 1.5 kg, centre of mass at 0.15 m -->
      <geom name="forearm" type="capsule" fromto="0 0 0 0.3 0 0" size="0.015" mass="1.5"/>
      <geom name="olecranon" type="sphere" pos="-0.025 0 0" size="0.012" mass="0"/>
      <site name="flexor_insertion" pos="0.04 0 0"/>
      <site name="extensor_insertion" pos="-0.03 0 0"/>
    </body>
  </worldbody>

  <tendon>
    <spatial name="flexor" width="0.009" rgba="0.8 0.25 0.25 1">
      <site site="flexor_origin"/>
      <site site="flexor_insertion"/>
    </spatial>
    <spatial name="extensor" width="0.009" rgba="0.8 0.25 0.25 1">
      <site site="extensor_origin"/>
      <site site="extensor_insertion"/>
    </spatial>
  </tendon>

  <actuator>
    <plugin name="flexor" plugin="hillmj.muscle" instance="mus01" tendon="flexor" actdim="2" dyntype="user"
            ctrllimited="true" ctrlrange="0 1"/>
    <plugin name="extensor" plugin="hillmj.muscle" instance="mus01" tendon="extensor" actdim="2" dyntype="user"
            ctrllimited="true" ctrlrange="0 1"/>
  </actuator>

  <sensor>
    <jointpos name="elbow_angle" joint="elbow"/>
    <actuatorfrc name="flexor_force" actuator="flexor"/>
    <actuatorfrc name="extensor_force" actuator="extensor"/>
  </sensor>
</mujoco>
