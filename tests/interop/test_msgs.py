"""rcp_msgs against ROS 2's own tools.

- rosidl's parsers (rosidl_adapter for .msg/.srv/.action, rosidl_parser for the IDL it generates) accept
  every interface file of the package, and the package manifest and CMakeLists name them all;
- the definition texts of the standard types equal the .msg files the ROS wheels ship;
- the Rust CDR of every type that has a Python message class equals what rclpy's serializer writes
  for the same values (sample values with every field different, and default values);
- the rosbag2 schema texts let mcap_ros2 decode and encode every type's CDR, written to and read
  back from a real MCAP file, including the types no wheel ships (tf2_msgs, rcp_msgs).

The Rust side comes from the `dump_definitions` example of the rcp_msgs crate.
"""
import importlib
import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from conftest import BIN_DIR, REPO

MSGS = REPO / "msgs"
WHEEL_SHARE = Path(sys.prefix) / "share"
# An empty ROS structure goes over the wire as this one uint8; no Python class has the field.
PLACEHOLDER = "structure_needs_at_least_one_member"


@pytest.fixture(scope="module")
def dump_output() -> dict:
    exe = BIN_DIR / "examples" / "dump_definitions"
    if exe.exists():
        cmd = [str(exe)]
    else:
        cmd = ["cargo", "run", "--quiet", "--release", "-p", "rcp_msgs", "--example", "dump_definitions"]
    out = subprocess.run(cmd, cwd=REPO, capture_output=True, check=True, timeout=1800)
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def dump(dump_output) -> dict:
    types = dump_output["types"]
    assert len(types) >= 50, f"only {len(types)} types dumped"
    return types


@pytest.fixture(scope="module")
def dump_fixtures(dump_output) -> dict:
    return dump_output["fixtures"]


def interface_files() -> list[Path]:
    return sorted(p for kind in ("msg", "srv", "action") for p in (MSGS / kind).glob(f"*.{kind}"))


def std_files() -> list[Path]:
    return sorted((MSGS / "std").glob("*/msg/*.msg"))


def _rel(p: Path) -> str:
    return str(p.relative_to(MSGS))


# ---- rosidl accepts every interface file


@pytest.mark.parametrize("path", interface_files() + std_files(), ids=_rel)
def test_rosidl_parses_interface_file(path: Path, tmp_path: Path):
    from rosidl_adapter import convert_to_idl
    from rosidl_adapter.parser import parse_action_file, parse_message_file, parse_service_file
    from rosidl_parser.definition import Action, IdlLocator, Message, Service
    from rosidl_parser.parser import parse_idl_file

    if path.is_relative_to(MSGS / "std"):
        package_dir, package = path.parents[1], path.parents[1].name
    else:
        package_dir, package = MSGS, "rcp_msgs"
    parse = {".msg": parse_message_file, ".srv": parse_service_file, ".action": parse_action_file}[path.suffix]
    spec = parse(package, str(path))
    assert spec is not None

    idl = convert_to_idl(package_dir, package, path.relative_to(package_dir), tmp_path)
    idl_file = parse_idl_file(IdlLocator(tmp_path, idl.relative_to(tmp_path)))
    kind = {".msg": Message, ".srv": Service, ".action": Action}[path.suffix]
    [element] = idl_file.content.get_elements_of_type(kind)
    name = element.structure.namespaced_type if kind is Message else element.namespaced_type
    assert (name.namespaces[0], name.name) == (package, path.stem)


def test_package_manifest_and_cmake_name_every_interface():
    root = ET.parse(MSGS / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "rcp_msgs"
    assert root.findtext("member_of_group") == "rosidl_interface_packages"
    depends = {e.text for e in root.findall("depend")}
    assert {"builtin_interfaces", "std_msgs", "geometry_msgs", "trajectory_msgs"} <= depends

    cmake = (MSGS / "CMakeLists.txt").read_text()
    listed = set(re.findall(r'"((?:msg|srv|action)/[^"]+)"', cmake))
    assert listed == {_rel(p) for p in interface_files()}
    assert "rosidl_generate_interfaces" in cmake
    # Every package a definition refers to is a declared dependency.
    referenced = set()
    for p in interface_files():
        referenced |= set(re.findall(r"^\s*([a-z_]+)/[A-Z]\w*", p.read_text(), flags=re.M))
    assert referenced <= depends | {"rcp_msgs"}, referenced - depends


# ---- standard definitions are the ROS ones


def test_standard_definitions_equal_the_wheel_files(dump):
    compared = []
    for name, entry in dump.items():
        pkg, kind, typ = name.split("/")
        wheel_file = WHEEL_SHARE / pkg / kind / f"{typ}.msg"
        if pkg == "rcp_msgs" or not wheel_file.exists():
            continue
        assert entry["definition"] == wheel_file.read_text(), f"{name} differs from {wheel_file}"
        assert (MSGS / "std" / pkg / "msg" / f"{typ}.msg").read_text() == wheel_file.read_text()
        compared.append(name)
    for must in ("sensor_msgs/msg/JointState", "nav_msgs/msg/Odometry", "geometry_msgs/msg/TransformStamped",
                 "std_msgs/msg/Header", "trajectory_msgs/msg/JointTrajectory", "rosgraph_msgs/msg/Clock",
                 # what every node publishes on /rosout and /parameter_events, and its dependencies
                 "rcl_interfaces/msg/Log", "rcl_interfaces/msg/ParameterEvent", "rcl_interfaces/msg/Parameter",
                 "rcl_interfaces/msg/ParameterValue"):
        assert must in compared
    # tf2_msgs has no wheel; its definition is the ROS one, one line.
    assert dump["tf2_msgs/msg/TFMessage"]["definition"] == "geometry_msgs/TransformStamped[] transforms\n"


def test_project_definitions_are_the_interface_files(dump):
    for p in interface_files():
        text = p.read_text()
        if p.suffix == ".msg":
            assert dump[f"rcp_msgs/msg/{p.stem}"]["definition"] == text
            continue
        parts = {".srv": ["Request", "Response"], ".action": ["Goal", "Result", "Feedback"]}[p.suffix]
        sections = "\n".join(dump[f"rcp_msgs/{p.suffix[1:]}/{p.stem}_{s}"]["definition"].rstrip("\n") for s in parts)
        assert sections.split("\n") == [line for line in text.rstrip("\n").split("\n") if line != "---"]


# ---- CDR equals rclpy's


def _python_class(type_name: str):
    """The rclpy message class of `pkg/msg/Type` (or `pkg/Type`), or None without a wheel."""
    parts = type_name.split("/")
    pkg, typ = parts[0], parts[-1]
    kind = parts[1] if len(parts) == 3 else "msg"
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), typ)
    except (ImportError, AttributeError):
        return None


def _to_python(field_type: str, value):
    m = re.fullmatch(r"sequence<([^,>]+)(?:, ?\d+)?>", field_type) or re.fullmatch(r"(.+)\[(\d+)\]", field_type)
    if m:
        element = m.group(1)
        if element == "octet":
            # rclpy holds a `byte[]` as one-byte bytes objects and reads it back that way.
            return [bytes([v]) for v in value]
        if "/" in element:
            cls = _python_class(element)
            return [_build(cls, v) for v in value]
        return list(value)
    if "/" in field_type:
        return _build(_python_class(field_type), value)
    return value


def _build(cls, data: dict):
    msg = cls()
    types = msg.get_fields_and_field_types()
    for name, value in data.items():
        if name == PLACEHOLDER:
            continue
        setattr(msg, name, _to_python(types[name], value))
    return msg


# Sizes of rosidl's basic types in CDR.
_BASIC_SIZES = {"boolean": 1, "octet": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2, "int32": 4,
                "uint32": 4, "int64": 8, "uint64": 8, "float": 4, "double": 8}


class _CdrLayout:
    """Walks an rclpy message the way CDR lays it out and records which body bytes are alignment
    padding. Fast CDR leaves padding bytes uninitialised, so only the other bytes can be compared."""

    def __init__(self):
        self.pos = 0
        self.padding: set[int] = set()

    def _align(self, n: int):
        while self.pos % n:
            self.padding.add(self.pos)
            self.pos += 1

    def _basic(self, typename: str):
        size = _BASIC_SIZES[typename]
        self._align(size)
        self.pos += size

    def value(self, slot_type, value):
        from rosidl_parser.definition import AbstractSequence, AbstractString, Array, BasicType, NamespacedType

        if isinstance(slot_type, BasicType):
            self._basic(slot_type.typename)
        elif isinstance(slot_type, AbstractString):
            self._align(4)
            self.pos += 4 + len(value.encode()) + 1
        elif isinstance(slot_type, NamespacedType):
            self.message(value)
        elif isinstance(slot_type, Array):
            for element in value:
                self.value(slot_type.value_type, element)
        elif isinstance(slot_type, AbstractSequence):
            self._basic("uint32")
            for element in value:
                self.value(slot_type.value_type, element)
        else:
            raise TypeError(f"unexpected slot type {slot_type!r}")

    def message(self, msg):
        names = list(msg.get_fields_and_field_types())
        if not names:
            self._basic("uint8")  # the placeholder member of an empty structure
        for name, slot_type in zip(names, msg.SLOT_TYPES):
            self.value(slot_type, getattr(msg, name))


def _compare_with_rclpy(name: str, msg, rust_hex: str) -> str | None:
    """None when the Rust CDR equals rclpy's for `msg` on every byte that is not padding."""
    from rclpy.serialization import deserialize_message, serialize_message

    ours, theirs = bytes.fromhex(rust_hex), serialize_message(msg)
    layout = _CdrLayout()
    layout.message(msg)
    if len(ours) != 4 + layout.pos:
        return f"{name}: {len(ours)} bytes, the layout has {4 + layout.pos}"
    # rclpy returns its whole serialization buffer, sized by an estimate: bytes past the message
    # are whatever the buffer held.
    if len(theirs) < len(ours):
        return f"{name}: rclpy wrote {len(theirs)} bytes, Rust {len(ours)}"
    differ = [i for i in range(len(ours)) if ours[i] != theirs[i] and (i - 4) not in layout.padding]
    if differ:
        return f"{name}: bytes {differ[:8]} differ\n  rclpy {theirs.hex()}\n  rust  {ours.hex()}"
    if any(ours[4 + i] for i in layout.padding):
        return f"{name}: Rust padding is not zero"
    if deserialize_message(ours, type(msg)) != msg:
        return f"{name}: rclpy reads the Rust bytes as a different message"
    return None


def test_cdr_equals_rclpy_serialization(dump):
    checked, failures = [], []
    for name, entry in dump.items():
        cls = _python_class(name)
        if cls is None:
            continue
        for what, msg, rust_hex in (("sample", _build(cls, entry["sample"]), entry["sample_cdr"]),
                                    ("default", cls(), entry["default_cdr"])):
            problem = _compare_with_rclpy(f"{name} {what}", msg, rust_hex)
            if problem:
                failures.append(problem)
        checked.append(name)
    assert not failures, "\n".join(failures)
    for must in ("sensor_msgs/msg/JointState", "nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseWithCovarianceStamped",
                 "trajectory_msgs/msg/JointTrajectory", "std_msgs/msg/Empty", "sensor_msgs/msg/CompressedImage",
                 "action_msgs/msg/GoalStatusArray", "rcl_interfaces/msg/Log", "rcl_interfaces/msg/ParameterEvent"):
        assert must in checked, f"{must} was not compared with rclpy"


def test_joint_state_bytes_equal_rclpy_exactly(dump_fixtures):
    """The fixture JointState's layout has no padding, so every byte must equal rclpy's."""
    from rclpy.serialization import serialize_message

    fixture = dump_fixtures["sensor_msgs/msg/JointState"]
    msg = _build(_python_class("sensor_msgs/msg/JointState"), fixture["value"])
    layout = _CdrLayout()
    layout.message(msg)
    assert not layout.padding and layout.pos % 4 == 0, "the fixture was chosen to need no padding"
    theirs = serialize_message(msg)
    ours = bytes.fromhex(fixture["cdr"])
    # rclpy's buffer may run past the message (see _compare_with_rclpy); the message itself is exact.
    assert theirs[:len(ours)] == ours


# ---- schema texts work for an independent MCAP reader


def _assert_same(decoded, expected, path: str):
    if isinstance(expected, dict):
        for key, value in expected.items():
            if key != PLACEHOLDER:
                _assert_same(getattr(decoded, key), value, f"{path}.{key}")
    elif isinstance(expected, list):
        got = list(decoded)
        assert len(got) == len(expected), f"{path}: {len(got)} elements, expected {len(expected)}"
        for i, (g, e) in enumerate(zip(got, expected)):
            _assert_same(g, e, f"{path}[{i}]")
    elif _is_signed_byte(decoded) and isinstance(expected, int) and 128 <= expected <= 255:
        # rosbags reads a `byte` (an octet) as int8: the same bit pattern, shown signed.
        assert int(decoded) & 0xFF == expected, f"{path}: {decoded!r} != {expected!r}"
    else:
        assert decoded == expected, f"{path}: {decoded!r} != {expected!r}"


def _is_signed_byte(value) -> bool:
    return getattr(getattr(value, "dtype", None), "name", None) == "int8"


def test_schema_text_form(dump):
    for name, entry in dump.items():
        schema = entry["schema"]
        assert schema.startswith(entry["definition"]), name
        blocks = schema.split("\n" + "=" * 80 + "\n")
        nested = [b.split("\n", 1)[0] for b in blocks[1:]]
        assert all(line.startswith("MSG: ") for line in nested), name
        assert len(nested) == len(set(nested)), f"{name} repeats a nested type"


def _mcap_ros2_can_parse(schema_name: str, schema: str) -> bool:
    """mcap_ros2 0.6 only accepts message names matching ^[A-Z][A-Za-z0-9]*$, so the action and
    service parts (`Walk_Goal`, `ListGrabStrategies_Request`) are beyond it; rosbags reads those."""
    names = [schema_name] + re.findall(r"^MSG: (\S+)$", schema, flags=re.M)
    return all(re.fullmatch(r"[A-Z][A-Za-z0-9]*", n.split("/")[-1]) for n in names)


def test_mcap_ros2_decodes_and_encodes_our_cdr(dump, tmp_path):
    from mcap.reader import make_reader
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory
    from mcap_ros2.writer import Writer

    names = [n for n, e in dump.items() if _mcap_ros2_can_parse(n, e["schema"])]
    for must in ("sensor_msgs/msg/JointState", "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage",
                 "rcp_msgs/msg/RcpLine", "rcp_msgs/msg/ObjectDetections", "rcp_msgs/msg/TrajectoryStatus",
                 "rcp_msgs/msg/Notification", "rcp_msgs/msg/LinkState", "rcl_interfaces/msg/Log",
                 "rcl_interfaces/msg/ParameterEvent"):
        assert must in names

    path = tmp_path / "all_types.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        for name in names:
            entry = dump[name]
            schema = writer.register_msgdef(name, entry["schema"])
            message = {k: v for k, v in entry["sample"].items() if k != PLACEHOLDER}
            writer.write_message(f"/{name.replace('/', '_')}", schema, message, log_time=1, publish_time=1)
        writer.finish()

    seen = set()
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, _channel, message, decoded in reader.iter_decoded_messages():
            entry = dump[schema.name]
            # mcap_ros2's own encoder, driven by our schema, writes the bytes our Rust encoder writes ...
            assert message.data.hex() == entry["sample_cdr"], f"{schema.name}: encodings differ"
            # ... and its decoder reads back every sample value.
            _assert_same(decoded, entry["sample"], schema.name)
            seen.add(schema.name)
    assert seen == set(names)

    # The Rust bytes themselves decode too (the path a bag written by the recorder takes).
    factory = DecoderFactory()
    for i, name in enumerate(names):
        entry = dump[name]
        decoder = factory.decoder_for("cdr", Schema(id=i + 1, name=name, encoding="ros2msg",
                                                    data=entry["schema"].encode()))
        _assert_same(decoder(bytes.fromhex(entry["sample_cdr"])), entry["sample"], name)


def test_rosbags_decodes_every_type_from_its_schema(dump):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    for name, entry in dump.items():
        types = get_types_from_msg(entry["schema"], name)
        store = get_typestore(Stores.EMPTY)
        store.register(types)
        # rosbags spells some root names its own way (srv parts get a `/msg/`); the root comes first.
        root = next(iter(types))
        decoded = store.deserialize_cdr(bytes.fromhex(entry["sample_cdr"]), root)
        _assert_same(decoded, entry["sample"], name)
        assert store.serialize_cdr(decoded, root).hex() == entry["sample_cdr"], f"{name}: rosbags re-encodes differently"


# ---- type hashes equal rosidl's


def _rosidl_type_hashes(tmp_path: Path) -> dict:
    """Every type hash rosidl_generator_type_description computes for the project's package, plus
    the ones the standard wheels ship."""
    from rosidl_adapter import convert_to_idl
    from rosidl_generator_type_description import generate_type_hash

    hashes = {}
    for json_file in WHEEL_SHARE.glob("*/*/*.json"):
        try:
            for h in json.loads(json_file.read_text()).get("type_hashes", []):
                hashes[h["type_name"]] = h["hash_string"]
        except (ValueError, AttributeError):
            continue

    idl_dir, out_dir = tmp_path / "idl", tmp_path / "out"
    idls = [convert_to_idl(MSGS, "rcp_msgs", p.relative_to(MSGS), idl_dir) for p in interface_files()]
    args = {
        "package_name": "rcp_msgs",
        "output_dir": str(out_dir),
        "idl_tuples": [f"{idl_dir}:{p.relative_to(idl_dir)}" for p in idls],
        "include_paths": [f"{d.name}:{d}" for d in WHEEL_SHARE.iterdir() if d.is_dir()],
    }
    args_file = tmp_path / "args.json"
    args_file.write_text(json.dumps(args))
    for generated in generate_type_hash(str(args_file)):
        for h in json.loads(Path(generated).read_text())["type_hashes"]:
            hashes[h["type_name"]] = h["hash_string"]
    return hashes


def test_type_hashes_equal_rosidl(dump, tmp_path):
    expected = _rosidl_type_hashes(tmp_path)
    compared, failures = [], []
    for name, entry in dump.items():
        if name not in expected:
            continue
        if entry["type_hash"] != expected[name]:
            failures.append(f"{name}: ours {entry['type_hash']}, rosidl {expected[name]}")
        compared.append(name)
    assert not failures, "\n".join(failures)
    # Only tf2_msgs has neither a wheel nor files here.
    assert set(dump) - set(compared) == {"tf2_msgs/msg/TFMessage"}
