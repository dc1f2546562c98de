import os

import numpy as np
import pytest
from hypothesis import settings

# CI and the mutation run (mutmut sets MUTANT_UNDER_TEST in its test processes) run the property tests on a fixed
# set of examples: a reproducible pass/fail, and a mutant killed or not by the same examples every time; locally
# they explore
settings.register_profile("ci", derandomize=True, deadline=None)
if os.environ.get("CI") or "MUTANT_UNDER_TEST" in os.environ:
    settings.load_profile("ci")

from supercav.eom import PitchModel
from supercav.trimming import trim
from supercav.vehicle import preset


@pytest.fixture(scope="session")
def paper():
    """The paper preset: (vehicle, operating point)."""
    return preset("paper")


@pytest.fixture(scope="session")
def paper_trim(paper):
    return trim(PitchModel(*paper))


@pytest.fixture(scope="session")
def rng():
    return np.random.default_rng(20110107)
