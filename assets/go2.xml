<!--
  Unitree Go2, training model of the paper (docs/model.md §2), written for vs_paper.
  Kinematics and inertias: MuJoCo Menagerie unitree_go2/go2.xml @2ffe3e3 (BSD-3-Clause,
  (c) Unitree Robotics / Google DeepMind; see assets/LICENSE-menagerie.txt).
  Everything else follows the authors' training MJCF as docs/model.md §2 documents it, NOT menagerie:
    * every collision geom is a sphere (docs/model.md §2.8), feet are separate bodies with r = 0.0175 m
    * armature 0.01 on all dofs, zero joint damping and frictionloss, no joint/ctrl ranges (docs/model.md §2.3, 2.7)
    * 12 torque motors (gear 1) + f_x/f_y push motors on the free joint (docs/model.md §2.1); PD and the
      23.7/23.7/35.55 N m torque clip are computed by the env at the physics rate (docs/model.md §2.4, 3.5)
    * dt 0.005 s, Euler without eulerdamp, pyramidal cone, impratio 100, Newton 6/6 (docs/model.md §2.5)
    * foot mass 0.0545 kg per foot (compiled value of the authors' model, docs/model.md §2.6); its inertia is that
      of a solid sphere of that mass and r = 0.0175 m (the authors' value is inferred from geoms).
  Joint / actuator order (= Unitree SDK motor order): FR, FL, RR, RL x (hip, thigh, calf).
-->
<mujoco model="go2_vs_paper">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="Euler" cone="pyramidal" impratio="100" solver="Newton"
          iterations="6" ls_iterations="6" jacobian="sparse" gravity="0 0 -9.81">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <joint armature="0.01" damping="0" frictionloss="0" limited="false"/>
    <motor gear="1" ctrllimited="false"/>
    <default class="hip"><joint axis="1 0 0"/></default>
    <default class="front_thigh"><joint axis="0 1 0"/></default>
    <default class="rear_thigh"><joint axis="0 1 0"/></default>
    <default class="calf"><joint axis="0 1 0"/></default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" mass="0" rgba="0.55 0.58 0.62 1"/>
    </default>
    <default class="collision">
      <geom type="sphere" friction="0.6 0.005 0.0001" condim="3" group="3" rgba="0.25 0.25 0.3 1"/>
      <default class="foot">
        <geom type="sphere" size="0.0175" priority="1" condim="3" friction="0.8 0.02 0.01"
              solimp="0.015 1 0.031" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.35 0.4 0.45" rgb2="0.25 0.3 0.35" width="300" height="300"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global offwidth="640" offheight="480"/>
  </visual>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" friction="5 0.2 0.1" condim="3"/>
    <body name="trunk" pos="0 0 0.32">
      <inertial pos="0.021112 0 -0.005366" quat="-0.000543471 0.713435 -0.00173769 0.700719" mass="6.921"
                diaginertia="0.107027 0.0980771 0.0244531"/>
      <joint name="root" type="free" armature="0.01" limited="false"/>
      <geom name="base_0" class="collision" size="0.057" pos="0 0 0"/>
      <geom name="base_1" class="collision" size="0.05" pos="0.285 0 0.01"/>
      <geom name="base_2" class="collision" size="0.047" pos="0.293 0 -0.06"/>
      <geom name="trunk_visual" class="visual" type="box" size="0.1881 0.04675 0.057" rgba="0.2 0.2 0.22 1"/>
      <site name="imu" pos="-0.02557 0 0.04232" size="0.01"/>
      <body name="FR_hip" pos="0.1934 -0.0465 0">
        <inertial pos="-0.0054 -0.00194 -0.000105" quat="0.498237 0.505462 0.499245 0.497014" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="FR_hip_joint" class="hip"/>
        <geom name="FR_hip" class="collision" size="0.046" pos="0 -0.08 0"/>
        <geom name="FR_hip_visual" class="visual" type="cylinder" size="0.046 0.02" pos="0 -0.08 0" quat="1 1 0 0"/>
        <body name="FR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" quat="0.551623 -0.0200632 0.0847635 0.829533" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="FR_thigh_joint" class="front_thigh"/>
          <geom name="FR_thigh" class="collision" size="0.017" pos="-0.015 0 -0.1955"/>
          <geom name="FR_thigh_visual" class="visual" type="capsule" size="0.022" fromto="0 0 0 0 0 -0.213"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 0.000622121 -0.141417" quat="0.703508 -0.00450087 0.00154099 0.710672" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="FR_calf_joint" class="calf"/>
            <geom name="FR_calf_0" class="collision" size="0.013" pos="0.01 0 -0.06"/>
            <geom name="FR_calf_1" class="collision" size="0.011" pos="0.02 0 -0.148"/>
            <geom name="FR_calf_visual" class="visual" type="capsule" size="0.013" fromto="0 0 0 -0.002 0 -0.213"/>
            <body name="FR_foot" pos="-0.002 0 -0.213">
              <inertial pos="0 0 0" mass="0.0545" diaginertia="6.68e-06 6.68e-06 6.68e-06"/>
              <geom name="FR" class="foot"/>
              <site name="FR" size="0.023"/>
            </body>
          </body>
        </body>
      </body>
      <body name="FL_hip" pos="0.1934 0.0465 0">
        <inertial pos="-0.0054 0.00194 -0.000105" quat="0.497014 0.499245 0.505462 0.498237" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="FL_hip_joint" class="hip"/>
        <geom name="FL_hip" class="collision" size="0.046" pos="0 0.08 0"/>
        <geom name="FL_hip_visual" class="visual" type="cylinder" size="0.046 0.02" pos="0 0.08 0" quat="1 1 0 0"/>
        <body name="FL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" quat="0.829533 0.0847635 -0.0200632 0.551623" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="FL_thigh_joint" class="front_thigh"/>
          <geom name="FL_thigh" class="collision" size="0.017" pos="-0.015 0 -0.1955"/>
          <geom name="FL_thigh_visual" class="visual" type="capsule" size="0.022" fromto="0 0 0 0 0 -0.213"/>
          <body name="FL_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 -0.000622121 -0.141417" quat="0.710672 0.00154099 -0.00450087 0.703508" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="FL_calf_joint" class="calf"/>
            <geom name="FL_calf_0" class="collision" size="0.013" pos="0.01 0 -0.06"/>
            <geom name="FL_calf_1" class="collision" size="0.011" pos="0.02 0 -0.148"/>
            <geom name="FL_calf_visual" class="visual" type="capsule" size="0.013" fromto="0 0 0 -0.002 0 -0.213"/>
            <body name="FL_foot" pos="-0.002 0 -0.213">
              <inertial pos="0 0 0" mass="0.0545" diaginertia="6.68e-06 6.68e-06 6.68e-06"/>
              <geom name="FL" class="foot"/>
              <site name="FL" size="0.023"/>
            </body>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.1934 -0.0465 0">
        <inertial pos="0.0054 -0.00194 -0.000105" quat="0.499245 0.497014 0.498237 0.505462" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="RR_hip_joint" class="hip"/>
        <geom name="RR_hip" class="collision" size="0.046" pos="0 -0.08 0"/>
        <geom name="RR_hip_visual" class="visual" type="cylinder" size="0.046 0.02" pos="0 -0.08 0" quat="1 1 0 0"/>
        <body name="RR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" quat="0.551623 -0.0200632 0.0847635 0.829533" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="RR_thigh_joint" class="rear_thigh"/>
          <geom name="RR_thigh" class="collision" size="0.017" pos="-0.015 0 -0.1955"/>
          <geom name="RR_thigh_visual" class="visual" type="capsule" size="0.022" fromto="0 0 0 0 0 -0.213"/>
          <body name="RR_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 0.000622121 -0.141417" quat="0.703508 -0.00450087 0.00154099 0.710672" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="RR_calf_joint" class="calf"/>
            <geom name="RR_calf_0" class="collision" size="0.013" pos="0.01 0 -0.06"/>
            <geom name="RR_calf_1" class="collision" size="0.011" pos="0.02 0 -0.148"/>
            <geom name="RR_calf_visual" class="visual" type="capsule" size="0.013" fromto="0 0 0 -0.002 0 -0.213"/>
            <body name="RR_foot" pos="-0.002 0 -0.213">
              <inertial pos="0 0 0" mass="0.0545" diaginertia="6.68e-06 6.68e-06 6.68e-06"/>
              <geom name="RR" class="foot"/>
              <site name="RR" size="0.023"/>
            </body>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.1934 0.0465 0">
        <inertial pos="0.0054 0.00194 -0.000105" quat="0.505462 0.498237 0.497014 0.499245" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="RL_hip_joint" class="hip"/>
        <geom name="RL_hip" class="collision" size="0.046" pos="0 0.08 0"/>
        <geom name="RL_hip_visual" class="visual" type="cylinder" size="0.046 0.02" pos="0 0.08 0" quat="1 1 0 0"/>
        <body name="RL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" quat="0.829533 0.0847635 -0.0200632 0.551623" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="RL_thigh_joint" class="rear_thigh"/>
          <geom name="RL_thigh" class="collision" size="0.017" pos="-0.015 0 -0.1955"/>
          <geom name="RL_thigh_visual" class="visual" type="capsule" size="0.022" fromto="0 0 0 0 0 -0.213"/>
          <body name="RL_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 -0.000622121 -0.141417" quat="0.710672 0.00154099 -0.00450087 0.703508" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="RL_calf_joint" class="calf"/>
            <geom name="RL_calf_0" class="collision" size="0.013" pos="0.01 0 -0.06"/>
            <geom name="RL_calf_1" class="collision" size="0.011" pos="0.02 0 -0.148"/>
            <geom name="RL_calf_visual" class="visual" type="capsule" size="0.013" fromto="0 0 0 -0.002 0 -0.213"/>
            <body name="RL_foot" pos="-0.002 0 -0.213">
              <inertial pos="0 0 0" mass="0.0545" diaginertia="6.68e-06 6.68e-06 6.68e-06"/>
              <geom name="RL" class="foot"/>
              <site name="RL" size="0.023"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- Only floor contacts exist in the authors' model (docs/model.md §2.8): exclude every pair of robot bodies. -->
    <exclude body1="trunk" body2="FR_hip"/>
    <exclude body1="trunk" body2="FR_thigh"/>
    <exclude body1="trunk" body2="FR_calf"/>
    <exclude body1="trunk" body2="FR_foot"/>
    <exclude body1="trunk" body2="FL_hip"/>
    <exclude body1="trunk" body2="FL_thigh"/>
    <exclude body1="trunk" body2="FL_calf"/>
    <exclude body1="trunk" body2="FL_foot"/>
    <exclude body1="trunk" body2="RR_hip"/>
    <exclude body1="trunk" body2="RR_thigh"/>
    <exclude body1="trunk" body2="RR_calf"/>
    <exclude body1="trunk" body2="RR_foot"/>
    <exclude body1="trunk" body2="RL_hip"/>
    <exclude body1="trunk" body2="RL_thigh"/>
    <exclude body1="trunk" body2="RL_calf"/>
    <exclude body1="trunk" body2="RL_foot"/>
    <exclude body1="FR_hip" body2="FR_thigh"/>
    <exclude body1="FR_hip" body2="FR_calf"/>
    <exclude body1="FR_hip" body2="FR_foot"/>
    <exclude body1="FR_hip" body2="FL_hip"/>
    <exclude body1="FR_hip" body2="FL_thigh"/>
    <exclude body1="FR_hip" body2="FL_calf"/>
    <exclude body1="FR_hip" body2="FL_foot"/>
    <exclude body1="FR_hip" body2="RR_hip"/>
    <exclude body1="FR_hip" body2="RR_thigh"/>
    <exclude body1="FR_hip" body2="RR_calf"/>
    <exclude body1="FR_hip" body2="RR_foot"/>
    <exclude body1="FR_hip" body2="RL_hip"/>
    <exclude body1="FR_hip" body2="RL_thigh"/>
    <exclude body1="FR_hip" body2="RL_calf"/>
    <exclude body1="FR_hip" body2="RL_foot"/>
    <exclude body1="FR_thigh" body2="FR_calf"/>
    <exclude body1="FR_thigh" body2="FR_foot"/>
    <exclude body1="FR_thigh" body2="FL_hip"/>
    <exclude body1="FR_thigh" body2="FL_thigh"/>
    <exclude body1="FR_thigh" body2="FL_calf"/>
    <exclude body1="FR_thigh" body2="FL_foot"/>
    <exclude body1="FR_thigh" body2="RR_hip"/>
    <exclude body1="FR_thigh" body2="RR_thigh"/>
    <exclude body1="FR_thigh" body2="RR_calf"/>
    <exclude body1="FR_thigh" body2="RR_foot"/>
    <exclude body1="FR_thigh" body2="RL_hip"/>
    <exclude body1="FR_thigh" body2="RL_thigh"/>
    <exclude body1="FR_thigh" body2="RL_calf"/>
    <exclude body1="FR_thigh" body2="RL_foot"/>
    <exclude body1="FR_calf" body2="FR_foot"/>
    <exclude body1="FR_calf" body2="FL_hip"/>
    <exclude body1="FR_calf" body2="FL_thigh"/>
    <exclude body1="FR_calf" body2="FL_calf"/>
    <exclude body1="FR_calf" body2="FL_foot"/>
    <exclude body1="FR_calf" body2="RR_hip"/>
    <exclude body1="FR_calf" body2="RR_thigh"/>
    <exclude body1="FR_calf" body2="RR_calf"/>
    <exclude body1="FR_calf" body2="RR_foot"/>
    <exclude body1="FR_calf" body2="RL_hip"/>
    <exclude body1="FR_calf" body2="RL_thigh"/>
    <exclude body1="FR_calf" body2="RL_calf"/>
    <exclude body1="FR_calf" body2="RL_foot"/>
    <exclude body1="FR_foot" body2="FL_hip"/>
    <exclude body1="FR_foot" body2="FL_thigh"/>
    <exclude body1="FR_foot" body2="FL_calf"/>
    <exclude body1="FR_foot" body2="FL_foot"/>
    <exclude body1="FR_foot" body2="RR_hip"/>
    <exclude body1="FR_foot" body2="RR_thigh"/>
    <exclude body1="FR_foot" body2="RR_calf"/>
    <exclude body1="FR_foot" body2="RR_foot"/>
    <exclude body1="FR_foot" body2="RL_hip"/>
    <exclude body1="FR_foot" body2="RL_thigh"/>
    <exclude body1="FR_foot" body2="RL_calf"/>
    <exclude body1="FR_foot" body2="RL_foot"/>
    <exclude body1="FL_hip" body2="FL_thigh"/>
    <exclude body1="FL_hip" body2="FL_calf"/>
    <exclude body1="FL_hip" body2="FL_foot"/>
    <exclude body1="FL_hip" body2="RR_hip"/>
    <exclude body1="FL_hip" body2="RR_thigh"/>
    <exclude body1="FL_hip" body2="RR_calf"/>
    <exclude body1="FL_hip" body2="RR_foot"/>
    <exclude body1="FL_hip" body2="RL_hip"/>
    <exclude body1="FL_hip" body2="RL_thigh"/>
    <exclude body1="FL_hip" body2="RL_calf"/>
    <exclude body1="FL_hip" body2="RL_foot"/>
    <exclude body1="FL_thigh" body2="FL_calf"/>
    <exclude body1="FL_thigh" body2="FL_foot"/>
    <exclude body1="FL_thigh" body2="RR_hip"/>
    <exclude body1="FL_thigh" body2="RR_thigh"/>
    <exclude body1="FL_thigh" body2="RR_calf"/>
    <exclude body1="FL_thigh" body2="RR_foot"/>
    <exclude body1="FL_thigh" body2="RL_hip"/>
    <exclude body1="FL_thigh" body2="RL_thigh"/>
    <exclude body1="FL_thigh" body2="RL_calf"/>
    <exclude body1="FL_thigh" body2="RL_foot"/>
    <exclude body1="FL_calf" body2="FL_foot"/>
    <exclude body1="FL_calf" body2="RR_hip"/>
    <exclude body1="FL_calf" body2="RR_thigh"/>
    <exclude body1="FL_calf" body2="RR_calf"/>
    <exclude body1="FL_calf" body2="RR_foot"/>
    <exclude body1="FL_calf" body2="RL_hip"/>
    <exclude body1="FL_calf" body2="RL_thigh"/>
    <exclude body1="FL_calf" body2="RL_calf"/>
    <exclude body1="FL_calf" body2="RL_foot"/>
    <exclude body1="FL_foot" body2="RR_hip"/>
    <exclude body1="FL_foot" body2="RR_thigh"/>
    <exclude body1="FL_foot" body2="RR_calf"/>
    <exclude body1="FL_foot" body2="RR_foot"/>
    <exclude body1="FL_foot" body2="RL_hip"/>
    <exclude body1="FL_foot" body2="RL_thigh"/>
    <exclude body1="FL_foot" body2="RL_calf"/>
    <exclude body1="FL_foot" body2="RL_foot"/>
    <exclude body1="RR_hip" body2="RR_thigh"/>
    <exclude body1="RR_hip" body2="RR_calf"/>
    <exclude body1="RR_hip" body2="RR_foot"/>
    <exclude body1="RR_hip" body2="RL_hip"/>
    <exclude body1="RR_hip" body2="RL_thigh"/>
    <exclude body1="RR_hip" body2="RL_calf"/>
    <exclude body1="RR_hip" body2="RL_foot"/>
    <exclude body1="RR_thigh" body2="RR_calf"/>
    <exclude body1="RR_thigh" body2="RR_foot"/>
    <exclude body1="RR_thigh" body2="RL_hip"/>
    <exclude body1="RR_thigh" body2="RL_thigh"/>
    <exclude body1="RR_thigh" body2="RL_calf"/>
    <exclude body1="RR_thigh" body2="RL_foot"/>
    <exclude body1="RR_calf" body2="RR_foot"/>
    <exclude body1="RR_calf" body2="RL_hip"/>
    <exclude body1="RR_calf" body2="RL_thigh"/>
    <exclude body1="RR_calf" body2="RL_calf"/>
    <exclude body1="RR_calf" body2="RL_foot"/>
    <exclude body1="RR_foot" body2="RL_hip"/>
    <exclude body1="RR_foot" body2="RL_thigh"/>
    <exclude body1="RR_foot" body2="RL_calf"/>
    <exclude body1="RR_foot" body2="RL_foot"/>
    <exclude body1="RL_hip" body2="RL_thigh"/>
    <exclude body1="RL_hip" body2="RL_calf"/>
    <exclude body1="RL_hip" body2="RL_foot"/>
    <exclude body1="RL_thigh" body2="RL_calf"/>
    <exclude body1="RL_thigh" body2="RL_foot"/>
    <exclude body1="RL_calf" body2="RL_foot"/>
  </contact>

  <actuator>
    <motor name="FR_hip" joint="FR_hip_joint"/>
    <motor name="FR_thigh" joint="FR_thigh_joint"/>
    <motor name="FR_calf" joint="FR_calf_joint"/>
    <motor name="FL_hip" joint="FL_hip_joint"/>
    <motor name="FL_thigh" joint="FL_thigh_joint"/>
    <motor name="FL_calf" joint="FL_calf_joint"/>
    <motor name="RR_hip" joint="RR_hip_joint"/>
    <motor name="RR_thigh" joint="RR_thigh_joint"/>
    <motor name="RR_calf" joint="RR_calf_joint"/>
    <motor name="RL_hip" joint="RL_hip_joint"/>
    <motor name="RL_thigh" joint="RL_thigh_joint"/>
    <motor name="RL_calf" joint="RL_calf_joint"/>
    <motor name="f_x" joint="root" gear="1 0 0 0 0 0"/>
    <motor name="f_y" joint="root" gear="0 1 0 0 0 0"/>
  </actuator>

  <keyframe>
    <key name="default" qpos="0 0 0.32 1 0 0 0  -0.1 0.8 -1.5  0.1 0.8 -1.5  -0.1 1.0 -1.5  0.1 1.0 -1.5"/>
  </keyframe>
</mujoco>
