"""The simulated world, in SAPIEN: the arena scene, the e-pucks and what is sensed in it.

* :mod:`~pz_activetrack.sim.scene`: the scene of one env, built, dressed (randomised looks)
  and posed for each episode, and stepped (:class:`~pz_activetrack.sim.scene.ArenaScene`);
  the agents' names;
* :mod:`~pz_activetrack.sim.world`: :class:`~pz_activetrack.sim.world.TrackingWorld`, the scene
  with what the env reads from it (camera frames and pixel counts, geometry, IR and scan rays);
* :mod:`~pz_activetrack.sim.epuck`: an e-puck's body and differential drive;
  :mod:`~pz_activetrack.sim.epuck_model`: its visual model;
* :mod:`~pz_activetrack.sim.obstacles`: random obstacle layouts; :mod:`~pz_activetrack.sim.meshes`:
  all obstacles drawn as one mesh;
* :mod:`~pz_activetrack.sim.visibility`: the share of the target a tracker can see (sight lines).
"""
