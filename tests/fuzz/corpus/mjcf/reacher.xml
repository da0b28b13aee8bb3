<!--
  pcrl MO-Reacher: a planar two-link arm (links of 0.1 m, fingertip 0.11 m past the elbow)
  driven by two motors, with four fixed target markers. Only the arm moves: the targets
  sit on slide joints whose positions the env sets at reset and whose velocities it zeroes.
  Nothing collides (contype 0 on every geom). Written for pcrl from the geometry of
  MO-Gymnasium's mo-reacher-v5 so that the compiled model is identical to it.
-->
<mujoco model="pcrl_mo_reacher">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81"/>

  <default>
    <joint limited="true" armature="1" damping="1"/>
    <geom contype="0" friction="1 0.1 0.1" rgba="0.7 0.7 0 1"/>
    <default class="wall">
      <geom type="capsule" size="0.02" conaffinity="0" rgba="0.9 0.4 0.6 1"/>
    </default>
    <default class="target">
      <joint type="slide" limited="true" range="-0.27 0.27" armature="0" damping="0" stiffness="0"/>
      <geom type="sphere" size="0.009" contype="0" conaffinity="0" rgba="0.9 0.2 0.2 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" diffuse="0.5 0.5 0.5"/>
    <!-- arena: a floor and four low walls, all visual -->
    <geom name="ground" type="plane" size="1 1 10" contype="0" conaffinity="0" rgba="1 1 1 1"/>
    <geom name="sideS" class="wall" fromto="-0.3 -0.3 0.01 0.3 -0.3 0.01"/>
    <geom name="sideE" class="wall" fromto="0.3 -0.3 0.01 0.3 0.3 0.01"/>
    <geom name="sideN" class="wall" fromto="-0.3 0.3 0.01 0.3 0.3 0.01"/>
    <geom name="sideW" class="wall" fromto="-0.3 -0.3 0.01 -0.3 0.3 0.01"/>
    <geom name="root" type="cylinder" size="0.011" fromto="0 0 0 0 0 0.02" contype="0" conaffinity="0"
          rgba="0.9 0.4 0.6 1"/>

    <!-- the arm: shoulder (unlimited), elbow (+-3 rad), fingertip -->
    <body name="body0" pos="0 0 0.01">
      <geom name="link0" type="capsule" size="0.01" fromto="0 0 0 0.1 0 0" rgba="0 0.4 0.6 1"/>
      <joint name="joint0" type="hinge" axis="0 0 1" limited="false"/>
      <body name="body1" pos="0.1 0 0">
        <joint name="joint1" type="hinge" axis="0 0 1" range="-3 3"/>
        <geom name="link1" type="capsule" size="0.01" fromto="0 0 0 0.1 0 0" rgba="0 0.4 0.6 1"/>
        <body name="fingertip" pos="0.11 0 0">
          <geom name="fingertip" type="sphere" size="0.01" contype="0" rgba="0 0.8 0.6 1"/>
        </body>
      </body>
    </body>

    <!-- four targets; the env puts them at (+-0.14, 0) and (0, +-0.14) -->
    <body name="target1" pos="0.1 -0.1 0.01" childclass="target">
      <joint name="target1_x" axis="1 0 0" ref="0.1"/>
      <joint name="target1_y" axis="0 1 0" ref="-0.1"/>
      <geom name="target1"/>
    </body>
    <body name="target2" pos="0.1 -0.1 0.01" childclass="target">
      <joint name="target2_x" axis="1 0 0" ref="0.1"/>
      <joint name="target2_y" axis="0 1 0" ref="-0.1"/>
      <geom name="target2"/>
    </body>
    <body name="target3" pos="0.1 -0.1 0.01" childclass="target">
      <joint name="target3_x" axis="1 0 0" ref="0.1"/>
      <joint name="target3_y" axis="0 1 0" ref="-0.1"/>
      <geom name="target3"/>
    </body>
    <body name="target4" pos="0.1 -0.1 0.01" childclass="target">
      <joint name="target4_x" axis="1 0 0" ref="0.1"/>
      <joint name="target4_y" axis="0 1 0" ref="-0.1"/>
      <geom name="target4"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="shoulder" joint="joint0" gear="200" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="elbow" joint="joint1" gear="200" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
