<!--
  Unitree A1-class quadruped for snnspec, written from the public A1 figures collected in
  shared/reference/FACTS.md (link masses, inertias, offsets, joint ranges, 33.5 N m torque limit).
  Collision geometry is primitive (box, cylinders, capsules, foot spheres); there are no meshes.
  Total mass 4.713 + 4 x (0.696 + 1.013 + 0.226) = 12.453 kg.

  Actuation reproduces  tau = g * (Kp * (q* - q) - Kd * qdot),  clipped to +-33.5 N m, inside every physics
  substep, with per-robot g, Kp, Kd carried in the control vector, so one MjModel serves robots with
  different gains.  Per joint there are three affine actuators whose forces add up at the joint:
      target    : force = 1 * ctrl          with ctrl = g * Kp * q*
      stiffness : force = (-q) * ctrl       with ctrl = g * Kp     (gain affine in actuator length)
      damping   : force = (-qdot) * ctrl    with ctrl = g * Kd     (gain affine in actuator velocity)
  and the joint's actuatorfrcrange clamps their SUM to +-33.5 N m (the clip applies to the product with g).
  ctrl layout: [0:12] targets, [12:24] stiffness, [24:36] damping, joints in the order FL, FR, RL, RR x
  (hip, thigh, calf).  The Euler integrator keeps the PD law explicit, as in legged_gym.

  Contacts: robot geoms have contype 1 / conaffinity 0 and the ground contype 0 / conaffinity 1, so the
  robot collides with the ground only (no self-collision, as legged_gym's A1 config).
  Elliptic friction cones with impratio 100 (as Menagerie's Unitree models): with MuJoCo's defaults loaded feet
  creep (8 mm/s outwards while standing still).  Joint armature 0.01 (rotor inertia, as Menagerie's A1); no
  passive joint damping or friction loss (legged_gym's A1): Menagerie's damping 2 N m s/rad with the paper's
  Kp 20 cut the joints' response to a 2-3 Hz target to 15-30 %.  docs/sim.md measures both.
-->
<mujoco model="a1_snnspec">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="Euler" cone="elliptic" impratio="100"/>
  
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="2048"/>
  </visual>

  <default>
    <joint armature="0.01" actuatorfrcrange="-33.5 33.5"/>
    <general ctrllimited="false" forcelimited="false"/>
    <default class="hip">
      <joint axis="1 0 0" range="-0.802851 0.802851"/>
    </default>
    <default class="thigh">
      <joint axis="0 1 0" range="-1.0472 4.18879"/>
    </default>
    <default class="calf">
      <joint axis="0 1 0" range="-2.69653 -0.916298"/>
    </default>
    <default class="collision">
      <geom contype="1" conaffinity="0" condim="3" friction="1 0.005 0.0001" rgba="0.25 0.25 0.28 1"/>
    </default>
    <default class="foot">
      <geom type="sphere" size="0.02" contype="1" conaffinity="0" condim="3" friction="1 0.005 0.0001"
            rgba="0.1 0.1 0.1 1"/>
    </default>
  </default>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.85" rgb2="0.1 0.12 0.16" width="32" height="192"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.32 0.36 0.42" rgb2="0.22 0.25 0.3"
             width="128" height="128" mark="edge" markrgb="0.5 0.5 0.5"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0.05"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true" diffuse="0.8 0.8 0.8"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="1"
          condim="3" friction="1 0.005 0.0001"/>
    <body name="trunk" pos="0 0 0.3">
      <freejoint name="root"/>
      <inertial pos="0 0.0041 -0.0005" mass="4.713"
                fullinertia="0.0158533 0.0377999 0.0456542 -3.66e-5 -6.11e-5 -2.75e-5"/>
      <camera name="track" mode="trackcom" pos="0.4 -1.3 0.45" xyaxes="0.956 0.294 0 -0.09 0.293 0.952"/>
      <geom name="trunk" class="collision" type="box" size="0.125 0.04 0.057" rgba="0.75 0.75 0.78 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <body name="FL_hip" pos="0.183 0.047 0">
        <inertial pos="0 0 0" mass="0.696" diaginertia="8.07752e-4 5.5293e-4 4.68983e-4"/>
        <joint name="FL_hip_joint" class="hip"/>
        <geom name="FL_hip" class="collision" type="cylinder" size="0.046 0.02" zaxis="0 1 0"/>
        <body name="FL_thigh" pos="0 0.08505 0">
          <inertial pos="-0.003237 -0.022327 -0.027326" mass="1.013" diaginertia="5.55739e-3 5.13936e-3 1.33944e-3"/>
          <joint name="FL_thigh_joint" class="thigh"/>
          <geom name="FL_thigh" class="collision" type="capsule" fromto="0 0 -0.02 0 0 -0.18" size="0.017"/>
          <body name="FL_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="3.40344e-3 3.39393e-3 3.54834e-5"/>
            <joint name="FL_calf_joint" class="calf"/>
            <geom name="FL_calf" class="collision" type="capsule" fromto="0 0 -0.015 0 0 -0.165" size="0.012"/>
            <geom name="FL_foot" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="FR_hip" pos="0.183 -0.047 0">
        <inertial pos="0 0 0" mass="0.696" diaginertia="8.07752e-4 5.5293e-4 4.68983e-4"/>
        <joint name="FR_hip_joint" class="hip"/>
        <geom name="FR_hip" class="collision" type="cylinder" size="0.046 0.02" zaxis="0 1 0"/>
        <body name="FR_thigh" pos="0 -0.08505 0">
          <inertial pos="-0.003237 0.022327 -0.027326" mass="1.013" diaginertia="5.55739e-3 5.13936e-3 1.33944e-3"/>
          <joint name="FR_thigh_joint" class="thigh"/>
          <geom name="FR_thigh" class="collision" type="capsule" fromto="0 0 -0.02 0 0 -0.18" size="0.017"/>
          <body name="FR_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="3.40344e-3 3.39393e-3 3.54834e-5"/>
            <joint name="FR_calf_joint" class="calf"/>
            <geom name="FR_calf" class="collision" type="capsule" fromto="0 0 -0.015 0 0 -0.165" size="0.012"/>
            <geom name="FR_foot" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.183 0.047 0">
        <inertial pos="0 0 0" mass="0.696" diaginertia="8.07752e-4 5.5293e-4 4.68983e-4"/>
        <joint name="RL_hip_joint" class="hip"/>
        <geom name="RL_hip" class="collision" type="cylinder" size="0.046 0.02" zaxis="0 1 0"/>
        <body name="RL_thigh" pos="0 0.08505 0">
          <inertial pos="-0.003237 -0.022327 -0.027326" mass="1.013" diaginertia="5.55739e-3 5.13936e-3 1.33944e-3"/>
          <joint name="RL_thigh_joint" class="thigh"/>
          <geom name="RL_thigh" class="collision" type="capsule" fromto="0 0 -0.02 0 0 -0.18" size="0.017"/>
          <body name="RL_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="3.40344e-3 3.39393e-3 3.54834e-5"/>
            <joint name="RL_calf_joint" class="calf"/>
            <geom name="RL_calf" class="collision" type="capsule" fromto="0 0 -0.015 0 0 -0.165" size="0.012"/>
            <geom name="RL_foot" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.183 -0.047 0">
        <inertial pos="0 0 0" mass="0.696" diaginertia="8.07752e-4 5.5293e-4 4.68983e-4"/>
        <joint name="RR_hip_joint" class="hip"/>
        <geom name="RR_hip" class="collision" type="cylinder" size="0.046 0.02" zaxis="0 1 0"/>
        <body name="RR_thigh" pos="0 -0.08505 0">
          <inertial pos="-0.003237 0.022327 -0.027326" mass="1.013" diaginertia="5.55739e-3 5.13936e-3 1.33944e-3"/>
          <joint name="RR_thigh_joint" class="thigh"/>
          <geom name="RR_thigh" class="collision" type="capsule" fromto="0 0 -0.02 0 0 -0.18" size="0.017"/>
          <body name="RR_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="3.40344e-3 3.39393e-3 3.54834e-5"/>
            <joint name="RR_calf_joint" class="calf"/>
            <geom name="RR_calf" class="collision" type="capsule" fromto="0 0 -0.015 0 0 -0.165" size="0.012"/>
            <geom name="RR_foot" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="FL_hip_target" joint="FL_hip_joint" gainprm="1"/>
    <general name="FL_thigh_target" joint="FL_thigh_joint" gainprm="1"/>
    <general name="FL_calf_target" joint="FL_calf_joint" gainprm="1"/>
    <general name="FR_hip_target" joint="FR_hip_joint" gainprm="1"/>
    <general name="FR_thigh_target" joint="FR_thigh_joint" gainprm="1"/>
    <general name="FR_calf_target" joint="FR_calf_joint" gainprm="1"/>
    <general name="RL_hip_target" joint="RL_hip_joint" gainprm="1"/>
    <general name="RL_thigh_target" joint="RL_thigh_joint" gainprm="1"/>
    <general name="RL_calf_target" joint="RL_calf_joint" gainprm="1"/>
    <general name="RR_hip_target" joint="RR_hip_joint" gainprm="1"/>
    <general name="RR_thigh_target" joint="RR_thigh_joint" gainprm="1"/>
    <general name="RR_calf_target" joint="RR_calf_joint" gainprm="1"/>
    <general name="FL_hip_stiffness" joint="FL_hip_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="FL_thigh_stiffness" joint="FL_thigh_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="FL_calf_stiffness" joint="FL_calf_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="FR_hip_stiffness" joint="FR_hip_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="FR_thigh_stiffness" joint="FR_thigh_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="FR_calf_stiffness" joint="FR_calf_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="RL_hip_stiffness" joint="RL_hip_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="RL_thigh_stiffness" joint="RL_thigh_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="RL_calf_stiffness" joint="RL_calf_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="RR_hip_stiffness" joint="RR_hip_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="RR_thigh_stiffness" joint="RR_thigh_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="RR_calf_stiffness" joint="RR_calf_joint" gaintype="affine" gainprm="0 -1 0"/>
    <general name="FL_hip_damping" joint="FL_hip_joint" gaintype="affine" gainprm="0 0 -1"/>
    <general name="FL_thigh_damping" joint="FL_thigh_joint" gaintype="affine" gainprm="0 0 -1"/>
    <general name="FL_calf_damping" joint="FL_calf_joint" gaintype="affine" gainprm="0 0 -1"/>
    <general name="FR_hip_damping" joint="FR_hip_joint" gaintype="affine" gainprm="0 0 -1"/>
    <general name="FR_thigh_damping" joint="FR_thigh_joint" gaintype="affine" gainprm="0 0 -1"/>
    <general name="FR_calf_damping" joint="FR_calf_joint" gaintype="affine" gainprm="0 0 -1"/>
    <general name="RL_hip_damping" joint="RL_hip_joint" gaintype="affine" gainprm="0 0 -1"/>
    <general name="RL_thigh_damping" joint="RL_thigh_joint" gaintype="affine" gainprm="0 0 -1"/>
    <general name="RL_calf_damping" joint="RL_calf_joint" gaintype="affine" gainprm="0 0 -1"/>
    <general name="RR_hip_damping" joint="RR_hip_joint" gaintype="affine" gainprm="0 0 -1"/>
    <general name="RR_thigh_damping" joint="RR_thigh_joint" gaintype="affine" gainprm="0 0 -1"/>
    <general name="RR_calf_damping" joint="RR_calf_joint" gaintype="affine" gainprm="0 0 -1"/>
  </actuator>

  <sensor>
    <jointactuatorfrc name="FL_hip_torque" joint="FL_hip_joint"/>
    <jointactuatorfrc name="FL_thigh_torque" joint="FL_thigh_joint"/>
    <jointactuatorfrc name="FL_calf_torque" joint="FL_calf_joint"/>
    <jointactuatorfrc name="FR_hip_torque" joint="FR_hip_joint"/>
    <jointactuatorfrc name="FR_thigh_torque" joint="FR_thigh_joint"/>
    <jointactuatorfrc name="FR_calf_torque" joint="FR_calf_joint"/>
    <jointactuatorfrc name="RL_hip_torque" joint="RL_hip_joint"/>
    <jointactuatorfrc name="RL_thigh_torque" joint="RL_thigh_joint"/>
    <jointactuatorfrc name="RL_calf_torque" joint="RL_calf_joint"/>
    <jointactuatorfrc name="RR_hip_torque" joint="RR_hip_joint"/>
    <jointactuatorfrc name="RR_thigh_torque" joint="RR_thigh_joint"/>
    <jointactuatorfrc name="RR_calf_torque" joint="RR_calf_joint"/>
    <contact name="trunk_contact" geom1="trunk" data="found force" reduce="netforce" num="1"/>
    <contact name="FL_thigh_contact" geom1="FL_thigh" data="found force" reduce="netforce" num="1"/>
    <contact name="FR_thigh_contact" geom1="FR_thigh" data="found force" reduce="netforce" num="1"/>
    <contact name="RL_thigh_contact" geom1="RL_thigh" data="found force" reduce="netforce" num="1"/>
    <contact name="RR_thigh_contact" geom1="RR_thigh" data="found force" reduce="netforce" num="1"/>
    <contact name="FL_calf_contact" geom1="FL_calf" data="found force" reduce="netforce" num="1"/>
    <contact name="FR_calf_contact" geom1="FR_calf" data="found force" reduce="netforce" num="1"/>
    <contact name="RL_calf_contact" geom1="RL_calf" data="found force" reduce="netforce" num="1"/>
    <contact name="RR_calf_contact" geom1="RR_calf" data="found force" reduce="netforce" num="1"/>
    <contact name="FL_foot_contact" geom1="FL_foot" data="found force" reduce="netforce" num="1"/>
    <contact name="FR_foot_contact" geom1="FR_foot" data="found force" reduce="netforce" num="1"/>
    <contact name="RL_foot_contact" geom1="RL_foot" data="found force" reduce="netforce" num="1"/>
    <contact name="RR_foot_contact" geom1="RR_foot" data="found force" reduce="netforce" num="1"/>
  </sensor>

  <keyframe>
    <key name="stand" qpos="0.00000 0.00000 0.26750 1.00000 -0.00182 -0.00194 0.00049 0.11363 0.79736 -1.72242 -0.11171 0.79549 -1.71640 0.11231 1.00721 -1.71892 -0.10813 1.00548 -1.71425"/>
  </keyframe>
</mujoco>
