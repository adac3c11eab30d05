"""rosbag2-compatible MCAP bags for the CEA-LIST 6R arm: the bag library (writing, reading, recovery, run analysis), the recorder and replay nodes, the `bag` CLI."""

from .errors import BagError, BagExistsError
from .msgdef import full_message_definition
from .qos import offered_qos_yaml
from .reader import BagReader, TopicSummary
from .writer import BagWriter

__all__ = [
    "BagError", "BagExistsError", "BagReader", "BagWriter", "TopicSummary",
    "full_message_definition", "offered_qos_yaml",
]
