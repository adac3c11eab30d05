"""SequenceGaps: missed messages from DDS publication sequence numbers."""

from cea_arm_bag.sequence_gaps import SequenceGaps


def test_contiguous_numbers_miss_nothing_and_a_jump_counts_the_hole():
    gaps = SequenceGaps()
    assert [gaps.observe("/a", s, True) for s in (5, 6, 7)] == [0, 0, 0]  # first seen mid-stream
    assert gaps.observe("/a", 11, True) == 3
    assert gaps.observe("/a", 12, True) == 0
    assert gaps.observe("/a", 20, True) == 7
    assert gaps.missed == {"/a": 10}
    assert gaps.before_first == {"/a": 4}  # 1..4 went out before the first one seen


def test_topics_are_independent_and_a_restarted_writer_starts_again():
    gaps = SequenceGaps()
    for s in (1, 2, 3):
        gaps.observe("/a", s, True)
        gaps.observe("/b", 100 + s, True)
    assert gaps.observe("/a", 1, True) == 0  # a new writer numbers from 1 again
    assert gaps.observe("/a", 2, True) == 0
    assert gaps.missed == {}
    assert gaps.before_first == {"/b": 100}  # /a's writers were seen from their first message


def test_topics_with_several_writers_or_no_numbers_are_not_judged():
    gaps = SequenceGaps()
    for s in (1, 50, 2, 51):  # two writers interleaved
        assert gaps.observe("/multi", s, False) == 0
    assert gaps.observe("/x", 0, True) == 0 and gaps.observe("/x", 0, True) == 0
    gaps.observe("/m", 3, True)
    gaps.observe("/m", 9, False)  # a second writer appeared: forget the last number
    assert gaps.observe("/m", 10, True) == 0
    assert gaps.missed == {}
