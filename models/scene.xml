<!-- singulate scene template: generated into MJCF from the [scene] config by src/scene.rs.
     Placeholders in braces are filled from config.

     Solver choice (measured on this scene, see models/README.md): Newton with pyramidal
     cones and ~10 iterations held resting boxes still with ~1 mm sink; PGS with few
     iterations let boxes drift centimetres; tolerance 1e-6 gives the same results as 1e-8,
     faster. Boxes stand 1 mm apart: exactly touching boxes with pyramidal cones at coarse
     timesteps were knocked off.

     Collision bits (contype / conaffinity):
       1 static world (floor, pedestal)   2 boxes and pallet   4 arm links
       8 pads                             16 detector spheres (boxes only, no force) -->
<mujoco model="singulate">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{TIMESTEP}" solver="Newton" cone="pyramidal" iterations="{ITERATIONS}"
          tolerance="1e-6" gravity="0 0 -9.81"/>
  <size njmax="{NJMAX}" nconmax="{NCONMAX}"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="2048"/>
  </visual>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.5" armature="0.1" limited="true"/>
    <default class="arm">
      <geom type="capsule" contype="4" conaffinity="0" condim="3" friction="0.5 0.005 0.0001"
            rgba="0.92 0.92 0.95 1"/>
    </default>
    <default class="pad">
      <!-- silicone: high friction, soft contact, torsional friction (condim 4) -->
      <geom contype="8" conaffinity="0" condim="4" friction="{PAD_FRICTION} 0.02 0.001"
            solref="0.005 1" solimp="0.9 0.95 0.001" rgba="0.15 0.15 0.15 1"/>
    </default>
    <default class="detector">
      <!-- virtual detector: margin = detection range, gap > margin, so its contacts are
           listed with exclude = 1 and never enter the solver -->
      <geom contype="16" conaffinity="0" margin="{DETECTOR_RANGE}" gap="10" group="3"
            rgba="1 0 0 0.2"/>
    </default>
    <default class="box">
      <geom type="box" contype="2" conaffinity="31" condim="3" friction="{BOX_FRICTION} 0.005 0.0001"/>
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.3 0.32 0.35" rgb2="0.25 0.27 0.3" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true" diffuse="0.7 0.7 0.7"/>
    <light pos="1.5 0 2.5" dir="-0.5 0 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="grid" contype="1" conaffinity="2"/>
    <geom name="pedestal" type="box" pos="{PEDESTAL_POS}" size="{PEDESTAL_HALF}" contype="1" conaffinity="2"
          rgba="0.35 0.35 0.4 1"/>
    <body name="goal" mocap="true" pos="{GOAL_POS}">
      <geom name="goal" type="sphere" size="0.02" contype="0" conaffinity="0" rgba="0.1 0.9 0.2 0.6"/>
    </body>
    <body name="pallet" pos="{PALLET_POS}">
      <freejoint name="pallet"/>
      <geom name="pallet" type="box" size="{PALLET_HALF}" mass="{PALLET_MASS}" contype="2" conaffinity="15"
            condim="3" friction="0.8 0.005 0.0001" rgba="0.6 0.45 0.25 1"/>
    </body>
{BOXES}
{ARMS}
  </worldbody>
  <actuator>
{MOTORS}
  </actuator>
</mujoco>
