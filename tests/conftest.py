"""Shared fixtures. Tests import constants and helpers from ``tests/helpers.py``.

In-process tests train tiny models on one torch thread: faster for them, and it does not
oversubscribe a 2-core machine when a test also runs a stage in a subprocess.
"""

from __future__ import annotations

import os
import secrets
import tempfile
from pathlib import Path

import pytest
import torch

from taec.params import Params
from tests.helpers import tiny_dict

torch.set_num_threads(1)


@pytest.fixture
def tiny_params() -> Params:
    """The tiny profile as a validated object."""
    return Params.model_validate(tiny_dict())


_RAY_TOKEN = Path(tempfile.mkdtemp(prefix="taec-ray-")) / "auth_token"
_RAY_TOKEN.write_text(secrets.token_hex(32))
os.environ.setdefault("RAY_AUTH_TOKEN_PATH", str(_RAY_TOKEN))
"""One Ray token for the whole test session: Ray 2.61's ``ray start`` refuses to start
without one (token authentication is on by default), every client needs the same, and a
process keeps the first token it reads, so the private clusters that ``ray.init`` starts
and the tests' own clusters must share it. Set before any test imports Ray."""


@pytest.fixture
def ray_token() -> str:
    """The session's Ray token file (``RAY_AUTH_TOKEN_PATH``, above), for a test that
    starts a cluster of its own."""
    return os.environ["RAY_AUTH_TOKEN_PATH"]
