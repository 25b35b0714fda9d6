"""harness.run.agents: a name read from a store never chooses code to import."""

import pytest

from harness.store import StoreError


def test_an_entry_point_in_a_stored_meta_is_never_imported_unnamed(copy, tmp_path):
    from harness.run.agents import stored_agent

    meta = {"algo": "evil", "entry_point": "evil_module:factory"}
    with pytest.raises(StoreError, match="runs only when you name it"):
        stored_agent(meta)
    with pytest.raises(StoreError, match="runs only when you name it"):
        stored_agent({"algo": "os:system"})
    assert stored_agent(meta, trusted=("evil_module:factory",)) == "evil_module:factory"
    assert stored_agent({"algo": "sb3_td3", "entry_point": "peers.sb3:sb3_td3"}) == "peers.sb3:sb3_td3"
    assert stored_agent({"algo": "maddpg"}) == "maddpg"
