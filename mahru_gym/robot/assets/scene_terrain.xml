<!--
  MAHRU-R on a heightfield floor: 401 x 401 samples over 24 m x 24 m (6 cm spacing), centred on
  the start pose, so that the longest episode at the fastest command stays on it.
  The elevation data is left at zero here (a flat floor with its surface at z = 0); the env
  writes model.hfield_data (values in [0, 1], scaled by the 0.5 m elevation) at run time and,
  when rendering, uploads it with mujoco.mjr_uploadHField.
-->
<mujoco model="mahru_r terrain scene">
  <include file="mahru_r.xml"/>

  <!-- Sparse constraint Jacobians (the same equations; MuJoCo's "auto" picks dense below 60 DOF):
       on the bumps a sole box touches one triangle prism per cell (16-19 contacts on average in
       the exploration's walks), and each contact row spans only the floating base and one leg,
       so a step is a little cheaper (benchmarks/bench_physics.py; docs/SPEED.md, "MuJoCo itself"); on
       the plane (scene_flat.xml, 4-8 contacts) dense is about 5 % faster, so only this scene
       sets it. -->
  <option jacobian="sparse"/>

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
    <hfield name="terrain" nrow="401" ncol="401" size="12 12 0.5 0.1"/>
  </asset>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <!-- Collision bit 1, like the plane of scene_flat.xml: the whole sole boxes collide. -->
    <geom name="floor" type="hfield" hfield="terrain" material="terrain"
          contype="1" conaffinity="1" friction="1.0 0.02 0.01"/>
  </worldbody>
</mujoco>
