"""Training scripts for attgym agents (Stable-Baselines3, sb3-contrib, torch).

Not part of the ``attgym`` package: the RL frameworks are imported only here. Trained
policies leave this directory as weights-only ``.npz`` files (:mod:`training.export`)
that attgym's numpy code evaluates.

* :mod:`training.train` - ``python -m training.train``: train, checkpoint, resume, export.
* :mod:`training.export` - ``export_npz`` and the reference numpy forward pass.
* :mod:`training.envs` - environment factories.
* :mod:`training.fileio` - atomic file writes.
"""
