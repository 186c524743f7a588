"""The Shadow hand: the MJCF model and its coupling (:mod:`.shadow_hand`), batched forward
kinematics (:mod:`.kinematics`), the URDF for pybullet (:mod:`.urdf`) and link meshes for
pictures (:mod:`.meshes`)."""
