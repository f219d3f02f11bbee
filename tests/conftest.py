"""Shared fixtures. Tests import constants and helpers from ``tests/helpers.py``.

In-process tests train tiny models on one torch thread: faster for them, and it does not
oversubscribe a 2-core machine when a test also runs a stage in a subprocess.
"""

from __future__ import annotations

import secrets

import pytest
import torch

from taec.params import Params
from tests.helpers import tiny_dict

torch.set_num_threads(1)


@pytest.fixture
def tiny_params() -> Params:
    """The tiny profile as a validated object."""
    return Params.model_validate(tiny_dict())


@pytest.fixture
def ray_token(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> str:
    """A Ray cluster token for a test's own cluster: Ray 2.61's ``ray start`` refuses to
    start without one (token authentication is on by default), and every client needs
    the same. Written to a temporary file that ``RAY_AUTH_TOKEN_PATH`` names, here and in
    the processes the test starts; returns the path."""
    path = tmp_path_factory.mktemp("ray") / "auth_token"
    path.write_text(secrets.token_hex(32))
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(path))
    return str(path)
