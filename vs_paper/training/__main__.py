"""``python -m vs_paper.training``: the training command line (:mod:`vs_paper.training.cli`)."""
from vs_paper.training.cli import main

main()
