"""Bags made from recorded ones, for the tests of several packages (the bag tests, ``rerun``'s).

``copy_bag``: a bag of a recorded one's topics, renamed, filtered or with messages changed:
a damaged or older layout made from the sample, to see what a reader refuses.
"""

from __future__ import annotations

from .reader import BagReader
from .writer import BagWriter


def copy_bag(source, path, topics: dict, keep=None, only=None, transform=None) -> set:
    """Write ``path`` from the bag ``source``: each topic under the names ``topics`` maps it to
    (itself when absent; several names: one copy under each), of the source's topics ``only`` (all
    without it), the messages ``keep(name, index)`` accepts (all without ``keep``; index counts that
    topic's messages from 0), each as ``transform(name, index, data)`` returns it (as it is without
    ``transform``). Log and publish times, channel metadata and schemas are the source's:
    a bag of the new layout made from a recorded one. Returns the names that got messages (every
    topic stays registered, empty when ``keep`` took none)."""
    with BagReader(source) as bag, BagWriter(path) as out:
        ids, counts, kept = {}, {}, set()
        for topic, summary in bag.topics.items():
            if only is not None and topic not in only:
                continue
            for name in topics.get(topic, (topic,)):
                ids.setdefault(topic, []).append((name, out.add_topic(
                    name, summary.type_name, offered_qos_yaml=summary.metadata.get("offered_qos_profiles", "[]"),
                    type_hash=summary.metadata.get("topic_type_hash", ""))))
        for topic, log, pub, data in bag.messages(None if only is None else list(ids)):
            k = counts[topic] = counts.get(topic, -1) + 1
            for name, channel in ids[topic]:
                if keep is None or keep(name, k):
                    out.write(channel, data if transform is None else transform(name, k, data), log, pub)
                    kept.add(name)
    return kept
