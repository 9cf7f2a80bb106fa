"""Training a policy with PPO (docs/model.md §9): the trainer (:mod:`~vs_paper.training.trainer`), its
command line (:mod:`~vs_paper.training.cli`, ``python -m vs_paper.training``), the loop driver that
decides when to reset, checkpoint and stop (:mod:`~vs_paper.training.loop`), one PPO iteration
(:mod:`~vs_paper.training.iteration`) and resuming a run (:mod:`~vs_paper.training.resume`).
"""
