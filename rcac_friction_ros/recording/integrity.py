"""Which samples a per-sample topic covers, and which of its messages had to be set aside.

Sample k of a run has the stamp k h (integer ns), and a run has the scenario's n_samples
samples, so a message stands for a sample only with a stamp exactly k h, 0 <= k < n_samples,
and only the first message of a sample counts. Nothing is sized from a stamp: the counts cover
the valid k alone (at most n_samples bytes per topic) and every other message is counted by
reason (:data:`~rcac_friction_ros.interface.events.DROP_REASONS` names). The recorder counts
while it records (:class:`SampleTracker`, from the stamp alone); the reader counts again from
the file (:func:`topic_integrity`), where decoding adds the reasons of the payload.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..interface.events import DUPLICATE, MALFORMED, OFF_GRID, OUT_OF_WINDOW

EXAMPLES_SHOWN = 5


def sample_index(stamp_ns: int, sample_period_ns: int) -> tuple[int, bool]:
    """(k, on_grid): k = round(stamp / h) and whether stamp == k h exactly."""
    k = (stamp_ns + sample_period_ns // 2) // sample_period_ns
    return k, k * sample_period_ns == stamp_ns


@dataclass(frozen=True)
class TopicIntegrity:
    """How completely one topic covers the samples of a run.

    Attributes
    ----------
    topic : topic name.
    messages : messages seen (dropped ones included).
    first_sample, last_sample : smallest and largest k taken (None without any).
    expected_samples : the samples 0 .. expected_samples - 1 the topic should cover (the run's
        extent: up to the last sample of /plant/measurement).
    missing : samples of 0 .. expected_samples - 1 without a message.
    gaps : of those, the ones before the topic's own last sample (lost in between; after its
        last message a publisher may simply have stopped with the run).
    dropped : messages set aside, by reason (malformed, wrong_length, non_finite, off_grid,
        out_of_window: k < 0 or k >= n_samples, duplicate: a second message for a sample).
    beyond : valid messages with expected_samples <= k < n_samples (after the run's extent).
    missing_examples : the first few missing k.
    """

    topic: str
    messages: int
    first_sample: int | None
    last_sample: int | None
    expected_samples: int
    missing: int
    gaps: int
    dropped: Mapping[str, int] = field(default_factory=dict)
    beyond: int = 0
    missing_examples: tuple[int, ...] = ()

    @property
    def duplicates(self) -> int:
        return self.dropped.get(DUPLICATE, 0)

    @property
    def off_grid(self) -> int:
        return self.dropped.get(OFF_GRID, 0)

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())

    @property
    def complete(self) -> bool:
        return self.missing == 0 and self.dropped_total == 0

    def missing_line(self) -> str:
        """One line: ``/controller/force: 2 of 20000 samples missing (k = 7, 9)``."""
        shown = ', '.join(str(k) for k in self.missing_examples)
        more = ', ...' if self.missing > len(self.missing_examples) else ''
        return (
            f'{self.topic}: {self.missing} of {self.expected_samples} samples missing '
            f'(k = {shown}{more})'
        )

    def describe(self) -> str:
        """One line: ``/plant/measurement: 20000 messages, k 0..19999, complete``."""
        if self.first_sample is None:
            text = f'{self.topic}: {self.messages} messages, no valid sample'
        else:
            text = (
                f'{self.topic}: {self.messages} messages, '
                f'k {self.first_sample}..{self.last_sample}'
            )
        problems = []
        if self.missing:
            shown = ', '.join(str(k) for k in self.missing_examples)
            more = ', ...' if self.missing > len(self.missing_examples) else ''
            problems.append(f'{self.missing} missing (k = {shown}{more})')
        problems += [f'{count} {reason}' for reason, count in self.dropped.items() if count]
        return text + (', ' + ', '.join(problems) if problems else ', complete')

    def as_dict(self) -> dict:
        return {
            'messages': self.messages,
            'first_sample': self.first_sample,
            'last_sample': self.last_sample,
            'expected_samples': self.expected_samples,
            'missing': self.missing,
            'gaps': self.gaps,
            'duplicates': self.duplicates,
            'off_grid': self.off_grid,
            'beyond': self.beyond,
            'dropped': {reason: count for reason, count in self.dropped.items() if count},
            'missing_examples': list(self.missing_examples),
        }


def _integrity(
    topic: str,
    messages: int,
    counts: np.ndarray,
    expected: int,
    dropped: Mapping[str, int],
) -> TopicIntegrity:
    """From ``counts[k]`` (messages taken for valid sample k) and the drops."""
    seen = np.flatnonzero(counts)
    first = int(seen[0]) if seen.size else None
    last = int(seen[-1]) if seen.size else None
    covered = np.zeros(expected, dtype=bool)
    inside = seen[seen < expected]
    covered[inside] = True
    missing_k = np.flatnonzero(~covered)
    gaps = int(np.count_nonzero(missing_k <= last)) if last is not None else 0
    return TopicIntegrity(
        topic=topic,
        messages=int(messages),
        first_sample=first,
        last_sample=last,
        expected_samples=int(expected),
        missing=int(missing_k.size),
        gaps=gaps,
        dropped={reason: int(count) for reason, count in dropped.items() if count},
        beyond=int(np.count_nonzero(seen >= expected)),
        missing_examples=tuple(int(k) for k in missing_k[:EXAMPLES_SHOWN]),
    )


def topic_integrity(
    topic: str,
    messages: int,
    samples: np.ndarray,
    n_samples: int,
    expected: int,
    dropped: Mapping[str, int],
) -> TopicIntegrity:
    """The integrity of a topic whose taken messages have the sample indices ``samples``
    (each valid and distinct: 0 <= k < n_samples)."""
    samples = np.asarray(samples, dtype=np.int64)
    counts = np.zeros(n_samples, dtype=np.uint8)
    counts[samples] = 1
    return _integrity(topic, messages, counts, min(expected, n_samples), dropped)


class SampleTracker:
    """Counts, from the stamps alone, the messages of a per-sample topic while it is recorded
    (about 0.5 us per message); memory at most ``n_samples`` bytes, however far off a stamp is.
    """

    def __init__(self, topic: str, n_samples: int, capacity: int = 4096):
        if n_samples < 0:
            raise ValueError(f'n_samples = {n_samples} is invalid: allowed >= 0')
        self.topic = topic
        self.n_samples = int(n_samples)
        self._counts = bytearray(min(capacity, self.n_samples))
        self._messages = 0
        self._dropped = dict.fromkeys((MALFORMED, OFF_GRID, OUT_OF_WINDOW, DUPLICATE), 0)

    def add(self, k: int, on_grid: bool = True) -> None:
        """One message for sample k (stamp exactly k h when ``on_grid``)."""
        self._messages += 1
        if not on_grid:
            self._dropped[OFF_GRID] += 1
            return
        if not 0 <= k < self.n_samples:
            self._dropped[OUT_OF_WINDOW] += 1
            return
        counts = self._counts
        if k >= len(counts):
            counts.extend(
                bytes(min(max(len(counts), k + 1 - len(counts)), self.n_samples - len(counts)))
            )
        if counts[k]:
            self._dropped[DUPLICATE] += 1
        else:
            counts[k] = 1

    def add_stamp(self, stamp_ns: int | None, sample_period_ns: int) -> None:
        """One message with header stamp ``stamp_ns`` (None: no stamp could be read)."""
        if stamp_ns is None:
            self._messages += 1
            self._dropped[MALFORMED] += 1
            return
        k = (stamp_ns + sample_period_ns // 2) // sample_period_ns
        self.add(k, k * sample_period_ns == stamp_ns)

    @property
    def messages(self) -> int:
        return self._messages

    def _array(self) -> np.ndarray:
        return np.frombuffer(bytes(self._counts), dtype=np.uint8)

    def last_sample(self) -> int | None:
        seen = np.flatnonzero(self._array())
        return int(seen[-1]) if seen.size else None

    def summary(self, expected_samples: int | None = None) -> TopicIntegrity:
        """Counts over 0 .. expected_samples - 1 (default: up to the last sample seen)."""
        if expected_samples is None:
            last = self.last_sample()
            expected_samples = 0 if last is None else last + 1
        expected = min(int(expected_samples), self.n_samples)
        return _integrity(self.topic, self._messages, self._array(), expected, self._dropped)


__all__ = ['SampleTracker', 'TopicIntegrity', 'sample_index', 'topic_integrity']
