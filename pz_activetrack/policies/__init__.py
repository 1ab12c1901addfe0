"""What drives an agent besides a learner: controllers, target specs and saved policies.

* :mod:`~pz_activetrack.policies.controllers`: the privileged reference controller;
* :mod:`~pz_activetrack.policies.targets`: target specs (a scripted name, ``module:Class``,
  a saved model, a mix) and the policies they name;
* :mod:`~pz_activetrack.policies.sb3`: saved Stable-Baselines3 models as policies;
* :mod:`~pz_activetrack.policies.torch_policy`: torch exports (``policy.pt`` + ``config.json``)
  as policies; :mod:`~pz_activetrack.policies.export_files`: their file, known without torch;
* :mod:`~pz_activetrack.policies.portable_inference`: float64 actions, the same on every CPU.

Stable-Baselines3 and torch are optional (the ``train`` extra): imported only where a saved
model is run.
"""
