"""Software in the loop: the real `formation-robot` binaries driving simulated robots.

``formation sil SCENARIO --out DIR`` (:mod:`formation.sil.runner`) starts one robot
process per robot with a config written from the scenario (:mod:`formation.sil.configs`)
and one world process (:mod:`formation.sil.world_process`): physics (the kinematic
world or MuJoCo, :mod:`formation.sil.backends`), cameras published as ROS 2 images,
two emulated ODrives per robot behind SLCAN (:mod:`formation.sil.odrive_emulator`) and
the clock. docs/simulator.md, "SIL", is the reference.
"""
