"""The graph's Fast DDS profiles: used unless the user chose their own."""
from nash_cl_ros.graph.dds import PROFILES, use_graph_profiles


def test_profiles_file_is_installed_beside_the_module():
    assert PROFILES.is_file() and "initialAnnouncements" in PROFILES.read_text()


def test_set_when_unset():
    environ = {}
    assert use_graph_profiles(environ)
    assert environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(PROFILES)


def test_a_users_own_profiles_are_kept():
    for name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        environ = {name: "/mine.xml"}
        assert not use_graph_profiles(environ)
        assert environ == {name: "/mine.xml"}
