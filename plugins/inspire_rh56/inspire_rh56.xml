<!--
  Inspire RH56 (DFX) dexterous right hand, authored for tcidm. Written from scratch: no geometry,
  mesh or code from any other model.

  Public facts used (Inspire Robots RH56 series product page / user manual, and the couplings
  listed in the tcidm dexterous-hands issue):
    * 6 actuators (linear servos), 12 joints: four fingers with a proximal (MCP) and an
      intermediate (PIP) joint each; the thumb with yaw (rotation), pitch (bend), intermediate
      and distal joints;
    * finger intermediate = 1.06399 * proximal - 0.04545 (rad), proximal 0 .. 1.47 rad;
    * thumb yaw 0 .. 1.308 rad, thumb pitch 0 .. 0.6 rad;
      thumb intermediate = 1.334 * pitch, thumb distal = 0.667 * pitch;
    * commands 0 .. 1000 per actuator in the order pinky, ring, middle, index, thumb bend,
      thumb rotation; 1000 = open (joint at its lower limit), 0 = closed;
    * adult-hand size (product sheet: about 0.19 m long, 0.07 m wide, about 0.5 kg).
  Chosen here (estimates, not CAD): segment lengths, link radii, palm box, masses from density.

  Frames (metres, radians):
    * body `base`: origin at the centre of the wrist mounting face; +z from the wrist towards
      the fingers; the palm faces +y; the thumb sits on -x (a right hand).
    * site `tcp` (DESIGN.md section 7): palm centre on the palm surface; +z = palm normal (out of
      the palm, the approach axis), +y = towards the fingers, +x = y cross z.
    * sites `thumb_tip`, `index_tip`, `middle_tip`, `ring_tip`, `pinky_tip`: centre of each
      distal link's end cap.
  Couplings are joint equality constraints (stiff: timeconst 2 ms); each actuator is a position
  servo on its driving joint with ctrl in radians over that joint's range.

  Self-collision: hand geoms use contype 2 / conaffinity 1, so they touch ordinary (1/1) world
  geoms but never one another (finger roots sit inside the palm by design). Joints carry armature
  (reflected rotor inertia of the linear servos) for a stable 2 ms step.
-->
<mujoco model="inspire_rh56">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="rh56">
      <geom type="capsule" contype="2" conaffinity="1" density="1100" material="rh56_grey"
            friction="1.2 0.01 0.0001" condim="4"/>
      <joint type="hinge" axis="-1 0 0" armature="0.002" damping="0.05"/>
      <site size="0.004" rgba="1 0.3 0.1 1" group="4"/>
      <equality solref="0.004 1" solimp="0.99 0.999 0.0001"/>
      <position kp="3" dampratio="1" forcerange="-1.5 1.5"/>
      <default class="rh56_pad">
        <geom material="rh56_black" friction="1.6 0.01 0.0001"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="rh56_grey" rgba="0.72 0.73 0.76 1" specular="0.4" shininess="0.4"/>
    <material name="rh56_dark" rgba="0.20 0.20 0.22 1" specular="0.2" shininess="0.2"/>
    <material name="rh56_black" rgba="0.05 0.05 0.05 1" specular="0.05" shininess="0.05"/>
  </asset>

  <worldbody>
    <body name="base" childclass="rh56">
      <geom name="wrist_flange" type="cylinder" size="0.028 0.006" pos="0 0 0.006"
            material="rh56_dark"/>
      <geom name="palm" type="box" size="0.036 0.014 0.046" pos="0 0 0.058"/>
      <geom name="palm_pad" type="box" size="0.030 0.003 0.030" pos="0 0.013 0.066"
            class="rh56_pad"/>
      <site name="tcp" pos="0 0.016 0.062" xyaxes="-1 0 0 0 0 1"/>

      <!-- Fingers: proximal (MCP) and intermediate (PIP) links along +z, curl towards +y. -->
      <body name="index_proximal" pos="-0.025 0.002 0.104">
        <joint name="index_proximal" range="0 1.47"/>
        <geom name="index_proximal" fromto="0 0 0 0 0 0.032" size="0.0085"/>
        <body name="index_intermediate" pos="0 0 0.032">
          <joint name="index_intermediate" range="-0.04545 1.5186"/>
          <geom name="index_intermediate" fromto="0 0 0 0 0 0.030" size="0.008" class="rh56_pad"/>
          <site name="index_tip" pos="0 0 0.038"/>
        </body>
      </body>
      <body name="middle_proximal" pos="-0.0085 0.002 0.106">
        <joint name="middle_proximal" range="0 1.47"/>
        <geom name="middle_proximal" fromto="0 0 0 0 0 0.034" size="0.0085"/>
        <body name="middle_intermediate" pos="0 0 0.034">
          <joint name="middle_intermediate" range="-0.04545 1.5186"/>
          <geom name="middle_intermediate" fromto="0 0 0 0 0 0.032" size="0.008"
                class="rh56_pad"/>
          <site name="middle_tip" pos="0 0 0.040"/>
        </body>
      </body>
      <body name="ring_proximal" pos="0.0085 0.002 0.104">
        <joint name="ring_proximal" range="0 1.47"/>
        <geom name="ring_proximal" fromto="0 0 0 0 0 0.032" size="0.0085"/>
        <body name="ring_intermediate" pos="0 0 0.032">
          <joint name="ring_intermediate" range="-0.04545 1.5186"/>
          <geom name="ring_intermediate" fromto="0 0 0 0 0 0.030" size="0.008" class="rh56_pad"/>
          <site name="ring_tip" pos="0 0 0.038"/>
        </body>
      </body>
      <body name="pinky_proximal" pos="0.025 0.002 0.100">
        <joint name="pinky_proximal" range="0 1.47"/>
        <geom name="pinky_proximal" fromto="0 0 0 0 0 0.027" size="0.008"/>
        <body name="pinky_intermediate" pos="0 0 0.027">
          <joint name="pinky_intermediate" range="-0.04545 1.5186"/>
          <geom name="pinky_intermediate" fromto="0 0 0 0 0 0.025" size="0.0075"
                class="rh56_pad"/>
          <site name="pinky_tip" pos="0 0 0.0325"/>
        </body>
      </body>

      <!-- Thumb: yaw about the palm's long axis swings it in front of the palm (opposition);
           the pitch/intermediate/distal links point out to the side and up, and curl towards
           their local +y (towards the palm at yaw 0). -->
      <body name="thumb_base" pos="-0.024 0.006 0.030">
        <joint name="thumb_yaw" axis="0 0 -1" range="0 1.308"/>
        <geom name="thumb_base" type="box" size="0.008 0.009 0.012" pos="-0.006 0 0.004"
              material="rh56_dark"/>
        <body name="thumb_proximal" pos="-0.014 0 0.008" xyaxes="0.5 0 0.866 0 1 0">
          <joint name="thumb_pitch" range="0 0.6"/>
          <geom name="thumb_proximal" fromto="0 0 0 0 0 0.040" size="0.0095"/>
          <body name="thumb_intermediate" pos="0 0 0.040">
            <joint name="thumb_intermediate" range="0 0.8004"/>
            <geom name="thumb_intermediate" fromto="0 0 0 0 0 0.026" size="0.0088"/>
            <body name="thumb_distal" pos="0 0 0.026">
              <joint name="thumb_distal" range="0 0.4002"/>
              <geom name="thumb_distal" fromto="0 0 0 0 0 0.020" size="0.0085" class="rh56_pad"/>
              <site name="thumb_tip" pos="0 0 0.0285"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <joint name="index_coupling" class="rh56" joint1="index_intermediate" joint2="index_proximal"
           polycoef="-0.04545 1.06399 0 0 0"/>
    <joint name="middle_coupling" class="rh56" joint1="middle_intermediate"
           joint2="middle_proximal" polycoef="-0.04545 1.06399 0 0 0"/>
    <joint name="ring_coupling" class="rh56" joint1="ring_intermediate" joint2="ring_proximal"
           polycoef="-0.04545 1.06399 0 0 0"/>
    <joint name="pinky_coupling" class="rh56" joint1="pinky_intermediate" joint2="pinky_proximal"
           polycoef="-0.04545 1.06399 0 0 0"/>
    <joint name="thumb_intermediate_coupling" class="rh56" joint1="thumb_intermediate"
           joint2="thumb_pitch" polycoef="0 1.334 0 0 0"/>
    <joint name="thumb_distal_coupling" class="rh56" joint1="thumb_distal" joint2="thumb_pitch"
           polycoef="0 0.667 0 0 0"/>
  </equality>

  <!-- Actuator order is Inspire's command order: pinky, ring, middle, index, thumb bend,
       thumb rotation. ctrl in radians over the driving joint's range. -->
  <actuator>
    <position name="pinky" class="rh56" joint="pinky_proximal" ctrlrange="0 1.47"/>
    <position name="ring" class="rh56" joint="ring_proximal" ctrlrange="0 1.47"/>
    <position name="middle" class="rh56" joint="middle_proximal" ctrlrange="0 1.47"/>
    <position name="index" class="rh56" joint="index_proximal" ctrlrange="0 1.47"/>
    <position name="thumb_bend" class="rh56" joint="thumb_pitch" ctrlrange="0 0.6"/>
    <position name="thumb_rotation" class="rh56" joint="thumb_yaw" ctrlrange="0 1.308"/>
  </actuator>

  <keyframe>
    <!-- Open hand. qpos order: index (2), middle (2), ring (2), pinky (2), thumb (4). -->
    <key name="home" qpos="0 -0.04545 0 -0.04545 0 -0.04545 0 -0.04545 0 0 0 0"
         ctrl="0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
