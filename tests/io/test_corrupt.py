"""Corrupt and hostile input: only LogReadError (or ConfigError for a bad map / DBC) escapes,
and the CLI prints one ``Error:`` line with exit code 1."""

from __future__ import annotations

import shutil

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hydrolog.cli.main import cli
from hydrolog.errors import ConfigError, LogReadError
from hydrolog.io import read_log, write_log

from .conftest import make_log

FILE_TARGETS = ["log.csv", "log.mcap", "log.bag", "log.mat", "log.log", "log.asc", "log.blf",
                "log.trc"]


_GOOD: dict = {}


@pytest.fixture(scope="module")
def good_files(tmp_path_factory):
    if _GOOD:
        return _GOOD
    d = tmp_path_factory.mktemp("good")
    log = make_log(n=120)
    out = {}
    for name in FILE_TARGETS:
        write_log(log, d / name)
        out[name] = (d / name).read_bytes()
    write_log(log, d / "ros2_sqlite3", format="ros2-sqlite3")
    write_log(log, d / "ros2_mcap")
    out["ros2_sqlite3"] = d / "ros2_sqlite3"
    out["ros2_mcap"] = d / "ros2_mcap"
    _GOOD.update(out)
    return _GOOD


def _one_error_line(result, *needles):
    assert result.exit_code == 1, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.output
    assert "Traceback" not in result.output
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def _cli(*args):
    return CliRunner().invoke(cli, list(args))


@pytest.mark.parametrize("name", FILE_TARGETS)
def test_empty_file(tmp_path, name):
    p = tmp_path / name
    p.write_bytes(b"")
    _one_error_line(_cli("inspect", str(p)), str(p))
    with pytest.raises(LogReadError, match=str(p)):
        read_log(p)


@pytest.mark.parametrize("name", FILE_TARGETS)
@pytest.mark.parametrize("cut", ["half", "last"])
def test_truncated_file(tmp_path, good_files, name, cut):
    data = good_files[name]
    n = len(data) // 2 if cut == "half" else len(data) - 7
    p = tmp_path / name
    p.write_bytes(data[:n])
    # a text log cut inside a line may still hold usable rows; when it reads, it must say so
    # through a shorter table or an issue; what it must never do is raise anything else
    try:
        log = read_log(p)
    except LogReadError as err:
        assert str(p) in str(err)
        _one_error_line(_cli("convert", str(p), "-o", str(tmp_path / "out.csv")), str(p))
    else:
        assert name in ("log.csv", "log.log", "log.asc", "log.trc", "log.mcap"), f"{name} cut {cut} read"
        assert len(log) < 120 or log.meta.issues
        if name == "log.mcap" and cut == "half":    # MCAP: the complete chunks, and a warning
            assert any("cut short" in w for w in log.meta.warnings)


def test_mcap_flipped_byte_fails_crc(tmp_path, good_files):
    import io

    from mcap.reader import make_reader

    data = bytearray(good_files["log.mcap"])
    chunk = make_reader(io.BytesIO(bytes(data))).get_summary().chunk_indexes[0]
    # inside the zstd chunk: caught by decompression or the chunk CRC
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0xFF
    p = tmp_path / "flip.mcap"
    p.write_bytes(bytes(data))
    _one_error_line(_cli("inspect", str(p)), str(p))


def test_uncompressed_mcap_flipped_byte_fails_crc(tmp_path):
    from mcap.writer import CompressionType, Writer

    p = tmp_path / "plain.mcap"
    with open(p, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE, enable_crcs=True)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/joint_states", "json", sid)
        for k in range(50):
            w.add_message(cid, log_time=k, publish_time=k,
                          data=b'{"name": ["j1", "j2", "j3", "j4"], "position": [1, 2, 3, 4]}')
        w.finish()
    data = bytearray(p.read_bytes())
    k = data.index(b'"position": [1, 2, 3, 4]', len(data) // 3)
    data[k + 14] = ord("7")        # a digit inside a message: valid JSON, wrong CRC
    p.write_bytes(bytes(data))
    with pytest.raises(LogReadError, match="crc|CRC"):
        read_log(p)


@pytest.mark.parametrize("name", FILE_TARGETS)
def test_garbage_with_the_right_suffix(tmp_path, name):
    p = tmp_path / name
    p.write_bytes(b"\x89PNG\r\n\x1a\n not a log at all \x00\xff" * 40)
    _one_error_line(_cli("inspect", str(p)), str(p))


def test_mat_v73_says_what_to_do(tmp_path):
    p = tmp_path / "new.mat"
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 HDF5 schema 1.00 ."
    p.write_bytes(header.ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02IM" + b"\x89HDF\r\n\x1a\n" + b"\x00" * 300)
    _one_error_line(_cli("inspect", str(p)), "v7.3", "-v7", "CSV")


def test_dbc_lacking_a_needed_signal(tmp_path, good_files):
    from hydrolog.io.channelmap import DBC_DIR, MAPS_DIR

    dbc = (DBC_DIR / "lab4dof.dbc").read_text().replace(" SG_ q3 :", " SG_ q3_renamed :")
    (tmp_path / "lacking.dbc").write_text(dbc.replace("VAL_ 257 q3 ", "VAL_ 257 q3_renamed "))
    m = (MAPS_DIR / "can_default.toml").read_text().replace('dbc = "lab4dof.dbc"', 'dbc = "lacking.dbc"')
    (tmp_path / "map.toml").write_text(m)
    p = tmp_path / "log.log"
    p.write_bytes(good_files["log.log"])
    line = _one_error_line(_cli("convert", str(p), "--map", str(tmp_path / "map.toml"), "-o",
                                str(tmp_path / "o.csv")), "lacking.dbc", "q3")
    assert "q3_renamed" in line    # it lists what the DBC has


def test_map_naming_a_topic_that_is_not_there(tmp_path, good_files):
    from hydrolog.io.channelmap import MAPS_DIR

    m = (MAPS_DIR / "ros_default.toml").read_text().replace('topic = "/joint_states"',
                                                            'topic = "/arm/joint_states"')
    (tmp_path / "map.toml").write_text(m)
    p = tmp_path / "log.mcap"
    p.write_bytes(good_files["log.mcap"])
    line = _one_error_line(_cli("convert", str(p), "--map", str(tmp_path / "map.toml"), "-o",
                                str(tmp_path / "o.csv")), "/arm/joint_states", "q1-4")
    assert "/joint_states (sensor_msgs/msg/JointState" in line   # what the file has


def test_bad_map_file_is_a_config_error(tmp_path):
    (tmp_path / "m.toml").write_text('[[channels]]\nchannel = "q{i}"\nunit = "furlong"\n')
    with pytest.raises(ConfigError, match="unknown unit 'furlong'"):
        from hydrolog.io.channelmap import load_channel_map

        load_channel_map(tmp_path / "m.toml")


def test_ros2_folder_with_broken_storage(tmp_path, good_files):
    for name in ("ros2_sqlite3", "ros2_mcap"):
        d = tmp_path / name
        shutil.copytree(good_files[name], d)
        store = next(p for p in d.iterdir() if p.suffix in (".db3", ".mcap"))
        store.write_bytes(store.read_bytes()[: store.stat().st_size // 2])
        _one_error_line(_cli("inspect", str(d)), str(d))


# ---------------------------------------------------------------- fuzzing every reader
SUFFIXES = [".csv", ".mcap", ".bag", ".mat", ".log", ".asc", ".blf", ".trc", ".db3"]


def _read_only_logreaderror(p):
    try:
        read_log(p)
    except (LogReadError, ConfigError):
        pass


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=600), suffix=st.sampled_from(SUFFIXES))
def test_random_bytes_never_escape(tmp_path, data, suffix):
    p = tmp_path / f"fuzz{suffix}"
    p.write_bytes(data)
    _read_only_logreaderror(p)


@pytest.fixture
def good_files_once(good_files):
    return None     # builds _GOOD; hypothesis must not print the files in its examples


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(FILE_TARGETS), frac=st.floats(0, 1), flip=st.integers(0, 255),
       mode=st.sampled_from(["cut", "flip", "cut+flip"]))
def test_random_truncations_and_flips_never_escape(tmp_path, good_files_once, name, frac, flip, mode):
    data = bytearray(_GOOD[name])
    k = int(frac * (len(data) - 1))
    if "flip" in mode:
        data[k] ^= flip or 1
    if "cut" in mode:
        data = data[:k]
    p = tmp_path / name
    p.write_bytes(bytes(data))
    _read_only_logreaderror(p)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(storage=st.sampled_from(["ros2_sqlite3", "ros2_mcap"]), frac=st.floats(0, 1),
       flip=st.integers(0, 255), cut=st.booleans(), yaml=st.booleans())
def test_random_damage_to_ros2_bag_folders_never_escapes(tmp_path_factory, good_files_once, storage,
                                                          frac, flip, cut, yaml):
    d = tmp_path_factory.mktemp("bag") / storage
    shutil.copytree(_GOOD[storage], d)
    target = d / "metadata.yaml" if yaml else next(p for p in d.iterdir() if p.suffix in (".db3", ".mcap"))
    data = bytearray(target.read_bytes())
    k = int(frac * (len(data) - 1))
    data[k] ^= flip or 1
    if cut:
        data = data[:k]
    target.write_bytes(bytes(data))
    _read_only_logreaderror(d)
