"""Shared fixtures. Tests import constants and helpers from ``tests/helpers.py``.

In-process tests train tiny models on one torch thread: faster for them, and it does not
oversubscribe a 2-core machine when a test also runs a stage in a subprocess.
"""

from __future__ import annotations

import pytest
import torch

from taec.params import Params
from tests.helpers import tiny_dict

torch.set_num_threads(1)


@pytest.fixture
def tiny_params() -> Params:
    """The tiny profile as a validated object."""
    return Params.model_validate(tiny_dict())
