"""Each test run holds the ROS domains it uses (test/conftest.py): a concurrent run on the same
machine (CI beside a developer's suite) is given another, never the same one."""
from __future__ import annotations

import os

from conftest import DOMAIN_LOCKS, hold_domain


def test_a_domain_held_by_a_run_is_not_given_to_another():
    mine = int(os.environ["ROS_DOMAIN_ID"])           # this test's, held by its fixture
    other, lock = hold_domain(mine)                   # what a second run asking for it gets
    try:
        assert other != mine and 1 <= other <= 100
        assert (DOMAIN_LOCKS / f"{mine}.lock").exists()
    finally:
        lock.close()
    again, lock = hold_domain(other)                  # released, it is free again
    lock.close()
    assert again == other
