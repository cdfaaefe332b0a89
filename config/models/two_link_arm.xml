<!-- A planar two-link arm hanging under gravity, a motor on each joint: the shipped example
     robot of docs/robots.md (config/robot_two_link_arm.yaml plays a two-player game on it).
     Two hinges about y; capsule links of 1 kg and 0.5 m; joint damping 0.5 N m s/rad; motors
     of gear 1 limited to +-5 N m; MuJoCo's RK4 integrator at 1 ms (its default Euler integrates the joint damping implicitly, which the
     players' model x' = f(x) + g u of a continuous-time plant does not describe).
     q = 0 is the arm hanging straight down, the stable equilibrium the game is played about. -->
<mujoco model="two_link_arm">
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="RK4"/>
  <default>
    <joint type="hinge" axis="0 1 0" damping="0.5"/>
    <geom type="capsule" size="0.04" mass="1" contype="0" conaffinity="0"/>
    <motor gear="1" ctrllimited="true" ctrlrange="-5 5"/>
  </default>
  <worldbody>
    <body name="upper_arm" pos="0 0 0">
      <joint name="shoulder"/>
      <geom fromto="0 0 0 0 0 -0.5"/>
      <body name="forearm" pos="0 0 -0.5">
        <joint name="elbow"/>
        <geom fromto="0 0 0 0 0 -0.5"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_motor" joint="shoulder"/>
    <motor name="elbow_motor" joint="elbow"/>
  </actuator>
</mujoco>
