<mujoco model="strand scene">
  <include file="strand.xml"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 0"/>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="2 2 0.05" rgba="0.8 0.8 0.8 1" contype="1" conaffinity="2"/>
  </worldbody>
  <keyframe>
    <key name="straight" qpos="1 0 0 0 1 0 0 0 1 0 0 0 1 0 0 0 1 0 0 0 1 0 0 0 1 0 0 0 1 0 0 0"/>
    <key name="bent" qpos="0.999200 0.039989 0 0 0.999200 0.039989 0 0 0.999200 0.039989 0 0 0.999200 0.039989 0 0 0.999200 0.039989 0 0 0.999200 0.039989 0 0 0.999200 0.039989 0 0 0.999200 0.039989 0 0"/>
  </keyframe>
</mujoco>
