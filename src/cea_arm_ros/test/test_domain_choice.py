"""domain_id_from_environment: the caller's ROS_DOMAIN_ID, else a reserved free one."""

from cea_arm_ros.processes import DOMAIN_RANGE, domain_id_from_environment


def test_a_set_domain_is_used_and_not_locked(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", " 17 ")
    assert domain_id_from_environment() == (17, None)


def test_unset_or_empty_reserves_a_free_id(monkeypatch):
    for value in (None, "", "  "):
        if value is None:
            monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
        else:
            monkeypatch.setenv("ROS_DOMAIN_ID", value)
        domain, lock = domain_id_from_environment()
        try:
            assert domain in DOMAIN_RANGE and lock is not None
            other, other_lock = domain_id_from_environment()  # reserved: a second call gets another
            other_lock.close()
            assert other != domain
        finally:
            lock.close()


def test_a_released_id_is_not_taken_again_at_once(monkeypatch, tmp_path):
    """The least recently used free id is taken: consecutive tests of one process (whose killed
    peers may linger in the graph until their lease expires) get different domains."""
    from cea_arm_ros import processes

    monkeypatch.setattr(processes, "_LOCK_DIR", tmp_path)
    taken = []
    for _ in range(len(DOMAIN_RANGE)):
        domain, lock = processes.acquire_domain_id()
        lock.close()
        taken.append(domain)
    assert sorted(taken) == list(DOMAIN_RANGE)  # every id once before any is taken again
    domain, lock = processes.acquire_domain_id()
    lock.close()
    assert domain == taken[0]
