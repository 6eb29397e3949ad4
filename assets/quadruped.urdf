<?xml version="1.0"?>
<!-- haptic-foothold quadruped: our own ANYmal-like robot, written from public facts
     (ANYmal B: about 30 kg, thigh about 0.25 m, shank about 0.33 m, sphere feet of
     radius about 0.03 m, joint torque limits 80 N m, hip ab/ad, hip flexion and knee).
     Total mass 35.0 kg: trunk 19.0 kg, per leg hip 1.6 + thigh 1.7 + shank 0.55 + foot 0.15 kg.
     Inertias are those of boxes, cylinders and spheres of the stated size and mass
     (positive definite, triangle inequality holds). No meshes: primitive visuals only.
     Nominal stance: HAA 0, HFE +0.6 (front) / -0.6 (hind), KFE -1.2 (front) / +1.2 (hind);
     the trunk is then about 0.48 m above the foot centres. -->
<robot name="haptic_quadruped">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="19.0"/>
      <!-- box 0.53 x 0.27 x 0.20 m -->
      <inertia ixx="0.178758" ixy="0" ixz="0" iyy="0.508092" iyz="0" izz="0.560183"/>
    </inertial>
    <visual><geometry><box size="0.53 0.27 0.20"/></geometry></visual>
    <collision><geometry><box size="0.53 0.27 0.20"/></geometry></collision>
  </link>

  <!-- leg LF -->
  <link name="LF_HIP">
    <inertial>
      <origin xyz="0.03 0.02 0" rpy="0 0 0"/>
      <mass value="1.6"/>
      <!-- box 0.08 x 0.08 x 0.10 m -->
      <inertia ixx="0.002187" ixy="0" ixz="0" iyy="0.002187" iyz="0" izz="0.001707"/>
    </inertial>
    <visual><geometry><cylinder radius="0.045" length="0.08"/></geometry></visual>
  </link>
  <link name="LF_THIGH">
    <inertial>
      <!-- cylinder r 0.04 m, 0.25 m long, axis along the thigh (z), tilted by 0.1 rad about x -->
      <origin xyz="0 0.01 -0.10" rpy="0.1 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.009534" ixy="0" ixz="0" iyy="0.009534" iyz="0" izz="0.00136"/>
    </inertial>
    <visual><origin xyz="0 0 -0.125"/><geometry><cylinder radius="0.04" length="0.25"/></geometry></visual>
  </link>
  <link name="LF_SHANK">
    <inertial>
      <!-- cylinder r 0.02 m, 0.33 m long -->
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <mass value="0.55"/>
      <inertia ixx="0.005046" ixy="0" ixz="0" iyy="0.005046" iyz="0" izz="0.00011"/>
    </inertial>
    <visual><origin xyz="0 0 -0.165"/><geometry><cylinder radius="0.02" length="0.33"/></geometry></visual>
  </link>
  <link name="LF_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.15"/>
      <!-- solid sphere r 0.03 m -->
      <inertia ixx="0.000054" ixy="0" ixz="0" iyy="0.000054" iyz="0" izz="0.000054"/>
    </inertial>
    <visual><geometry><sphere radius="0.03"/></geometry></visual>
    <collision><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="LF_HAA" type="revolute">
    <origin xyz="0.277 0.116 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="LF_HIP"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="80" velocity="12"/>
  </joint>
  <joint name="LF_HFE" type="revolute">
    <origin xyz="0.06 0.08 0" rpy="0 0 0"/>
    <parent link="LF_HIP"/>
    <child link="LF_THIGH"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="80" velocity="12"/>
  </joint>
  <joint name="LF_KFE" type="revolute">
    <origin xyz="0 0.02 -0.25" rpy="0 0 0"/>
    <parent link="LF_THIGH"/>
    <child link="LF_SHANK"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="-0.1" effort="80" velocity="12"/>
  </joint>
  <joint name="LF_FOOT_FIXED" type="fixed">
    <origin xyz="0 0 -0.33" rpy="0 0 0"/>
    <parent link="LF_SHANK"/>
    <child link="LF_FOOT"/>
  </joint>

  <!-- leg RF -->
  <link name="RF_HIP">
    <inertial>
      <origin xyz="0.03 -0.02 0" rpy="0 0 0"/>
      <mass value="1.6"/>
      <!-- box 0.08 x 0.08 x 0.10 m -->
      <inertia ixx="0.002187" ixy="0" ixz="0" iyy="0.002187" iyz="0" izz="0.001707"/>
    </inertial>
    <visual><geometry><cylinder radius="0.045" length="0.08"/></geometry></visual>
  </link>
  <link name="RF_THIGH">
    <inertial>
      <!-- cylinder r 0.04 m, 0.25 m long, axis along the thigh (z), tilted by 0.1 rad about x -->
      <origin xyz="0 -0.01 -0.10" rpy="-0.1 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.009534" ixy="0" ixz="0" iyy="0.009534" iyz="0" izz="0.00136"/>
    </inertial>
    <visual><origin xyz="0 0 -0.125"/><geometry><cylinder radius="0.04" length="0.25"/></geometry></visual>
  </link>
  <link name="RF_SHANK">
    <inertial>
      <!-- cylinder r 0.02 m, 0.33 m long -->
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <mass value="0.55"/>
      <inertia ixx="0.005046" ixy="0" ixz="0" iyy="0.005046" iyz="0" izz="0.00011"/>
    </inertial>
    <visual><origin xyz="0 0 -0.165"/><geometry><cylinder radius="0.02" length="0.33"/></geometry></visual>
  </link>
  <link name="RF_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.15"/>
      <!-- solid sphere r 0.03 m -->
      <inertia ixx="0.000054" ixy="0" ixz="0" iyy="0.000054" iyz="0" izz="0.000054"/>
    </inertial>
    <visual><geometry><sphere radius="0.03"/></geometry></visual>
    <collision><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="RF_HAA" type="revolute">
    <origin xyz="0.277 -0.116 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="RF_HIP"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="80" velocity="12"/>
  </joint>
  <joint name="RF_HFE" type="revolute">
    <origin xyz="0.06 -0.08 0" rpy="0 0 0"/>
    <parent link="RF_HIP"/>
    <child link="RF_THIGH"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="80" velocity="12"/>
  </joint>
  <joint name="RF_KFE" type="revolute">
    <origin xyz="0 -0.02 -0.25" rpy="0 0 0"/>
    <parent link="RF_THIGH"/>
    <child link="RF_SHANK"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="-0.1" effort="80" velocity="12"/>
  </joint>
  <joint name="RF_FOOT_FIXED" type="fixed">
    <origin xyz="0 0 -0.33" rpy="0 0 0"/>
    <parent link="RF_SHANK"/>
    <child link="RF_FOOT"/>
  </joint>

  <!-- leg LH -->
  <link name="LH_HIP">
    <inertial>
      <origin xyz="-0.03 0.02 0" rpy="0 0 0"/>
      <mass value="1.6"/>
      <!-- box 0.08 x 0.08 x 0.10 m -->
      <inertia ixx="0.002187" ixy="0" ixz="0" iyy="0.002187" iyz="0" izz="0.001707"/>
    </inertial>
    <visual><geometry><cylinder radius="0.045" length="0.08"/></geometry></visual>
  </link>
  <link name="LH_THIGH">
    <inertial>
      <!-- cylinder r 0.04 m, 0.25 m long, axis along the thigh (z), tilted by 0.1 rad about x -->
      <origin xyz="0 0.01 -0.10" rpy="0.1 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.009534" ixy="0" ixz="0" iyy="0.009534" iyz="0" izz="0.00136"/>
    </inertial>
    <visual><origin xyz="0 0 -0.125"/><geometry><cylinder radius="0.04" length="0.25"/></geometry></visual>
  </link>
  <link name="LH_SHANK">
    <inertial>
      <!-- cylinder r 0.02 m, 0.33 m long -->
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <mass value="0.55"/>
      <inertia ixx="0.005046" ixy="0" ixz="0" iyy="0.005046" iyz="0" izz="0.00011"/>
    </inertial>
    <visual><origin xyz="0 0 -0.165"/><geometry><cylinder radius="0.02" length="0.33"/></geometry></visual>
  </link>
  <link name="LH_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.15"/>
      <!-- solid sphere r 0.03 m -->
      <inertia ixx="0.000054" ixy="0" ixz="0" iyy="0.000054" iyz="0" izz="0.000054"/>
    </inertial>
    <visual><geometry><sphere radius="0.03"/></geometry></visual>
    <collision><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="LH_HAA" type="revolute">
    <origin xyz="-0.277 0.116 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="LH_HIP"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="80" velocity="12"/>
  </joint>
  <joint name="LH_HFE" type="revolute">
    <origin xyz="-0.06 0.08 0" rpy="0 0 0"/>
    <parent link="LH_HIP"/>
    <child link="LH_THIGH"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="80" velocity="12"/>
  </joint>
  <joint name="LH_KFE" type="revolute">
    <origin xyz="0 0.02 -0.25" rpy="0 0 0"/>
    <parent link="LH_THIGH"/>
    <child link="LH_SHANK"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.1" upper="2.6" effort="80" velocity="12"/>
  </joint>
  <joint name="LH_FOOT_FIXED" type="fixed">
    <origin xyz="0 0 -0.33" rpy="0 0 0"/>
    <parent link="LH_SHANK"/>
    <child link="LH_FOOT"/>
  </joint>

  <!-- leg RH -->
  <link name="RH_HIP">
    <inertial>
      <origin xyz="-0.03 -0.02 0" rpy="0 0 0"/>
      <mass value="1.6"/>
      <!-- box 0.08 x 0.08 x 0.10 m -->
      <inertia ixx="0.002187" ixy="0" ixz="0" iyy="0.002187" iyz="0" izz="0.001707"/>
    </inertial>
    <visual><geometry><cylinder radius="0.045" length="0.08"/></geometry></visual>
  </link>
  <link name="RH_THIGH">
    <inertial>
      <!-- cylinder r 0.04 m, 0.25 m long, axis along the thigh (z), tilted by 0.1 rad about x -->
      <origin xyz="0 -0.01 -0.10" rpy="-0.1 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.009534" ixy="0" ixz="0" iyy="0.009534" iyz="0" izz="0.00136"/>
    </inertial>
    <visual><origin xyz="0 0 -0.125"/><geometry><cylinder radius="0.04" length="0.25"/></geometry></visual>
  </link>
  <link name="RH_SHANK">
    <inertial>
      <!-- cylinder r 0.02 m, 0.33 m long -->
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <mass value="0.55"/>
      <inertia ixx="0.005046" ixy="0" ixz="0" iyy="0.005046" iyz="0" izz="0.00011"/>
    </inertial>
    <visual><origin xyz="0 0 -0.165"/><geometry><cylinder radius="0.02" length="0.33"/></geometry></visual>
  </link>
  <link name="RH_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.15"/>
      <!-- solid sphere r 0.03 m -->
      <inertia ixx="0.000054" ixy="0" ixz="0" iyy="0.000054" iyz="0" izz="0.000054"/>
    </inertial>
    <visual><geometry><sphere radius="0.03"/></geometry></visual>
    <collision><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="RH_HAA" type="revolute">
    <origin xyz="-0.277 -0.116 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="RH_HIP"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="80" velocity="12"/>
  </joint>
  <joint name="RH_HFE" type="revolute">
    <origin xyz="-0.06 -0.08 0" rpy="0 0 0"/>
    <parent link="RH_HIP"/>
    <child link="RH_THIGH"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="80" velocity="12"/>
  </joint>
  <joint name="RH_KFE" type="revolute">
    <origin xyz="0 -0.02 -0.25" rpy="0 0 0"/>
    <parent link="RH_THIGH"/>
    <child link="RH_SHANK"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.1" upper="2.6" effort="80" velocity="12"/>
  </joint>
  <joint name="RH_FOOT_FIXED" type="fixed">
    <origin xyz="0 0 -0.33" rpy="0 0 0"/>
    <parent link="RH_SHANK"/>
    <child link="RH_FOOT"/>
  </joint>
</robot>
