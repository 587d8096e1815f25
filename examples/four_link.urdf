<?xml version="1.0"?>
<!-- A planar 4-link arm on a free-floating spacecraft, for spacerobot.model.urdf.load_urdf.
     Joints rotate about z; joints and CoMs lie on each link's x axis (theory.md §1).
     A star tracker is lumped into the base and a gripper into link 4 by fixed joints;
     the gripper frame is the tip. -->
<robot name="four_link">
  <link name="bus">
    <inertial><origin xyz="0 0 0"/><mass value="1200"/><inertia ixx="6000" iyy="6000" izz="6000" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="star_tracker">
    <inertial><origin xyz="0 0 0"/><mass value="8"/><inertia ixx="0.05" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="tracker_mount" type="fixed">
    <parent link="bus"/><child link="star_tracker"/><origin xyz="-0.8 0 0"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0.2 0 0"/><mass value="30"/><inertia ixx="0.4" iyy="0.4" izz="0.4" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="bus"/><child link="upper_arm"/><origin xyz="0.6 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="200" velocity="0.5"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.4 0 0"/><mass value="20"/><inertia ixx="0.9" iyy="0.9" izz="0.9" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/><origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="150" velocity="0.5"/>
  </joint>
  <link name="wrist">
    <inertial><origin xyz="0.3 0 0"/><mass value="15"/><inertia ixx="0.5" iyy="0.5" izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="wrist_pitch" type="revolute">
    <parent link="forearm"/><child link="wrist"/><origin xyz="0.8 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="100" velocity="0.5"/>
  </joint>
  <link name="hand">
    <inertial><origin xyz="0.15 0 0"/><mass value="6"/><inertia ixx="0.05" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="wrist_roll" type="revolute">
    <parent link="wrist"/><child link="hand"/><origin xyz="0.6 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="50" velocity="0.5"/>
  </joint>
  <link name="gripper">
    <inertial><origin xyz="0 0 0"/><mass value="4"/><inertia ixx="0.02" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="gripper_mount" type="fixed">
    <parent link="hand"/><child link="gripper"/><origin xyz="0.3 0 0"/>
  </joint>
</robot>
