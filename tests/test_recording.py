"""Stream overrides, stamp cleaning and the shared unit conversions of finalize_series."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from wrenchid.cli import cli_text
from wrenchid.errors import ConfigError, LogError, StreamMissing
from wrenchid.recording import (
    ReadOptions,
    Recording,
    Source,
    TopicInfo,
    TopicSpec,
    clean_stamps,
    finalize_series,
    parse_topic_overrides,
    resolve_candidates,
)
from wrenchid.vehicle import FtSensor


def test_topic_spec_parses_paths_and_indices() -> None:
    s = TopicSpec.parse("/mavros/esc_status:esc_status[2].rpm")
    assert s.topic == "/mavros/esc_status"
    assert s.field == ("esc_status", 2, "rpm")
    assert s.field_text == "esc_status[2].rpm"
    assert TopicSpec.parse("/imu").field == ()
    assert TopicSpec.parse("esc_status:esc[0].esc_rpm").field == ("esc", 0, "esc_rpm")


@pytest.mark.parametrize("bad", ["", ":x", "/t:", "/t:a..b", "/t:1abc", "/t:a[x]"])
def test_topic_spec_rejects_bad_text(bad: str) -> None:
    with pytest.raises(ConfigError):
        TopicSpec.parse(bad)


def test_an_index_list_names_each_element_once() -> None:
    assert TopicSpec.parse("/e:esc[3,0,2,1].rpm").field == ("esc", (3, 0, 2, 1), "rpm")
    with pytest.raises(ConfigError, match=r"the index list \[0,0,1,0\] repeats 0; name each "
                                          r"element once"):
        TopicSpec.parse("/e:esc[0,0,1,0].rpm")


def test_overrides_need_stream_and_topic() -> None:
    got = parse_topic_overrides(["imu=/imu/data", "rotor_speed=/motors:velocity"])
    assert got["imu"].topic == "/imu/data" and got["rotor_speed"].field == ("velocity",)
    with pytest.raises(ConfigError, match="expected STREAM=TOPIC"):
        parse_topic_overrides(["/imu/data"])


def test_override_errors_name_the_parameter_and_the_command_line_shows_its_option() -> None:
    with pytest.raises(ConfigError) as bad:
        parse_topic_overrides(["imu=/imu:a..b"])
    assert bad.value.param == "topics"
    assert str(bad.value).startswith("`topics` imu: expected a field path like a.b[2].c")
    assert cli_text(bad.value).startswith("--topic imu: expected a field path like a.b[2].c")
    rec = Recording(path=Path("f.mcap"), format="mcap", start_ns=0, end_ns=0, topics=(),
                    streams={})
    with pytest.raises(StreamMissing) as missing:
        rec.stream("imu")
    assert missing.value.param == "topics"
    assert str(missing.value).endswith("name one with `topics` imu=TOPIC[:field]")
    assert cli_text(missing.value).endswith("name one with --topic imu=TOPIC[:field]")
    with pytest.raises(ConfigError) as in_file:  # a vehicle file's topics: entry names the file
        ReadOptions.build(SimpleNamespace(source="v.yaml", topics={"imu": ":x"}, n_rotors=4,
                                          pole_pairs=None, ft_sensor=None))
    assert in_file.value.param is None and str(in_file.value).startswith("v.yaml: topics.imu: ")


def test_clean_stamps_sorts_dedups_and_drops_nonfinite() -> None:
    t = np.array([0, 10, 5, 20, 20, 30], dtype=np.int64)
    v = np.array([[0.0], [1.0], [0.5], [2.0], [2.5], [np.nan]])
    issues: list = []
    t2, v2 = clean_stamps(t, v, "imu", issues)
    np.testing.assert_array_equal(t2, [0, 5, 10, 20])
    np.testing.assert_array_equal(v2[:, 0], [0.0, 0.5, 1.0, 2.5])
    assert {i.kind for i in issues} == {"nonfinite", "unsorted", "duplicate"}


def test_rpm_and_erpm_conversions() -> None:
    t = np.arange(3, dtype=np.int64)
    rpm = np.array([[6000.0], [-6000.0], [0.0]])
    src = Source("/esc", "x", unit="rpm")
    s = finalize_series("rotor_speed", t, rpm, src, ReadOptions(), [])
    np.testing.assert_allclose(s.values[:, 0], [200 * math.pi, 200 * math.pi, 0.0])
    esrc = Source("/esc", "x", unit="erpm")
    s = finalize_series("rotor_speed", t, rpm * 7, esrc, ReadOptions(pole_pairs=7), [])
    np.testing.assert_allclose(s.values[:, 0], [200 * math.pi, 200 * math.pi, 0.0])
    with pytest.raises(LogError, match="pole_pairs"):
        finalize_series("rotor_speed", t, rpm, esrc, ReadOptions(), [], path="log.mcap")


def test_ft_wrench_is_moved_to_body_origin_and_sign_follows_measures() -> None:
    # sensor 0.1 m below the origin, same axes; it measures the wrench the vehicle applies to it
    ft = FtSensor(position=np.array([0.0, 0.0, 0.1]), rotation=np.eye(3), measures="by_vehicle")
    w = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    s = finalize_series("ft_wrench", np.array([0]), w, Source("/ft", "x"),
                        ReadOptions(ft_sensor=ft), [])
    # on the vehicle: -1 N along x at z = 0.1 m: torque (0,0,0.1) x (-1,0,0) = (0, -0.1, 0)
    np.testing.assert_allclose(s.values, [[-1.0, 0.0, 0.0, 0.0, -0.1, 0.0]], atol=1e-15)


def test_rotor_width_is_checked_against_vehicle() -> None:
    with pytest.raises(LogError, match="expected 4 rotors"):
        finalize_series("rotor_speed", np.arange(2), np.ones((2, 6)), Source("/m", "x"),
                        ReadOptions(n_rotors=4), [], path="a.bag")


def test_strict_mode_turns_issues_into_errors() -> None:
    with pytest.raises(LogError, match="strict"):
        finalize_series("imu", np.array([1, 0]), np.zeros((2, 6)), Source("/imu", "x"),
                        ReadOptions(strict=True), [], path="a.bag")


def test_resolve_candidates_prefers_priority_and_reports_ties() -> None:
    chosen, amb = resolve_candidates(
        {"attitude": [("/mocap", 3), ("/imu", 1)], "imu": [("/a", 1), ("/b", 1)]}, {}
    )
    assert chosen == {"attitude": "/mocap"}
    assert amb == {"imu": ("/a", "/b")}


def test_recording_stream_errors_name_candidates() -> None:
    rec = Recording(path=__import__("pathlib").Path("f.mcap"), format="mcap", start_ns=0,
                    end_ns=1, topics=(TopicInfo("/a", "sensor_msgs/msg/Imu", 1, 0, 0, 0.0),),
                    streams={}, ambiguous={"imu": ("/a", "/b")})
    with pytest.raises(StreamMissing, match=r"several topics could provide it \(/a, /b\)"):
        rec.stream("imu")
    with pytest.raises(StreamMissing, match=r"stream attitude not found; topics present: /a"):
        rec.stream("attitude")


def test_topic_spec_with_a_listed_index() -> None:
    """``esc[0,1,2,3].esc_rpm``, as inspect prints a source it chose, parses back to itself and
    expands to one path per element."""
    from wrenchid.recording import TopicSpec

    spec = TopicSpec.parse("esc_status:esc[0,1,2,3].esc_rpm")
    assert spec.field == ("esc", (0, 1, 2, 3), "esc_rpm") and spec.has_list
    assert spec.field_text == "esc[0,1,2,3].esc_rpm"
    assert spec.expanded() == [f"esc[{i}].esc_rpm" for i in range(4)]
    one = TopicSpec.parse("esc_status:esc[2].esc_rpm")
    assert one.field == ("esc", 2, "esc_rpm") and not one.has_list
