<!-- One 7-DoF arm with Franka-Panda kinematics (modified DH from Franka's public
     documentation: d1 0.333, d3 0.316, a4 0.0825, a5 -0.0825, d5 0.384, a7 0.088,
     flange 0.107), capsule links of our own, joint limits of the Panda, ending in a flat
     silicone pad with a virtual detector sphere at its centre.
     Placeholders: {P} name prefix, {BASE_POS}, {BASE_QUAT}, {PAD_HX} {PAD_HY} {PAD_HZ}
     pad half sizes, {PAD_FACE} pad face offset along the flange axis. -->
<body name="{P}base" pos="{BASE_POS}" quat="{BASE_QUAT}">
  <geom name="{P}link0" class="arm" fromto="0 0 0 0 0 0.2" size="0.07" mass="4"/>
  <body name="{P}link1" pos="0 0 0.333">
    <joint name="{P}j1" range="-2.8973 2.8973"/>
    <geom name="{P}link1" class="arm" fromto="0 0 -0.13 0 0 0" size="0.065" mass="4.97"/>
    <body name="{P}link2" quat="0.70710678 -0.70710678 0 0">
      <joint name="{P}j2" range="-1.7628 1.7628"/>
      <geom name="{P}link2" class="arm" fromto="0 0 0 0 -0.2 0" size="0.065" mass="0.65"/>
      <body name="{P}link3" pos="0 -0.316 0" quat="0.70710678 0.70710678 0 0">
        <joint name="{P}j3" range="-2.8973 2.8973"/>
        <geom name="{P}link3" class="arm" fromto="0 0 -0.1 0.0825 0 0" size="0.06" mass="3.23"/>
        <body name="{P}link4" pos="0.0825 0 0" quat="0.70710678 0.70710678 0 0">
          <joint name="{P}j4" range="-3.0718 -0.0698"/>
          <geom name="{P}link4" class="arm" fromto="0 0 0 -0.0825 0.2 0" size="0.06" mass="3.59"/>
          <body name="{P}link5" pos="-0.0825 0.384 0" quat="0.70710678 -0.70710678 0 0">
            <joint name="{P}j5" range="-2.8973 2.8973"/>
            <geom name="{P}link5" class="arm" fromto="0 0 -0.22 0 0 -0.02" size="0.05" mass="1.23"/>
            <body name="{P}link6" quat="0.70710678 0.70710678 0 0">
              <joint name="{P}j6" range="-0.0175 3.7525"/>
              <geom name="{P}link6" class="arm" fromto="0 0 0 0.088 0 0" size="0.045" mass="1.67"/>
              <body name="{P}link7" pos="0.088 0 0" quat="0.70710678 0.70710678 0 0">
                <joint name="{P}j7" range="-2.8973 2.8973"/>
                <!-- ends 7 mm behind the pad (at 0.107): a longer capsule poked through the pad face and
                     took the pad's contacts with its own, lower friction -->
                <geom name="{P}link7" class="arm" fromto="0 0 -0.03 0 0 0.06" size="0.04" mass="0.74"/>
                <body name="{P}pad" pos="0 0 0.107">
                  <!-- explicit inertial: the massless detector sphere must not change the
                       pad's computed inertia frame (else trajectories diverge by round-off) -->
                  <inertial pos="0 0 {PAD_HZ}" mass="0.3" diaginertia="0.0003 0.0003 0.0005"/>
                  <geom name="{P}pad" class="pad" type="box" pos="0 0 {PAD_HZ}" size="{PAD_HX} {PAD_HY} {PAD_HZ}"/>
                  <site name="{P}pad_site" pos="0 0 {PAD_FACE}" size="0.01" rgba="1 1 0 1"/>
                  <geom name="{P}detector" class="detector" type="sphere" pos="0 0 {PAD_FACE}" size="0.005"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </body>
</body>
