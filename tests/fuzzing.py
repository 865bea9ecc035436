"""The example budgets of the property-based tests (tests/test_fuzz.py, tests/test_fuzz_damage.py): a fixed,
derandomised count in CI (seconds); ``WARPFLY_FUZZ=long`` a random, much longer one run by hand."""

import os

from hypothesis import HealthCheck, settings

LONG = os.environ.get("WARPFLY_FUZZ") == "long"
COMMON = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                                       HealthCheck.data_too_large]}
CI = {"derandomize": True, "database": None}


def budget(ci: int, long: int) -> settings:
    return settings(max_examples=long if LONG else ci, **COMMON, **({} if LONG else CI))
