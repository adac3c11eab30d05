"""The stack's Fast DDS participant profile: installed, well-formed, used unless the user names one."""

import xml.etree.ElementTree as ET

from cea_arm_ros.processes import PROFILE_VARIABLES, discovery_profile, ros_environment, use_discovery_profile

NS = {"f": "http://www.eprosima.com"}


def test_the_installed_profile_shortens_the_announcement_period_only():
    path = discovery_profile()
    assert path is not None and path.is_file()
    participant = ET.parse(path).getroot().find("f:profiles/f:participant", NS)
    assert participant.get("is_default_profile") == "true"
    lease = participant.find("f:rtps/f:builtin/f:discovery_config/f:leaseAnnouncement", NS)
    period = int(lease.find("f:sec", NS).text) + int(lease.find("f:nanosec", NS).text) * 1e-9
    assert 0 < period < 3.0  # Fast DDS's default is 3 s
    # the lease itself stays Fast DDS's default (the docs' 20 s for a killed peer)
    assert participant.find("f:rtps/f:builtin/f:discovery_config/f:leaseDuration", NS) is None
    # writers keep Fast DDS's defaults (a shorter heartbeat was tried and not kept: doc/measurements.md)
    assert ET.parse(path).getroot().find("f:profiles/f:data_writer", NS) is None


def test_a_process_environment_gets_it_unless_the_user_names_a_profile_file():
    base = {k: v for k, v in {"PATH": "/bin"}.items()}
    assert ros_environment(base=base)["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(discovery_profile())
    for name in PROFILE_VARIABLES:
        env = {name: "my_profile.xml"}
        use_discovery_profile(env)
        assert env == {name: "my_profile.xml"}
