<!--
  MAHRU-R on a heightfield floor: 128 x 128 samples over 10 m x 10 m (7.9 cm spacing).
  The elevation data is left at zero here (a flat floor with its surface at z = 0); the env
  writes model.hfield_data (values in [0, 1], scaled by the 0.2 m elevation) at run time and,
  when rendering, uploads it with mujoco.mjr_uploadHField.
-->
<mujoco model="mahru_r terrain scene">
  <include file="mahru_r.xml"/>

  <statistic center="0 0 0.7" extent="1.6"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="150" elevation="-15"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="terrain" texture="groundplane" texuniform="true" texrepeat="5 5"/>
    <!-- size: x half-extent, y half-extent, elevation of data = 1, base depth below z = 0 [m]. -->
    <hfield name="terrain" nrow="128" ncol="128" size="5 5 0.2 0.1"/>
  </asset>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <!-- Collision bit 2: touched by the feet's corner spheres, not by the sole boxes. -->
    <geom name="floor" type="hfield" hfield="terrain" material="terrain"
          contype="2" conaffinity="2" friction="1.0 0.02 0.01"/>
  </worldbody>
</mujoco>
