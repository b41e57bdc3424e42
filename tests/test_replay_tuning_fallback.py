"""The pipeline's tuning: rejection strategy first, the paper's procedure when no rejection design exists."""

from __future__ import annotations

import pytest

import controller.tuning
from controller.errors import TuningError
from replay.errors import ReplayDataError
from esu.workflows import tune_with_fallback
from sysid import PlantModel


def test_default_is_the_rejection_design():
    cfg, steps = tune_with_fallback(PlantModel.nominal(), None, lambda m: None)
    direct = controller.tuning.tune(PlantModel.nominal())
    assert cfg == direct.config
    assert not any("failed" in s for s in steps)


def test_falls_back_to_the_paper_procedure_and_says_so(monkeypatch):
    real_tune = controller.tuning.tune
    said = []

    def tune(plant, options=None, **kw):
        if options.strategy == "rejection":
            raise TuningError("no rejection design meets the margins (test)")
        return real_tune(plant, options, **kw)

    monkeypatch.setattr(controller.tuning, "tune", tune)
    cfg, steps = tune_with_fallback(PlantModel.nominal(), None, said.append)
    paper = real_tune(PlantModel.nominal(), controller.tuning.TuningOptions(strategy="paper"))
    assert cfg == paper.config
    assert "rejection strategy failed" in steps[0] and "paper strategy instead" in steps[1]
    assert said and "rejection" in said[0]


def test_refuses_when_every_strategy_fails(monkeypatch):
    def tune(plant, options=None, **kw):
        raise TuningError(f"{options.strategy}: nothing stable (test)")

    monkeypatch.setattr(controller.tuning, "tune", tune)
    with pytest.raises(ReplayDataError, match="every strategy"):
        tune_with_fallback(PlantModel.nominal(), None, lambda m: None)
