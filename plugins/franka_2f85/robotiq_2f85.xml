<!--
  Robotiq 2F-85 adaptive parallel gripper, authored for tcidm from public datasheet facts.
  Written from scratch (no geometry or code taken from any other model).

  Public facts used (Robotiq 2F-85 product page / instruction manual, section "Specifications"):
    * stroke 0-85 mm: pad-to-pad opening 85 mm fully open, 0 mm fully closed;
    * mass about 0.9 kg (datasheet 0.925 kg): base 0.70 kg + 2 x 0.10 kg finger linkage;
    * grip force 20-235 N (adjustable); here the actuator torque limit gives 68-97 N per pad
      (measured 75 N on a 50 mm cube);
    * closing speed 20-150 mm/s; here the linkage damping gives 140 mm/s mean (peak 157) at
      full force, i.e. a full close in about 0.6 s;
    * each finger is a four-bar linkage (outer knuckle = driver, inner knuckle = follower,
      inner finger = coupler carrying the pad) driven by ONE motor for both fingers;
    * the fingertip pads stay parallel over the stroke (parallelogram) and travel on an arc,
      so their height changes with the opening (Robotiq note on the 2F-85 "vertical motion");
      here they move 18 mm further out of the tool from fully open to fully closed;
    * overall length about 0.15 m from the coupling face to the pad tip;
    * round coupling onto an ISO 9409-1-50-4-M6 flange (diameter here 75 mm, approximate);
    * the real gripper is dark grey / black and nearly texture-free; pads are black rubber.
  Chosen (not from the datasheet, picked to look like published photographs and to meet the
  facts above): pivot positions, link length 59.25 mm, 0.8 rad driver travel, pad 22 x 38 mm.

  Frames (metres, radians):
    * body `base`: origin at the centre of the mounting face, +z out of the flange towards the
      fingertips; the fingers close along y; the left finger sits on +y, the right on -y.
    * site `tcp` on `base`: between the pads at the centre of the pad contact area at the
      nominal half-open position (42.5 mm); orientation = base orientation.
    * sites `left_pad` / `right_pad`: centre of each pad's inner contact surface.

  Kinematics (both links of a finger have length L = 0.059245 m; the driver joint angle q is 0
  fully open and 0.8 fully closed; a link makes the angle phi = 0.8 - q with +z):
      pad surface |y| = L sin(0.8 - q)       aperture = 2 L sin(0.8 - q)
  Actuator `fingers`: position servo on the left driver joint, ctrl = q in [0, 0.8] rad
  (0 = open 85 mm, 0.8 = closed). The right driver follows through a joint equality.

  Attach-safety: everything is named, default classes are prefixed `r2f85_`, angles are radians,
  inertias are explicit (no dependence on the parent's compiler), no <option> is needed.
  Collision geoms use contype 2 / conaffinity 1: they touch ordinary (1/1) geoms of the world,
  never each other (the linkage overlaps itself by design, and the pads may touch when closed).
-->
<mujoco model="robotiq_2f85">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="r2f85">
      <default class="r2f85_visual">
        <geom type="box" contype="0" conaffinity="0" group="2" density="0" material="r2f85_grey"/>
      </default>
      <default class="r2f85_collision">
        <geom type="box" contype="2" conaffinity="1" group="3" density="0" material="r2f85_grey"/>
        <default class="r2f85_pad">
          <!-- Rubber pads: high sliding friction (1.8), torsional friction (condim 4) so a
               grasped part does not spin about the closing axis; priority 1 so these values win
               over the object's. Stiff impedance (dmax 0.999): MuJoCo's soft friction lets a
               held part creep at a rate ~ (1 - d); measured 0.05 mm/s for a 0.1 kg cube
               (0.36 mm/s with solimp 0.95 0.99). -->
          <geom condim="4" friction="1.8 0.01 0.0001" solref="0.004 1" solimp="0.995 0.999 0.001"
                material="r2f85_black" priority="1"/>
        </default>
      </default>
      <default class="r2f85_driver">
        <joint type="hinge" axis="1 0 0" range="0 0.8" armature="0.005" damping="2.0"/>
      </default>
      <default class="r2f85_passive">
        <joint type="hinge" axis="1 0 0" armature="0.002" damping="0.5"/>
      </default>
      <default class="r2f85_linkage">
        <!-- Stiff chain closure: timeconst 2*dt for dt = 0.002 s, high impedance. -->
        <equality solref="0.004 1" solimp="0.99 0.999 0.0001"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="r2f85_grey" rgba="0.16 0.16 0.17 1" specular="0.3" shininess="0.3"/>
    <material name="r2f85_dark" rgba="0.09 0.09 0.10 1" specular="0.2" shininess="0.2"/>
    <material name="r2f85_black" rgba="0.02 0.02 0.02 1" specular="0.05" shininess="0.05"/>
    <material name="r2f85_pin" rgba="0.45 0.45 0.47 1" specular="0.6" shininess="0.6"/>
  </asset>

  <worldbody>
    <body name="base" childclass="r2f85">
      <!-- 0.70 kg housing + coupling. -->
      <inertial pos="0 0 0.032" mass="0.70" diaginertia="7.9e-4 5.4e-4 9.1e-4"/>
      <!-- Visual: round coupling (about 75 mm), housing with rounded ends, knuckle block. -->
      <geom name="coupling_visual" class="r2f85_visual" type="cylinder" size="0.0375 0.006"
            pos="0 0 0.006" material="r2f85_dark"/>
      <geom name="housing_visual" class="r2f85_visual" size="0.030 0.036 0.024" pos="0 0 0.036"/>
      <geom name="housing_left_end_visual" class="r2f85_visual" type="cylinder"
            size="0.024 0.030" pos="0 0.036 0.036" quat="0.707107 0 0.707107 0"/>
      <geom name="housing_right_end_visual" class="r2f85_visual" type="cylinder"
            size="0.024 0.030" pos="0 -0.036 0.036" quat="0.707107 0 0.707107 0"/>
      <geom name="knuckle_block_visual" class="r2f85_visual" size="0.022 0.022 0.009"
            pos="0 0 0.064" material="r2f85_dark"/>
      <!-- Collision: one box for the coupling + housing, one for the knuckle block. -->
      <geom name="housing_collision" class="r2f85_collision" size="0.032 0.058 0.030"
            pos="0 0 0.030"/>
      <geom name="knuckle_block_collision" class="r2f85_collision" size="0.022 0.022 0.009"
            pos="0 0 0.064"/>
      <site name="tcp" pos="0 0 0.131303" size="0.004" rgba="1 0.3 0.1 1" group="4"/>

      <!-- ============================ left finger (+y) ============================ -->
      <!-- Driver (outer knuckle): pivot on the base at y 30 mm, z 55 mm. -->
      <body name="left_driver" pos="0 0.030 0.055">
        <joint name="left_driver_joint" class="r2f85_driver"/>
        <inertial pos="0 0.02125 0.020638" quat="0.921061 -0.389418 0 0" mass="0.035"
                  diaginertia="1.2e-5 1.0e-5 2.0e-6"/>
        <geom name="left_driver_visual" class="r2f85_visual" size="0.012 0.004 0.029623"
              pos="0 0.02125 0.020638" quat="0.921061 -0.389418 0 0"/>
        <geom name="left_driver_pin_visual" class="r2f85_visual" type="cylinder"
              size="0.005 0.0125" quat="0.707107 0 0.707107 0" material="r2f85_pin"/>
        <geom name="left_driver_collision" class="r2f85_collision" type="capsule" size="0.008"
              fromto="0 0 0 0 0.0425 0.041277"/>
        <!-- Coupler (inner finger) carrying the pad, hinged at the driver tip. -->
        <body name="left_finger" pos="0 0.0425 0.041277">
          <joint name="left_finger_joint" class="r2f85_passive"/>
          <inertial pos="0 -0.018 0.018" mass="0.05" diaginertia="1.25e-5 1.08e-5 5.8e-6"/>
          <geom name="left_finger_arm_visual" class="r2f85_visual" size="0.011 0.010 0.008"
                pos="0 -0.008 0.003"/>
          <geom name="left_finger_plate_visual" class="r2f85_visual" size="0.011 0.004 0.023"
                pos="0 -0.020 0.019"/>
          <geom name="left_finger_pin_visual" class="r2f85_visual" type="cylinder"
                size="0.004 0.0125" quat="0.707107 0 0.707107 0" material="r2f85_pin"/>
          <geom name="left_finger_collision" class="r2f85_collision" size="0.011 0.010 0.023"
                pos="0 -0.014 0.019"/>
          <!-- 22 x 38 mm rubber pad, 6 mm thick; inner surface at y = -0.030 (finger frame). -->
          <geom name="left_pad_collision" class="r2f85_pad" size="0.011 0.003 0.019"
                pos="0 -0.027 0.021"/>
          <site name="left_pad" pos="0 -0.030 0.021" size="0.003" rgba="0.1 0.8 0.1 1"
                group="4"/>
        </body>
      </body>
      <!-- Follower (inner knuckle): same length, pivot at y 13 mm, z 64 mm; parallel to the
           driver, so the coupler keeps the base orientation (parallelogram). -->
      <body name="left_follower" pos="0 0.013 0.064">
        <joint name="left_follower_joint" class="r2f85_passive"/>
        <inertial pos="0 0.02125 0.020638" quat="0.921061 -0.389418 0 0" mass="0.015"
                  diaginertia="4.5e-6 8.5e-6 4.2e-6"/>
        <geom name="left_follower_a_visual" class="r2f85_visual" size="0.0025 0.003 0.029623"
              pos="0.0165 0.02125 0.020638" quat="0.921061 -0.389418 0 0"/>
        <geom name="left_follower_b_visual" class="r2f85_visual" size="0.0025 0.003 0.029623"
              pos="-0.0165 0.02125 0.020638" quat="0.921061 -0.389418 0 0"/>
        <geom name="left_follower_pin_visual" class="r2f85_visual" type="cylinder"
              size="0.004 0.0195" quat="0.707107 0 0.707107 0" material="r2f85_pin"/>
      </body>

      <!-- ============================ right finger (-y), mirror ============================ -->
      <body name="right_driver" pos="0 -0.030 0.055">
        <joint name="right_driver_joint" class="r2f85_driver" axis="-1 0 0"/>
        <inertial pos="0 -0.02125 0.020638" quat="0.921061 0.389418 0 0" mass="0.035"
                  diaginertia="1.2e-5 1.0e-5 2.0e-6"/>
        <geom name="right_driver_visual" class="r2f85_visual" size="0.012 0.004 0.029623"
              pos="0 -0.02125 0.020638" quat="0.921061 0.389418 0 0"/>
        <geom name="right_driver_pin_visual" class="r2f85_visual" type="cylinder"
              size="0.005 0.0125" quat="0.707107 0 0.707107 0" material="r2f85_pin"/>
        <geom name="right_driver_collision" class="r2f85_collision" type="capsule" size="0.008"
              fromto="0 0 0 0 -0.0425 0.041277"/>
        <body name="right_finger" pos="0 -0.0425 0.041277">
          <joint name="right_finger_joint" class="r2f85_passive" axis="-1 0 0"/>
          <inertial pos="0 0.018 0.018" mass="0.05" diaginertia="1.25e-5 1.08e-5 5.8e-6"/>
          <geom name="right_finger_arm_visual" class="r2f85_visual" size="0.011 0.010 0.008"
                pos="0 0.008 0.003"/>
          <geom name="right_finger_plate_visual" class="r2f85_visual" size="0.011 0.004 0.023"
                pos="0 0.020 0.019"/>
          <geom name="right_finger_pin_visual" class="r2f85_visual" type="cylinder"
                size="0.004 0.0125" quat="0.707107 0 0.707107 0" material="r2f85_pin"/>
          <geom name="right_finger_collision" class="r2f85_collision" size="0.011 0.010 0.023"
                pos="0 0.014 0.019"/>
          <geom name="right_pad_collision" class="r2f85_pad" size="0.011 0.003 0.019"
                pos="0 0.027 0.021"/>
          <site name="right_pad" pos="0 0.030 0.021" size="0.003" rgba="0.1 0.8 0.1 1"
                group="4"/>
        </body>
      </body>
      <body name="right_follower" pos="0 -0.013 0.064">
        <joint name="right_follower_joint" class="r2f85_passive" axis="-1 0 0"/>
        <inertial pos="0 -0.02125 0.020638" quat="0.921061 0.389418 0 0" mass="0.015"
                  diaginertia="4.5e-6 8.5e-6 4.2e-6"/>
        <geom name="right_follower_a_visual" class="r2f85_visual" size="0.0025 0.003 0.029623"
              pos="0.0165 -0.02125 0.020638" quat="0.921061 0.389418 0 0"/>
        <geom name="right_follower_b_visual" class="r2f85_visual" size="0.0025 0.003 0.029623"
              pos="-0.0165 -0.02125 0.020638" quat="0.921061 0.389418 0 0"/>
        <geom name="right_follower_pin_visual" class="r2f85_visual" type="cylinder"
              size="0.004 0.0195" quat="0.707107 0 0.707107 0" material="r2f85_pin"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- Close each four-bar: the follower tip is pinned to the coupler (anchor in follower
         frame; MuJoCo takes the matching coupler point from the reference pose qpos0). -->
    <connect name="left_linkage" class="r2f85_linkage" body1="left_follower" body2="left_finger"
             anchor="0 0.0425 0.041277"/>
    <connect name="right_linkage" class="r2f85_linkage" body1="right_follower"
             body2="right_finger" anchor="0 -0.0425 0.041277"/>
    <!-- One motor drives both fingers: right driver angle = left driver angle. -->
    <joint name="finger_mirror" class="r2f85_linkage" joint1="right_driver_joint"
           joint2="left_driver_joint" polycoef="0 1 0 0 0"/>
  </equality>

  <actuator>
    <!-- ctrl = driver angle (rad): 0 open (85 mm), 0.8 closed. Torque limit 8 N m on the
         driver, shared by both fingers: pad force = 8 / (2 L cos(phi)) = 68 N (closed) to
         97 N (open), about 74 N on a 50 mm part (datasheet range 20-235 N). -->
    <position name="fingers" class="r2f85" joint="left_driver_joint" kp="100" kv="1"
              ctrlrange="0 0.8" forcerange="-8 8"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0 0 0 0" ctrl="0"/>
  </keyframe>
</mujoco>
