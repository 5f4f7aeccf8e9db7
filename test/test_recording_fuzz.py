"""Property-based fuzzing of the recording readers (issue 8, item 7): a mutated MCAP file or
metadata.yaml gives the documented error (RecordingError, one line naming the file) or a read
that is correct, never another exception.

Mutations of a small real recording (bit flips, truncations, splices with itself and with
another recording) through the analysis reader, the player's reader and rcac-recover; texts
for metadata.yaml (mutated real ones, nested documents, arbitrary text and bytes). A correct
read holds only messages of the originals and, for the recording's own run, the original
values at the samples it has. Derandomized (fixed examples), bounded, a few seconds.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.interface.topics import DEFAULT_TOPICS
from rcac_friction_ros.recording import RecordingError, RunWriter, load_run, mcap_file, recover
from rcac_friction_ros.recording.metadata import (
    INFO_RECORD,
    SCENARIO_RECORD,
    info_record,
    scenario_record,
)
from rcac_friction_ros.recording.offline import result_messages
from rcac_friction_ros.recording.reader import iter_messages, mcap_files, scan_recording
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

SAMPLE_NS = 1_000_000
SPECS = {spec.name: spec for spec in DEFAULT_TOPICS}
FUZZ = settings(
    derandomize=True,
    database=None,
    deadline=None,
    max_examples=150,
    suppress_health_check=[HealthCheck.too_slow],
)


def _record(path: Path, result) -> Path:
    """``result`` as a bag directory in 2 KiB chunks (many chunks in a small file)."""
    per_topic = result_messages(result)
    with RunWriter(path, chunk_size_bytes=2048) as writer:
        writer.add_metadata(
            INFO_RECORD, info_record(result.scenario, writer='fuzz', clock='sim', start_time_ns=1)
        )
        writer.add_metadata(SCENARIO_RECORD, scenario_record(result.scenario))
        for topic in per_topic:
            writer.add_topic(SPECS[topic])
        for k in range(result.times_s.size):
            for topic, (samples, messages) in per_topic.items():
                for index in np.flatnonzero(samples == k):
                    writer.write(topic, messages[index], k * SAMPLE_NS)
    return writer.mcap_path


class Corpus:
    """Two small recordings, their message sets, and a scratch bag directory."""

    def __init__(self, root: Path):
        self.result = simulate(load_scenario(resolve_scenario('example_5_1')), duration_s=0.06)
        other = simulate(load_scenario(resolve_scenario('example_5_3')), duration_s=0.04)
        self.mcap = _record(root / 'original', self.result)
        self.other = _record(root / 'other', other).read_bytes()
        self.data = self.mcap.read_bytes()
        self.metadata_yaml = (root / 'original' / 'metadata.yaml').read_text()
        self.messages = set()
        for result in (self.result, other):
            for topic, (_, messages) in result_messages(result).items():
                self.messages |= {(topic, data) for data in messages}
        self.scratch = root / 'scratch'
        self.scratch_mcap = self.scratch / 'scratch_0.mcap'
        self.root = root

    def write(self, data: bytes) -> Path:
        shutil.rmtree(self.scratch, ignore_errors=True)
        self.scratch.mkdir()
        self.scratch_mcap.write_bytes(data)
        return self.scratch


@pytest.fixture(scope='module')
def corpus(tmp_path_factory):
    return Corpus(tmp_path_factory.mktemp('fuzz'))


def _mutations(size: int, other_size: int):
    """(kind, argument): 1-3 bit flips at distinct offsets; a cut (anywhere, or in the second
    half, where the messages are); a splice data[:a] + data[b:] (a != b) or + other[b:]."""
    position = st.integers(0, size - 1)
    flips = st.lists(
        st.tuples(position, st.integers(0, 7)), min_size=1, max_size=3, unique_by=lambda f: f[0]
    )
    offset = st.integers(0, size)
    return st.one_of(
        st.tuples(st.just('flip'), flips),
        st.tuples(st.just('cut'), offset | st.integers(size // 2, size - 1)),
        st.tuples(st.just('splice'), st.tuples(offset, offset).filter(lambda ab: ab[0] != ab[1])),
        st.tuples(st.just('splice_other'), st.tuples(offset, st.integers(0, other_size))),
    )


def _apply(corpus: Corpus, mutation) -> bytes:
    kind, argument = mutation
    data = corpus.data
    if kind == 'flip':
        flipped = bytearray(data)
        for offset, bit in argument:
            flipped[offset] ^= 1 << bit
        return bytes(flipped)
    if kind == 'cut':
        return data[:argument]
    start, resume = argument
    return data[:start] + (data if kind == 'splice' else corpus.other)[resume:]


def _assert_documented(error: RecordingError, corpus: Corpus) -> None:
    text = str(error)
    assert '\n' not in text and str(corpus.scratch) in text, text


def _assert_correct_run(loaded, corpus: Corpus) -> None:
    """The values read are the original ones at their samples (NaN where none was kept)."""
    original = corpus.result
    result = loaded.result
    n = result.times_s.size
    assert n <= original.times_s.size
    for name in ('positions_m', 'velocities_mps', 'friction_n', 'control_n', 'command_m'):
        read, expected = getattr(result, name), getattr(original, name)[:n]
        present = np.isfinite(read)
        np.testing.assert_array_equal(read[present], expected[present], err_msg=name)


@FUZZ
@given(data=st.data())
def test_a_mutated_mcap_is_refused_in_one_line_or_read_correctly(corpus, data):
    mutation = data.draw(_mutations(len(corpus.data), len(corpus.other)))
    bag = corpus.write(_apply(corpus, mutation))
    try:
        loaded = load_run(bag)
    except RecordingError as error:
        _assert_documented(error, corpus)
    else:
        if loaded.result.scenario == corpus.result.scenario:
            _assert_correct_run(loaded, corpus)
    try:  # the player's reader: every message replayed is one that was recorded
        replayed = [(topic, message) for topic, _, message in iter_messages(scan_recording(bag))]
    except RecordingError as error:
        _assert_documented(error, corpus)
    else:
        assert set(replayed) <= corpus.messages


@FUZZ
@given(data=st.data())
def test_rcac_recover_of_a_mutated_mcap_keeps_only_recorded_messages(corpus, data):
    mutation = data.draw(_mutations(len(corpus.data), len(corpus.other)))
    bag = corpus.write(_apply(corpus, mutation))
    out = corpus.root / 'recovered'
    shutil.rmtree(out, ignore_errors=True)
    try:
        report = recover(bag, out)
    except RecordingError as error:
        _assert_documented(error, corpus)
        return
    if report.output is None:  # complete as it is
        assert mcap_file.scan(corpus.scratch_mcap).state == mcap_file.COMPLETE
        return
    found = []
    scan = mcap_file.scan(
        next(out.glob('*.mcap')), lambda c, _l, _p, _s, d: found.append((c.topic, d))
    )
    assert scan.state == mcap_file.COMPLETE and len(found) == report.messages
    assert set(found) <= corpus.messages


def _mutated_text(text: str):
    index = st.integers(0, len(text))
    return st.one_of(
        st.tuples(index, st.text(max_size=5)).map(lambda a: text[: a[0]] + a[1] + text[a[0] :]),
        st.tuples(index, index).map(lambda a: text[: min(a)] + text[max(a) :]),
        st.tuples(index, st.characters()).map(lambda a: text[: a[0]] + a[1] + text[a[0] + 1 :]),
    )


_yaml_scalars = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats()
    | st.text(max_size=10)
    | st.from_regex(r'[0-9]{4}-[0-9]{1,2}-[0-9]{1,2}', fullmatch=True)  # YAML dates, some invalid
)
_yaml_values = st.recursive(
    _yaml_scalars,
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=20,
)


@FUZZ
@given(data=st.data())
def test_a_mutated_metadata_yaml_is_refused_in_one_line_or_lists_the_file(corpus, data):
    real = corpus.metadata_yaml
    structured = st.builds(
        lambda value, key: yaml.safe_dump({'rosbag2_bagfile_information': {key: value}}),
        _yaml_values,
        st.sampled_from(['relative_file_paths', 'files', 'version']),
    )
    plain = st.lists(_yaml_scalars.map(str), min_size=1, max_size=3).map(
        lambda items: f'rosbag2_bagfile_information: {{relative_file_paths: [{", ".join(items)}]}}'
    )
    text = data.draw(
        st.one_of(
            _mutated_text(real).map(str.encode),
            structured.map(str.encode),
            plain.map(str.encode),
            st.text(max_size=200).map(str.encode),
            st.binary(max_size=200),
            st.integers(1, 1500).map(lambda depth: b'[' * depth + b']' * depth),
        )
    )
    bag = corpus.write(corpus.data)
    (bag / 'metadata.yaml').write_bytes(text)
    try:
        files = mcap_files(bag)
    except RecordingError as error:
        message = str(error)
        assert '\n' not in message and str(bag) in message, message
    else:
        assert files == [corpus.scratch_mcap]
