<!--
  pcrl MO-Ant: a quadruped (sphere torso of radius 0.25 at z 0.75, four two-segment legs
  on the diagonals) on a free root joint. Hip hinges about z (+-30 degrees), ankle hinges
  perpendicular to each leg (30..70 degrees, mirrored). Eight motors of gear 150, in the
  order hip_4, ankle_4, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3. The legs collide
  with the floor only (conaffinity 0 on the body). Written for pcrl from the geometry of
  Gymnasium's Ant-v5 model (angles in radians) so that the compiled model is identical.
-->
<mujoco model="pcrl_mo_ant">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.01" integrator="RK4"/>

  <default>
    <joint limited="true" armature="1" damping="1"/>
    <geom type="capsule" size="0.08" density="5" condim="3" friction="1 0.5 0.5" margin="0.01"
          conaffinity="0" rgba="0.8 0.6 0.4 1"/>
    <default class="hip">
      <joint type="hinge" axis="0 0 1" range="-0.5235987755982988 0.5235987755982988"/>
    </default>
    <default class="ankle_up">
      <joint type="hinge" range="0.5235987755982988 1.2217304763960306"/>
    </default>
    <default class="ankle_down">
      <joint type="hinge" range="-1.2217304763960306 -0.5235987755982988"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 1.3" dir="0 0 -1.3" directional="true" diffuse="1 1 1" specular="0.1 0.1 0.1"/>
    <geom name="floor" type="plane" size="40 40 40" conaffinity="1" rgba="0.8 0.9 0.8 1"/>

    <body name="torso" pos="0 0 0.75">
      <camera name="track" mode="trackcom" pos="0 -3 0.3" xyaxes="1 0 0 0 0 1"/>
      <geom name="torso_geom" type="sphere" size="0.25"/>
      <joint name="root" type="free" limited="false" armature="0" damping="0" margin="0.01"/>

      <!-- leg 1: front left, +x +y -->
      <body name="front_left_leg">
        <geom name="aux_1_geom" fromto="0 0 0 0.2 0.2 0"/>
        <body name="aux_1" pos="0.2 0.2 0">
          <joint name="hip_1" class="hip"/>
          <geom name="left_leg_geom" fromto="0 0 0 0.2 0.2 0"/>
          <body name="front_left_foot" pos="0.2 0.2 0">
            <joint name="ankle_1" class="ankle_up" axis="-1 1 0"/>
            <geom name="left_ankle_geom" fromto="0 0 0 0.4 0.4 0"/>
          </body>
        </body>
      </body>

      <!-- leg 2: front right, -x +y -->
      <body name="front_right_leg">
        <geom name="aux_2_geom" fromto="0 0 0 -0.2 0.2 0"/>
        <body name="aux_2" pos="-0.2 0.2 0">
          <joint name="hip_2" class="hip"/>
          <geom name="right_leg_geom" fromto="0 0 0 -0.2 0.2 0"/>
          <body name="front_right_foot" pos="-0.2 0.2 0">
            <joint name="ankle_2" class="ankle_down" axis="1 1 0"/>
            <geom name="right_ankle_geom" fromto="0 0 0 -0.4 0.4 0"/>
          </body>
        </body>
      </body>

      <!-- leg 3: back, -x -y -->
      <body name="back_leg">
        <geom name="aux_3_geom" fromto="0 0 0 -0.2 -0.2 0"/>
        <body name="aux_3" pos="-0.2 -0.2 0">
          <joint name="hip_3" class="hip"/>
          <geom name="back_leg_geom" fromto="0 0 0 -0.2 -0.2 0"/>
          <body name="back_foot" pos="-0.2 -0.2 0">
            <joint name="ankle_3" class="ankle_down" axis="-1 1 0"/>
            <geom name="third_ankle_geom" fromto="0 0 0 -0.4 -0.4 0"/>
          </body>
        </body>
      </body>

      <!-- leg 4: right back, +x -y -->
      <body name="right_back_leg">
        <geom name="aux_4_geom" fromto="0 0 0 0.2 -0.2 0"/>
        <body name="aux_4" pos="0.2 -0.2 0">
          <joint name="hip_4" class="hip"/>
          <geom name="rightback_leg_geom" fromto="0 0 0 0.2 -0.2 0"/>
          <body name="right_back_foot" pos="0.2 -0.2 0">
            <joint name="ankle_4" class="ankle_up" axis="1 1 0"/>
            <geom name="fourth_ankle_geom" fromto="0 0 0 0.4 -0.4 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor joint="hip_4" gear="150" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="ankle_4" gear="150" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="hip_1" gear="150" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="ankle_1" gear="150" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="hip_2" gear="150" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="ankle_2" gear="150" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="hip_3" gear="150" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="ankle_3" gear="150" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
