import numpy as np
import pytest

from segdrop.cases import ResolvedCase
from segdrop.config import Case, Numerics


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def resolved(numerics=None, **case):
    """A ResolvedCase from keyword case parameters (test helper)."""
    return ResolvedCase(case=Case(**case), numerics=numerics or Numerics(), swept=())
