"""Config dataclasses: string choices are checked, every field is documented."""
import dataclasses

import pytest

from vs_paper import config, randomization, rewards, stiffness
from vs_paper.env import EnvConfig
from vs_paper.train import TrainConfig


def test_literal_choices_are_checked_at_construction():
    with pytest.raises(ValueError, match=r"EnvConfig.contacts='some'; valid choices: \['feet', 'all'\]"):
        EnvConfig(contacts="some")
    with pytest.raises(ValueError, match="StiffnessMode.kind='sigmoid'"):
        stiffness.StiffnessMode(name="X", kind="sigmoid")


def test_config_fields_are_documented():
    """Every field of every config carries a description (attribute docstring)."""
    for cls in (TrainConfig, EnvConfig, randomization.DomainRandConfig, randomization.PushConfig,
                rewards.RewardParams, stiffness.StiffnessMode):
        docs = config.field_docs(cls)
        missing = [f.name for f in dataclasses.fields(cls) if not docs.get(f.name)]
        assert not missing, (cls.__name__, missing)
