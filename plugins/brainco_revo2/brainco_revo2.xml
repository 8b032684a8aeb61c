<!--
  BrainCo Revo2 dexterous right hand, authored for tcidm. Written from scratch: no geometry,
  mesh or code from any other model.

  Public facts used (BrainCo Revo2 product page / Stark SDK documentation, and the couplings
  listed in the tcidm dexterous-hands issue):
    * 6 actuators, 11 joints: thumb metacarpal (rotation), thumb proximal and thumb distal;
      index, middle, ring and pinky with a proximal and a distal joint each;
    * thumb metacarpal 0 .. 1.57 rad, thumb proximal 0 .. 1.08 rad,
      thumb distal = 1.0945 * thumb proximal;
    * finger proximal 0 .. 1.41 rad, the distal joint coupled to it;
    * actuator order as the Stark SDK numbers the motors: thumb flex, thumb auxiliary
      (rotation), index, middle, ring, pinky;
    * adult-hand size, about 0.4 kg.
  Chosen here (estimates, not CAD): segment lengths, link radii, palm box, masses from density,
  and the finger distal coupling ratio 1.0 (distal = proximal; the ratio is not in the issue).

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
  for a stable 2 ms step.
-->
<mujoco model="brainco_revo2">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="revo2">
      <geom type="capsule" contype="2" conaffinity="1" density="1100" material="revo2_black"
            friction="1.2 0.01 0.0001" condim="4"/>
      <joint type="hinge" axis="-1 0 0" armature="0.002" damping="0.05"/>
      <site size="0.004" rgba="1 0.3 0.1 1" group="4"/>
      <equality solref="0.004 1" solimp="0.99 0.999 0.0001"/>
      <position kp="3" dampratio="1" forcerange="-1.5 1.5"/>
      <default class="revo2_pad">
        <geom material="revo2_pad" friction="1.6 0.01 0.0001"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="revo2_black" rgba="0.10 0.10 0.11 1" specular="0.5" shininess="0.5"/>
    <material name="revo2_white" rgba="0.90 0.90 0.92 1" specular="0.3" shininess="0.3"/>
    <material name="revo2_pad" rgba="0.25 0.25 0.27 1" specular="0.05" shininess="0.05"/>
  </asset>

  <worldbody>
    <body name="base" childclass="revo2">
      <geom name="wrist_flange" type="cylinder" size="0.026 0.007" pos="0 0 0.007"
            material="revo2_white"/>
      <geom name="palm" type="box" size="0.034 0.013 0.044" pos="0 0 0.058"/>
      <geom name="palm_cover" type="box" size="0.031 0.002 0.036" pos="0 -0.013 0.060"
            material="revo2_white"/>
      <site name="tcp" pos="0 0.015 0.062" xyaxes="-1 0 0 0 0 1"/>

      <!-- Fingers: proximal and distal links along +z, curl towards +y. -->
      <body name="index_proximal" pos="-0.0235 0.002 0.102">
        <joint name="index_proximal" range="0 1.41"/>
        <geom name="index_proximal" fromto="0 0 0 0 0 0.036" size="0.008"/>
        <body name="index_distal" pos="0 0 0.036">
          <joint name="index_distal" range="0 1.41"/>
          <geom name="index_distal" fromto="0 0 0 0 0 0.032" size="0.0075" class="revo2_pad"/>
          <site name="index_tip" pos="0 0 0.0395"/>
        </body>
      </body>
      <body name="middle_proximal" pos="-0.008 0.002 0.104">
        <joint name="middle_proximal" range="0 1.41"/>
        <geom name="middle_proximal" fromto="0 0 0 0 0 0.039" size="0.008"/>
        <body name="middle_distal" pos="0 0 0.039">
          <joint name="middle_distal" range="0 1.41"/>
          <geom name="middle_distal" fromto="0 0 0 0 0 0.034" size="0.0075" class="revo2_pad"/>
          <site name="middle_tip" pos="0 0 0.0415"/>
        </body>
      </body>
      <body name="ring_proximal" pos="0.008 0.002 0.102">
        <joint name="ring_proximal" range="0 1.41"/>
        <geom name="ring_proximal" fromto="0 0 0 0 0 0.036" size="0.008"/>
        <body name="ring_distal" pos="0 0 0.036">
          <joint name="ring_distal" range="0 1.41"/>
          <geom name="ring_distal" fromto="0 0 0 0 0 0.032" size="0.0075" class="revo2_pad"/>
          <site name="ring_tip" pos="0 0 0.0395"/>
        </body>
      </body>
      <body name="pinky_proximal" pos="0.0235 0.002 0.098">
        <joint name="pinky_proximal" range="0 1.41"/>
        <geom name="pinky_proximal" fromto="0 0 0 0 0 0.030" size="0.0075"/>
        <body name="pinky_distal" pos="0 0 0.030">
          <joint name="pinky_distal" range="0 1.41"/>
          <geom name="pinky_distal" fromto="0 0 0 0 0 0.027" size="0.007" class="revo2_pad"/>
          <site name="pinky_tip" pos="0 0 0.034"/>
        </body>
      </body>

      <!-- Thumb: the metacarpal joint turns it about the palm's long axis in front of the palm
           (opposition); proximal and distal links point out to the side and up and curl
           towards their local +y. -->
      <body name="thumb_metacarpal" pos="-0.022 0.005 0.026">
        <joint name="thumb_metacarpal" axis="0 0 -1" range="0 1.57"/>
        <geom name="thumb_metacarpal" type="box" size="0.009 0.009 0.012" pos="-0.007 0 0.004"
              material="revo2_white"/>
        <body name="thumb_proximal" pos="-0.016 0 0.008" xyaxes="0.5 0 0.866 0 1 0">
          <joint name="thumb_proximal" range="0 1.08"/>
          <geom name="thumb_proximal" fromto="0 0 0 0 0 0.042" size="0.009"/>
          <body name="thumb_distal" pos="0 0 0.042">
            <joint name="thumb_distal" range="0 1.18206"/>
            <geom name="thumb_distal" fromto="0 0 0 0 0 0.030" size="0.0085" class="revo2_pad"/>
            <site name="thumb_tip" pos="0 0 0.0385"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <joint name="index_coupling" class="revo2" joint1="index_distal" joint2="index_proximal"
           polycoef="0 1 0 0 0"/>
    <joint name="middle_coupling" class="revo2" joint1="middle_distal" joint2="middle_proximal"
           polycoef="0 1 0 0 0"/>
    <joint name="ring_coupling" class="revo2" joint1="ring_distal" joint2="ring_proximal"
           polycoef="0 1 0 0 0"/>
    <joint name="pinky_coupling" class="revo2" joint1="pinky_distal" joint2="pinky_proximal"
           polycoef="0 1 0 0 0"/>
    <joint name="thumb_coupling" class="revo2" joint1="thumb_distal" joint2="thumb_proximal"
           polycoef="0 1.0945 0 0 0"/>
  </equality>

  <actuator>
    <position name="thumb_flex" class="revo2" joint="thumb_proximal" ctrlrange="0 1.08"/>
    <position name="thumb_rotation" class="revo2" joint="thumb_metacarpal" ctrlrange="0 1.57"/>
    <position name="index" class="revo2" joint="index_proximal" ctrlrange="0 1.41"/>
    <position name="middle" class="revo2" joint="middle_proximal" ctrlrange="0 1.41"/>
    <position name="ring" class="revo2" joint="ring_proximal" ctrlrange="0 1.41"/>
    <position name="pinky" class="revo2" joint="pinky_proximal" ctrlrange="0 1.41"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0 0 0 0 0 0 0 0 0" ctrl="0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
