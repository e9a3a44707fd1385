"""Training scripts for attgym agents (Stable-Baselines3, sb3-contrib, torch).

Not part of the ``attgym`` package: the RL frameworks are imported only here (installed
beside it by ``pip install -e '.[train]'``). Trained policies leave this directory as
weights-only ``.npz`` files (:mod:`training.export`) that attgym's numpy code evaluates.

* :mod:`training.train` - ``python -m training.train``: train, checkpoint, resume, export;
* :mod:`training.pretrain` - ``python -m training.pretrain``: behaviour cloning;
* :mod:`training.dagger` - ``python -m training.dagger``: DAgger with a search expert;
* :mod:`training.run_setup` - the set-up the three commands share (start-up and thread
  budget, hyperparameters, run folder, run records, resume check);
* :mod:`training.exp_manager` - one training run of ``train.py``;
* :mod:`training.imitation` - demonstrations, their file format and the supervised fit;
* :mod:`training.export` - ``export_npz`` and the reference numpy forward pass;
* :mod:`training.envs` - environment factories.

Files are written atomically with :mod:`attgym.io`'s helpers.
"""
