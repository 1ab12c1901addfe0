"""Rendering, process-wide: SAPIEN's Vulkan renderer and the CPU cores its threads run on.

* :mod:`~pz_activetrack.rendering.renderer`: the one SAPIEN renderer of the process (the
  Vulkan device, lavapipe's threads, camera shaders);
* :mod:`~pz_activetrack.rendering.mask_shader`: the camera shader that writes the target's
  mask into the colour picture's alpha;
* :mod:`~pz_activetrack.rendering.affinity`: which cores a process's threads run on;
* :mod:`~pz_activetrack.rendering.awake`: keeping a process's cores from idling while it steps (opt-in).
"""
