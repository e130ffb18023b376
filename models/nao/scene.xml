<!--
  One Nao V3.3 on a floor. Physics options as used by topo_nao/scene.py for multi-robot
  scenes. Keyframes: `stand` (straight legs, arms down) and `crouch` (knees bent, feet
  flat); the free-joint height puts the soles exactly on the floor (straight legs:
  85 + 100 + 102.9 + 45.11 mm = 0.33301 m), and each `ctrl` equals its joint qpos
  (actuator order = joint order without RHipYawPitch).
-->
<mujoco model="nao_v33 scene">
  <include file="nao.xml"/>

  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <statistic center="0 0 0.3" extent="0.7"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="-20"/>
  </visual>

  <asset>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
              reflectance="0.2"/>
  </asset>

  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="1"
          conaffinity="1" condim="3" friction="1.0 0.005 0.0001"/>
  </worldbody>

  <keyframe>
    <!-- qpos: root (x y z qw qx qy qz), then the 26 joints in tree order:
         HeadYaw HeadPitch, L arm (ShoulderPitch ShoulderRoll ElbowYaw ElbowRoll WristYaw Hand),
         R arm (same), L leg (HipYawPitch HipRoll HipPitch KneePitch AnklePitch AnkleRoll),
         R leg (same). -->
    <key name="stand"
         qpos="0 0 0.33301 1 0 0 0
               0 0
               1.4 0.25 -1.2 -0.5 0 0
               1.4 -0.25 1.2 0.5 0 0
               0 0 0 0 0 0
               0 0 0 0 0 0"
         ctrl="0 0
               1.4 0.25 -1.2 -0.5 0 0
               1.4 -0.25 1.2 0.5 0 0
               0 0 0 0 0 0
               0 0 0 0 0"/>
    <!-- Crouch height: 0.085 + (0.1 + 0.1029) cos(0.35) + 0.04511 = 0.3207087 m. -->
    <key name="crouch"
         qpos="0 0 0.320709 1 0 0 0
               0 0
               1.4 0.25 -1.2 -0.5 0 0
               1.4 -0.25 1.2 0.5 0 0
               0 0 -0.35 0.7 -0.35 0
               0 0 -0.35 0.7 -0.35 0"
         ctrl="0 0
               1.4 0.25 -1.2 -0.5 0 0
               1.4 -0.25 1.2 0.5 0 0
               0 0 -0.35 0.7 -0.35 0
               0 -0.35 0.7 -0.35 0"/>
  </keyframe>
</mujoco>
