"""Shared fixtures: seeded generators and the built-in model files (read-only)."""

from pathlib import Path

import numpy as np
import pytest

from workbench.core.resources import models_dir

MODELS = models_dir()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


@pytest.fixture
def models_dir() -> Path:
    return MODELS
