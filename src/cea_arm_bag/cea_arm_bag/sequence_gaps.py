"""Messages a recorder did not get, from the DDS publication sequence numbers of each topic.

A DDS writer numbers its samples 1, 2, 3, ...; the number comes with each message's info
(``publication_sequence_number``). On a topic with one publisher, a jump from ``a`` to
``b > a + 1`` means ``b - a - 1`` messages were published but never reached the reader.
With several publishers the numbers of different writers interleave (the info does not say
which writer sent a message), so such topics are not judged; a number that goes back means
a new writer (a restarted publisher) and starts the count again. A first number above 1
(``before_first``) counts the messages a writer sent before the first one the reader got:
not a loss of the recording (it began mid-stream, or its reader matched late and the
writer, volatile or with a shorter history, kept nothing for it), but said too.
"""

from __future__ import annotations


class SequenceGaps:
    """Per topic: the last sequence number seen and the messages missed so far."""

    def __init__(self):
        self.last: dict[str, int] = {}
        self.missed: dict[str, int] = {}
        self.before_first: dict[str, int] = {}  # per topic: published before the first received

    def observe(self, topic: str, sequence: int, single_writer: bool) -> int:
        """Note ``sequence`` [1..] of a message of ``topic``; returns how many were missed just before it."""
        if not single_writer or sequence <= 0:
            self.last.pop(topic, None)
            return 0
        last = self.last.get(topic)
        self.last[topic] = sequence
        if last is None or sequence <= last:
            if sequence > 1:  # a writer's first message seen here, not its first one
                self.before_first[topic] = self.before_first.get(topic, 0) + sequence - 1
            return 0
        missed = sequence - last - 1
        if missed:
            self.missed[topic] = self.missed.get(topic, 0) + missed
        return missed
