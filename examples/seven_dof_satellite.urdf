<?xml version="1.0"?>
<!-- A 7-DoF arm on a free-flying satellite (spatial chain, docs/theory.md §10):
     spacerobot.model.urdf.load_urdf(...) returns SpatialParams (n = 7, nq = 14, nv = 13).

     Plausible numbers, not a specific flight system.  Scale: a chaser of 1.5-2 t
     with an arm of a few metres and about 5 % of the system mass is the class of
     ETS-VII (a 2.5 t satellite with a 2 m, 6-DoF arm, NASDA 1997) and of ESA's
     e.Deorbit studies (a 7-DoF arm on a chaser of the order of 1.6 t).  Layout: an
     anthropomorphic S-R-S arm (axes z, y, z, y, z, y, z as on the LBR iiwa),
     scaled up to 3.6 m reach.
     Bodies (total 1633 kg):
       bus: 1500 kg, a 1.8 m cube, I = m (a^2 + b^2) / 12 = 810 kg m^2 per axis;
       solar array: 45 kg, 0.05 x 3.0 x 1.2 m panel on a fixed joint at y = 2.4 m;
       star tracker: 6 kg box on a fixed joint;
       joint housings: solid cylinders, I_xx = I_yy = m (3 r^2 + L^2) / 12, I_zz = m r^2 / 2;
       upper arm and forearm: thin-walled carbon tubes of r = 0.06 m, L = 1.2 m,
       I_xx = I_yy = m (6 r^2 + L^2) / 12, I_zz = m r^2;
       gripper: 8 kg on a fixed joint at the flange (kept in link 7 by the loader),
       its frame is the end effector.
     CoMs lie at mid-length along each link's z axis.
     Joint limits (<limit>, read by both loaders): angles about those of such arms, the wrist
     pitch j6 to +-2.5 rad (the capture example's path reaches 2.37 rad); j7 rolls without
     an angle limit; rates 0.2-0.5 rad/s; efforts 60-10 N m (actuator.u_max). -->
<robot name="seven_dof_satellite">
  <link name="bus">
    <inertial><origin xyz="0 0 0"/><mass value="1500"/><inertia ixx="810" ixy="0" ixz="0" iyy="810" iyz="0" izz="810"/></inertial>
  </link>
  <link name="solar_array">
    <inertial><origin xyz="0 0 0"/><mass value="45"/><inertia ixx="39.15" ixy="0" ixz="0" iyy="5.40938" iyz="0" izz="33.7594"/></inertial>
  </link>
  <joint name="array_mount" type="fixed">
    <parent link="bus"/><child link="solar_array"/><origin xyz="0 2.4 0"/>
  </joint>
  <link name="star_tracker">
    <inertial><origin xyz="0 0 0"/><mass value="6"/><inertia ixx="0.05125" ixy="0" ixz="0" iyy="0.05125" iyz="0" izz="0.04"/></inertial>
  </link>
  <joint name="tracker_mount" type="fixed">
    <parent link="bus"/><child link="star_tracker"/><origin xyz="-0.8 -0.6 0.9" rpy="0 -0.5 0"/>
  </joint>

  <link name="shoulder_yaw">
    <inertial><origin xyz="0 0 0.125"/><mass value="12"/><inertia ixx="0.0868" ixy="0" ixz="0" iyy="0.0868" iyz="0" izz="0.0486"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="bus"/><child link="shoulder_yaw"/><origin xyz="0.9 0 0.9"/><axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="60" velocity="0.2"/>
  </joint>
  <link name="shoulder_pitch">
    <inertial><origin xyz="0 0 0.125"/><mass value="10"/><inertia ixx="0.0723333" ixy="0" ixz="0" iyy="0.0723333" iyz="0" izz="0.0405"/></inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="shoulder_yaw"/><child link="shoulder_pitch"/><origin xyz="0 0 0.25"/><axis xyz="0 1 0"/>
    <limit lower="-2.1" upper="2.1" effort="60" velocity="0.2"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0 0 0.6"/><mass value="18"/><inertia ixx="2.1924" ixy="0" ixz="0" iyy="2.1924" iyz="0" izz="0.0648"/></inertial>
  </link>
  <joint name="j3" type="revolute">
    <parent link="shoulder_pitch"/><child link="upper_arm"/><origin xyz="0 0 0.25"/><axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="40" velocity="0.3"/>
  </joint>
  <link name="elbow">
    <inertial><origin xyz="0 0 0.1"/><mass value="8"/><inertia ixx="0.0394667" ixy="0" ixz="0" iyy="0.0394667" iyz="0" izz="0.0256"/></inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="upper_arm"/><child link="elbow"/><origin xyz="0 0 1.2"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="40" velocity="0.3"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0 0 0.6"/><mass value="16"/><inertia ixx="1.9488" ixy="0" ixz="0" iyy="1.9488" iyz="0" izz="0.0576"/></inertial>
  </link>
  <joint name="j5" type="revolute">
    <parent link="elbow"/><child link="forearm"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="20" velocity="0.4"/>
  </joint>
  <link name="wrist_pitch">
    <inertial><origin xyz="0 0 0.1"/><mass value="6"/><inertia ixx="0.02735" ixy="0" ixz="0" iyy="0.02735" iyz="0" izz="0.0147"/></inertial>
  </link>
  <joint name="j6" type="revolute">
    <parent link="forearm"/><child link="wrist_pitch"/><origin xyz="0 0 1.2"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="0.4"/>
  </joint>
  <link name="wrist_roll">
    <inertial><origin xyz="0 0 0.075"/><mass value="4"/><inertia ixx="0.0124" ixy="0" ixz="0" iyy="0.0124" iyz="0" izz="0.0098"/></inertial>
  </link>
  <joint name="j7" type="continuous">
    <parent link="wrist_pitch"/><child link="wrist_roll"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit effort="10" velocity="0.5"/>
  </joint>
  <link name="gripper">
    <inertial><origin xyz="0 0 0.1"/><mass value="8"/><inertia ixx="0.0544667" ixy="0" ixz="0" iyy="0.0544667" iyz="0" izz="0.0256"/></inertial>
  </link>
  <joint name="flange" type="fixed">
    <parent link="wrist_roll"/><child link="gripper"/><origin xyz="0 0 0.15"/>
  </joint>
</robot>
