<!-- Pursuer: a wheeled differential-drive robot of pgf_mjx (radius 0.25 m).
     Planar base: slide x, slide y, hinge yaw. The env sets the heading and the forward speed once per
     0.2 s control step (the paper's kinematic action model) and MJX integrates the step with contacts.
     Geom groups: 0 visuals (contype 0), 4 the collision sphere that rays and contacts see.
     The eight rangefinders show the lidar fan in the viewer (enable sensor/rangefinder visualisation).
     Open it alone: python -m mujoco.viewer --mjcf=assets/mjcf/pursuer.xml -->
<mujoco model="pursuer">
  <include file="materials.xml"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <body name="pursuer" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0" damping="0"/>
      <joint name="y" type="slide" axis="0 1 0" damping="0"/>
      <joint name="yaw" type="hinge" axis="0 0 1" damping="0"/>
      <geom name="collider" type="sphere" size="0.25" pos="0 0 0.15" group="4" material="collider"
            mass="10" contype="2" conaffinity="3" condim="1" margin="0.05" gap="0"
            solref="0.1 1" solimp="0.99 0.999 0.001 0.5 2"/>
      <geom name="chassis" type="cylinder" size="0.22 0.05" pos="0 0 0.15" material="pursuer" mass="0" contype="0" conaffinity="0"/>
      <geom name="deck" type="cylinder" size="0.16 0.02" pos="0 0 0.22" material="pursuer" mass="0" contype="0" conaffinity="0"/>
      <geom name="wheel_left" type="cylinder" size="0.09 0.025" pos="0 0.2 0.09" zaxis="0 1 0" material="wheel" mass="0" contype="0" conaffinity="0"/>
      <geom name="wheel_right" type="cylinder" size="0.09 0.025" pos="0 -0.2 0.09" zaxis="0 1 0" material="wheel" mass="0" contype="0" conaffinity="0"/>
      <geom name="caster" type="sphere" size="0.04" pos="-0.16 0 0.04" material="caster" mass="0" contype="0" conaffinity="0"/>
      <geom name="nose" type="box" size="0.04 0.03 0.02" pos="0.18 0 0.22" material="marker" mass="0" contype="0" conaffinity="0"/>
      <site name="lidar_0" pos="0 0 0.15" size="0.01" zaxis="1.000000 0.000000 0" group="3"/>
      <site name="lidar_1" pos="0 0 0.15" size="0.01" zaxis="0.707107 0.707107 0" group="3"/>
      <site name="lidar_2" pos="0 0 0.15" size="0.01" zaxis="0.000000 1.000000 0" group="3"/>
      <site name="lidar_3" pos="0 0 0.15" size="0.01" zaxis="-0.707107 0.707107 0" group="3"/>
      <site name="lidar_4" pos="0 0 0.15" size="0.01" zaxis="-1.000000 0.000000 0" group="3"/>
      <site name="lidar_5" pos="0 0 0.15" size="0.01" zaxis="-0.707107 -0.707107 0" group="3"/>
      <site name="lidar_6" pos="0 0 0.15" size="0.01" zaxis="-0.000000 -1.000000 0" group="3"/>
      <site name="lidar_7" pos="0 0 0.15" size="0.01" zaxis="0.707107 -0.707107 0" group="3"/>
    </body>
  </worldbody>
  <sensor>
    <rangefinder name="lidar_0" site="lidar_0" cutoff="10"/>
    <rangefinder name="lidar_1" site="lidar_1" cutoff="10"/>
    <rangefinder name="lidar_2" site="lidar_2" cutoff="10"/>
    <rangefinder name="lidar_3" site="lidar_3" cutoff="10"/>
    <rangefinder name="lidar_4" site="lidar_4" cutoff="10"/>
    <rangefinder name="lidar_5" site="lidar_5" cutoff="10"/>
    <rangefinder name="lidar_6" site="lidar_6" cutoff="10"/>
    <rangefinder name="lidar_7" site="lidar_7" cutoff="10"/>
  </sensor>
</mujoco>
