<?xml version="1.0"?>
<!-- Test chain for spacerobot.model.urdf: a 3-link planar arm on a free-floating base.
     Fixed joints lump a solar panel into the base, a motor into link 2 and a
     gripper (the tip) into link 3.  All numbers are short binary fractions, so
     the lumped parameters are exact (tests/test_urdf.py):
       base : m = 60 + 4 = 64, CoM x = -4/64 = -0.0625, izz = 30 + 60*0.0625^2 + 0.5 + 4*0.9375^2 = 34.25
       l0   = 0.4375 + 0.0625 = 0.5
       link2: m = 4 + 4 = 8, b = 0.75, izz = 0.25 + 4*0.25^2 + 0.0625 + 4*0.25^2 = 0.8125
       link3: m = 2 + 2 = 4, b = 0.375, izz = 0.03125 + 2*0.125^2 + 0.0625 + 2*0.125^2 = 0.15625, l3 = 0.5 -->
<robot name="three_link_lumped">
  <link name="base">
    <inertial><origin xyz="0 0 0"/><mass value="60"/><inertia ixx="30" iyy="30" izz="30" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="panel">
    <inertial><origin xyz="0 0 0"/><mass value="4"/><inertia ixx="0.5" iyy="0.5" izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="panel_mount" type="fixed">
    <parent link="base"/><child link="panel"/><origin xyz="-1 0 0" rpy="0 0 0"/>
  </joint>

  <link name="link1">
    <inertial><origin xyz="0.25 0 0"/><mass value="8"/><inertia ixx="0.125" iyy="0.125" izz="0.125" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="link1"/><origin xyz="0.4375 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="100" velocity="1"/>
  </joint>

  <link name="link2">
    <inertial><origin xyz="0.5 0 0"/><mass value="4"/><inertia ixx="0.25" iyy="0.25" izz="0.25" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="j2" type="continuous">
    <parent link="link1"/><child link="link2"/><origin xyz="0.75 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="motor">
    <inertial><origin xyz="0 0 0"/><mass value="4"/><inertia ixx="0.0625" iyy="0.0625" izz="0.0625" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="motor_mount" type="fixed">
    <parent link="link2"/><child link="motor"/><origin xyz="1 0 0"/>
  </joint>

  <link name="link3">
    <inertial><origin xyz="0.25 0 0"/><mass value="2"/><inertia ixx="0.03125" iyy="0.03125" izz="0.03125" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="j3" type="revolute">
    <parent link="link2"/><child link="link3"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="100" velocity="1"/>
  </joint>
  <link name="gripper">
    <inertial><origin xyz="0 0 0"/><mass value="2"/><inertia ixx="0.0625" iyy="0.0625" izz="0.0625" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="tool" type="fixed">
    <parent link="link3"/><child link="gripper"/><origin xyz="0.5 0 0"/>
  </joint>
</robot>
