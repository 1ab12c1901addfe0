"""Domain randomisation, pure NumPy (no simulator): what varies between episodes and how.

* :mod:`~pz_activetrack.randomization.appearance`: :class:`RandomizationConfig` (the ranges,
  the train/test splits) and the seeded draw of one episode's look (:func:`draw_appearance`);
* :mod:`~pz_activetrack.randomization.textures`: colours, palettes and the floor texture families;
* :mod:`~pz_activetrack.randomization.camera`: the camera model (blur, noise, JPEG) applied to
  rendered images (:func:`degrade`).

The world (:mod:`pz_activetrack.sim`) applies the numbers to its SAPIEN scene.
"""
