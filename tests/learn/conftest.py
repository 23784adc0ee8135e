"""Each learn/ test starts from a fresh cached evaluation SDP.

cvxpy warm-starts the cached policy-evaluation problem (evaluation._evaluation_problem):
its CLARABEL solver is set up once and later solves only update its data, so the numbers of
a nearly singular fit depend on the first problem solved with that layout in the process.
Clearing the cache makes each test independent of the tests that ran before it.
"""

from collections.abc import Iterator

import pytest

from elsa_hitl.learn.opi.evaluation import _evaluation_problem


@pytest.fixture(autouse=True)
def fresh_evaluation_problem() -> Iterator[None]:
    _evaluation_problem.cache_clear()
    yield
