"""What the commands share, apart from the library's core: command lines, files and folders.

* :mod:`~pz_activetrack.tools.cli`: the command-line conventions (parsing, output options,
  exit statuses, progress bars);
* :mod:`~pz_activetrack.tools.home`: where the shipped trackers and targets are;
* :mod:`~pz_activetrack.tools.runs`: run folders (a model and its ``config.json``) and how
  commands find them;
* :mod:`~pz_activetrack.tools.atomic`: files written atomically;
* :mod:`~pz_activetrack.tools.demo` (``python -m pz_activetrack.tools.demo``): one episode of
  the environment; :mod:`~pz_activetrack.tools.device_check`
  (``python -m pz_activetrack.tools.device_check``): is there a Vulkan device SAPIEN can render with.

Nothing in the core (:mod:`pz_activetrack.sim`, :mod:`pz_activetrack.envs`, ...) imports these.
"""
