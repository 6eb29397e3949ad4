<?xml version="1.0"?>
<!-- haptic-foothold compact: a Unitree-class (A1/Go1-like) quadruped, written from public facts
     (Unitree A1/Go1: about 12-13 kg, trunk about 0.267 x 0.194 x 0.114 m, hip ab/ad axes about
     0.183 m ahead of / behind and 0.047 m beside the trunk centre, thigh link 0.08 m outboard of
     the hip axis, thigh 0.213 m, calf 0.213 m, sphere feet of radius 0.02 m, 33.5 N m and
     21 rad/s on every joint, A1 joint ranges).
     Total mass 13.72 kg: trunk 6.0 kg, per leg hip 0.7 + thigh 1.0 + calf 0.17 + foot 0.06 kg.
     Inertias are those of boxes, cylinders and spheres of the stated size and mass
     (positive definite, triangle inequality holds). No meshes: primitive visuals only.
     Naming and structure as Unitree's descriptions: a massless root link `base` fixed to the
     `trunk` (mass and collision box), joints FL_hip_joint / FL_thigh_joint / FL_calf_joint,
     links FL_hip / FL_thigh / FL_calf / FL_foot (FL, FR, RL, RR), fixed joints FL_foot_fixed.
     All four knees bend the same way (calf angle negative on every leg, the knee
     behind the hip), unlike assets/quadruped.urdf whose hind knees bend the other way.
     Nominal stance: hip 0, thigh +0.8, calf -1.5; the foot centres are then 0.311 m below
     the hip axes and 0.016 m behind them. -->
<robot name="haptic_compact">
  <!-- massless root: the floating base frame B -->
  <link name="base"/>
  <joint name="floating_base" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="trunk"/>
  </joint>
  <link name="trunk">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="6.0"/>
      <!-- box 0.267 x 0.194 x 0.114 m -->
      <inertia ixx="0.025316" ixy="0" ixz="0" iyy="0.0421425" iyz="0" izz="0.0544625"/>
    </inertial>
    <visual><geometry><box size="0.267 0.194 0.114"/></geometry></visual>
    <collision><geometry><box size="0.267 0.194 0.114"/></geometry></collision>
  </link>

  <!-- leg FL -->
  <link name="FL_hip">
    <inertial>
      <!-- cylinder r 0.046 m, 0.08 m long, axis along y, from the hip axis to the thigh joint -->
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.0007436" ixy="0" ixz="0" iyy="0.0007406" iyz="0" izz="0.0007436"/>
    </inertial>
    <visual><origin xyz="0 0.04 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.046" length="0.08"/></geometry></visual>
  </link>
  <link name="FL_thigh">
    <inertial>
      <!-- box 0.04 x 0.03 x 0.213 m -->
      <origin xyz="0 0 -0.1065" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0038557" ixy="0" ixz="0" iyy="0.0039141" iyz="0" izz="0.0002083"/>
    </inertial>
    <visual><origin xyz="0 0 -0.1065"/><geometry><box size="0.04 0.03 0.213"/></geometry></visual>
  </link>
  <link name="FL_calf">
    <inertial>
      <!-- cylinder r 0.012 m, 0.213 m long -->
      <origin xyz="0 0 -0.1065" rpy="0 0 0"/>
      <mass value="0.17"/>
      <inertia ixx="0.0006488" ixy="0" ixz="0" iyy="0.0006488" iyz="0" izz="0.0000122"/>
    </inertial>
    <visual><origin xyz="0 0 -0.1065"/><geometry><cylinder radius="0.012" length="0.213"/></geometry></visual>
  </link>
  <link name="FL_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <!-- solid sphere r 0.02 m -->
      <inertia ixx="0.0000096" ixy="0" ixz="0" iyy="0.0000096" iyz="0" izz="0.0000096"/>
    </inertial>
    <visual><geometry><sphere radius="0.02"/></geometry></visual>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="FL_hip_joint" type="revolute">
    <origin xyz="0.183 0.047 0" rpy="0 0 0"/>
    <parent link="trunk"/>
    <child link="FL_hip"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.80" upper="0.80" effort="33.5" velocity="21"/>
  </joint>
  <joint name="FL_thigh_joint" type="revolute">
    <origin xyz="0 0.08 0" rpy="0 0 0"/>
    <parent link="FL_hip"/>
    <child link="FL_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.05" upper="4.19" effort="33.5" velocity="21"/>
  </joint>
  <joint name="FL_calf_joint" type="revolute">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="FL_thigh"/>
    <child link="FL_calf"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.70" upper="-0.92" effort="33.5" velocity="21"/>
  </joint>
  <joint name="FL_foot_fixed" type="fixed">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="FL_calf"/>
    <child link="FL_foot"/>
  </joint>

  <!-- leg FR -->
  <link name="FR_hip">
    <inertial>
      <!-- cylinder r 0.046 m, 0.08 m long, axis along y, from the hip axis to the thigh joint -->
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.0007436" ixy="0" ixz="0" iyy="0.0007406" iyz="0" izz="0.0007436"/>
    </inertial>
    <visual><origin xyz="0 -0.04 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.046" length="0.08"/></geometry></visual>
  </link>
  <link name="FR_thigh">
    <inertial>
      <!-- box 0.04 x 0.03 x 0.213 m -->
      <origin xyz="0 0 -0.1065" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0038557" ixy="0" ixz="0" iyy="0.0039141" iyz="0" izz="0.0002083"/>
    </inertial>
    <visual><origin xyz="0 0 -0.1065"/><geometry><box size="0.04 0.03 0.213"/></geometry></visual>
  </link>
  <link name="FR_calf">
    <inertial>
      <!-- cylinder r 0.012 m, 0.213 m long -->
      <origin xyz="0 0 -0.1065" rpy="0 0 0"/>
      <mass value="0.17"/>
      <inertia ixx="0.0006488" ixy="0" ixz="0" iyy="0.0006488" iyz="0" izz="0.0000122"/>
    </inertial>
    <visual><origin xyz="0 0 -0.1065"/><geometry><cylinder radius="0.012" length="0.213"/></geometry></visual>
  </link>
  <link name="FR_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <!-- solid sphere r 0.02 m -->
      <inertia ixx="0.0000096" ixy="0" ixz="0" iyy="0.0000096" iyz="0" izz="0.0000096"/>
    </inertial>
    <visual><geometry><sphere radius="0.02"/></geometry></visual>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="FR_hip_joint" type="revolute">
    <origin xyz="0.183 -0.047 0" rpy="0 0 0"/>
    <parent link="trunk"/>
    <child link="FR_hip"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.80" upper="0.80" effort="33.5" velocity="21"/>
  </joint>
  <joint name="FR_thigh_joint" type="revolute">
    <origin xyz="0 -0.08 0" rpy="0 0 0"/>
    <parent link="FR_hip"/>
    <child link="FR_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.05" upper="4.19" effort="33.5" velocity="21"/>
  </joint>
  <joint name="FR_calf_joint" type="revolute">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="FR_thigh"/>
    <child link="FR_calf"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.70" upper="-0.92" effort="33.5" velocity="21"/>
  </joint>
  <joint name="FR_foot_fixed" type="fixed">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="FR_calf"/>
    <child link="FR_foot"/>
  </joint>

  <!-- leg RL -->
  <link name="RL_hip">
    <inertial>
      <!-- cylinder r 0.046 m, 0.08 m long, axis along y, from the hip axis to the thigh joint -->
      <origin xyz="0 0.04 0" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.0007436" ixy="0" ixz="0" iyy="0.0007406" iyz="0" izz="0.0007436"/>
    </inertial>
    <visual><origin xyz="0 0.04 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.046" length="0.08"/></geometry></visual>
  </link>
  <link name="RL_thigh">
    <inertial>
      <!-- box 0.04 x 0.03 x 0.213 m -->
      <origin xyz="0 0 -0.1065" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0038557" ixy="0" ixz="0" iyy="0.0039141" iyz="0" izz="0.0002083"/>
    </inertial>
    <visual><origin xyz="0 0 -0.1065"/><geometry><box size="0.04 0.03 0.213"/></geometry></visual>
  </link>
  <link name="RL_calf">
    <inertial>
      <!-- cylinder r 0.012 m, 0.213 m long -->
      <origin xyz="0 0 -0.1065" rpy="0 0 0"/>
      <mass value="0.17"/>
      <inertia ixx="0.0006488" ixy="0" ixz="0" iyy="0.0006488" iyz="0" izz="0.0000122"/>
    </inertial>
    <visual><origin xyz="0 0 -0.1065"/><geometry><cylinder radius="0.012" length="0.213"/></geometry></visual>
  </link>
  <link name="RL_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <!-- solid sphere r 0.02 m -->
      <inertia ixx="0.0000096" ixy="0" ixz="0" iyy="0.0000096" iyz="0" izz="0.0000096"/>
    </inertial>
    <visual><geometry><sphere radius="0.02"/></geometry></visual>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="RL_hip_joint" type="revolute">
    <origin xyz="-0.183 0.047 0" rpy="0 0 0"/>
    <parent link="trunk"/>
    <child link="RL_hip"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.80" upper="0.80" effort="33.5" velocity="21"/>
  </joint>
  <joint name="RL_thigh_joint" type="revolute">
    <origin xyz="0 0.08 0" rpy="0 0 0"/>
    <parent link="RL_hip"/>
    <child link="RL_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.05" upper="4.19" effort="33.5" velocity="21"/>
  </joint>
  <joint name="RL_calf_joint" type="revolute">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="RL_thigh"/>
    <child link="RL_calf"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.70" upper="-0.92" effort="33.5" velocity="21"/>
  </joint>
  <joint name="RL_foot_fixed" type="fixed">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="RL_calf"/>
    <child link="RL_foot"/>
  </joint>

  <!-- leg RR -->
  <link name="RR_hip">
    <inertial>
      <!-- cylinder r 0.046 m, 0.08 m long, axis along y, from the hip axis to the thigh joint -->
      <origin xyz="0 -0.04 0" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.0007436" ixy="0" ixz="0" iyy="0.0007406" iyz="0" izz="0.0007436"/>
    </inertial>
    <visual><origin xyz="0 -0.04 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.046" length="0.08"/></geometry></visual>
  </link>
  <link name="RR_thigh">
    <inertial>
      <!-- box 0.04 x 0.03 x 0.213 m -->
      <origin xyz="0 0 -0.1065" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0038557" ixy="0" ixz="0" iyy="0.0039141" iyz="0" izz="0.0002083"/>
    </inertial>
    <visual><origin xyz="0 0 -0.1065"/><geometry><box size="0.04 0.03 0.213"/></geometry></visual>
  </link>
  <link name="RR_calf">
    <inertial>
      <!-- cylinder r 0.012 m, 0.213 m long -->
      <origin xyz="0 0 -0.1065" rpy="0 0 0"/>
      <mass value="0.17"/>
      <inertia ixx="0.0006488" ixy="0" ixz="0" iyy="0.0006488" iyz="0" izz="0.0000122"/>
    </inertial>
    <visual><origin xyz="0 0 -0.1065"/><geometry><cylinder radius="0.012" length="0.213"/></geometry></visual>
  </link>
  <link name="RR_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <!-- solid sphere r 0.02 m -->
      <inertia ixx="0.0000096" ixy="0" ixz="0" iyy="0.0000096" iyz="0" izz="0.0000096"/>
    </inertial>
    <visual><geometry><sphere radius="0.02"/></geometry></visual>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="RR_hip_joint" type="revolute">
    <origin xyz="-0.183 -0.047 0" rpy="0 0 0"/>
    <parent link="trunk"/>
    <child link="RR_hip"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.80" upper="0.80" effort="33.5" velocity="21"/>
  </joint>
  <joint name="RR_thigh_joint" type="revolute">
    <origin xyz="0 -0.08 0" rpy="0 0 0"/>
    <parent link="RR_hip"/>
    <child link="RR_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.05" upper="4.19" effort="33.5" velocity="21"/>
  </joint>
  <joint name="RR_calf_joint" type="revolute">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="RR_thigh"/>
    <child link="RR_calf"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.70" upper="-0.92" effort="33.5" velocity="21"/>
  </joint>
  <joint name="RR_foot_fixed" type="fixed">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="RR_calf"/>
    <child link="RR_foot"/>
  </joint>
</robot>
