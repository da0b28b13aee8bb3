<!--
  pcrl MO-Hopper: a planar one-legged robot (torso, thigh, leg, foot; 15.82 kg) on a
  plane. Root: x slide, z slide (ref 1.25, so qpos[1] is the torso height) and a y hinge.
  Three motors of gear 200 drive the thigh, leg and foot hinges. Written for pcrl from the
  geometry of Gymnasium's Hopper-v5 model (body-local coordinates, angles in radians) so
  that the compiled model is identical to it; the odd-looking lengths such as
  0.19999999999999996 are the exact doubles of that compiled model.
-->
<mujoco model="pcrl_mo_hopper">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.002" integrator="RK4"/>

  <default>
    <joint limited="true" armature="1" damping="1"/>
    <geom type="capsule" contype="1" conaffinity="1" condim="1" margin="0.001" solref="0.02 1"
          solimp="0.8 0.8 0.01" rgba="0.8 0.6 0.4 1"/>
    <default class="root">
      <joint limited="false" armature="0" damping="0" stiffness="0"/>
    </default>
    <default class="limb">
      <joint type="hinge" axis="0 -1 0"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 1.3" dir="0 0 -1.3" directional="true" diffuse="1 1 1" specular="0.1 0.1 0.1"/>
    <geom name="floor" type="plane" size="20 20 0.125" condim="3" rgba="0.8 0.9 0.8 1"/>

    <body name="torso" pos="0 0 1.25">
      <camera name="track" mode="trackcom" pos="0 -3 -0.25" xyaxes="1 0 0 0 0 1"/>
      <joint name="rootx" class="root" type="slide" axis="1 0 0" pos="0 0 -1.25"/>
      <joint name="rootz" class="root" type="slide" axis="0 0 1" pos="0 0 -1.25" ref="1.25"/>
      <joint name="rooty" class="root" type="hinge" axis="0 1 0"/>
      <geom name="torso_geom" size="0.05 0.19999999999999996" friction="0.9"/>

      <body name="thigh" pos="0 0 -0.19999999999999996" childclass="limb">
        <!-- thigh and leg hinges: [-150, 0] degrees -->
        <joint name="thigh_joint" range="-2.6179938779914944 0"/>
        <geom name="thigh_geom" pos="0 0 -0.22500000000000009" size="0.05 0.22500000000000003" friction="0.9"/>

        <body name="leg" pos="0 0 -0.70000000000000007">
          <joint name="leg_joint" pos="0 0 0.25" range="-2.6179938779914944 0"/>
          <geom name="leg_geom" size="0.04 0.25" friction="0.9"/>

          <body name="foot" pos="0.13 0 -0.35">
            <!-- foot hinge: [-45, 45] degrees; the foot capsule lies along x -->
            <joint name="foot_joint" pos="-0.13 0 0.1" range="-0.7853981633974483 0.7853981633974483"/>
            <geom name="foot_geom" pos="-0.065 0 0.1" quat="0.70710678118654757 0 -0.70710678118654746 0"
                  size="0.06 0.195" friction="2"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="thigh" joint="thigh_joint" gear="200" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="leg" joint="leg_joint" gear="200" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="foot" joint="foot_joint" gear="200" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
