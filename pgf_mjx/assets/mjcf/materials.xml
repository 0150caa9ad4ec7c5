<!-- Shared materials of pgf_mjx: included by pursuer.xml, evader.xml and every generated arena.
     MJX rangefinders need at least one material in the model. -->
<mujoco>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.86 0.86 0.84" rgb2="0.78 0.78 0.76" width="512" height="512"/>
    <material name="floor" texture="grid" texrepeat="10 10" reflectance="0.05"/>
    <material name="wall" rgba="0.45 0.47 0.52 1"/>
    <material name="obstacle" rgba="0.55 0.42 0.30 1"/>
    <material name="pursuer" rgba="0.12 0.42 0.85 1"/>
    <material name="evader" rgba="0.88 0.18 0.15 1"/>
    <material name="wheel" rgba="0.08 0.08 0.08 1"/>
    <material name="caster" rgba="0.6 0.6 0.6 1"/>
    <material name="marker" rgba="0.98 0.85 0.15 1"/>
    <material name="collider" rgba="0.2 0.8 0.3 0.35"/>
  </asset>
</mujoco>
