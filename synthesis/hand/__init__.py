"""The Shadow hand: the MJCF model and its coupling (:mod:`.shadow_hand`), its links' collision geoms
(:mod:`.geometry`: surface samples, self-collision spheres), batched forward
kinematics (:mod:`.kinematics`), the URDF for pybullet (:mod:`.urdf`) and link meshes for
pictures (:mod:`.meshes`)."""
