"""The learned-reward scorer of recordings (``imagine_phys.viz.learned``): per-object r_i and the OR output of a
``RewardModel``, as numpy, without gradients."""

from __future__ import annotations

import numpy as np
import torch

from imagine_phys.reward.models import RewardModel, RewardModelConfig
from imagine_phys.viz.learned import reward_model_scorer

STATES = np.random.default_rng(0).uniform(-1, 1, (5, 240)).astype(np.float32)


def test_mar_scorer_gives_object_rewards_and_their_or() -> None:
    model = RewardModel(RewardModelConfig(seed=0, or_kind="max"))
    objects, merged = reward_model_scorer(model)(STATES, "Grasp red cat")
    assert objects.shape == (5, 3) and merged.shape == (5,)
    assert isinstance(objects, np.ndarray) and isinstance(merged, np.ndarray)
    np.testing.assert_allclose(merged, objects.max(axis=1), rtol=1e-6)  # the "max" OR
    with torch.no_grad():
        direct = model.explain(STATES, model.encode(["Grasp red cat"]).expand(5, -1)).prob.numpy()
    np.testing.assert_allclose(merged, direct, rtol=1e-6)


def test_far_scorer_has_no_object_rewards() -> None:
    model = RewardModel(RewardModelConfig(seed=0, architecture="far", or_kind="max"))
    objects, merged = reward_model_scorer(model)(STATES, "Go top")
    assert objects is None and merged.shape == (5,) and ((merged >= 0) & (merged <= 1)).all()
