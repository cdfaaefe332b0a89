"""The sweep tests start process pools, each child handed the multiprocessing resource
tracker's pipe. In a pytest-xdist worker that had run graph tests before, spawning a pool's
worker once failed with "bad value(s) in fds_to_keep": a descriptor passed twice, as when the
tracker's descriptor has been closed under it and its number reused by the new child's pipe.
The tests here start from a tracker of their own, as a sweep started from the command line does."""
from multiprocessing import resource_tracker

import pytest

_TRACKER_CALLS = ("ensure_running", "register", "unregister", "getfd")


@pytest.fixture(autouse=True, scope="module")
def own_resource_tracker():
    tracker = resource_tracker.ResourceTracker()
    resource_tracker._resource_tracker = tracker
    for name in _TRACKER_CALLS:  # the module's functions are the singleton's bound methods
        setattr(resource_tracker, name, getattr(tracker, name))
    yield tracker
