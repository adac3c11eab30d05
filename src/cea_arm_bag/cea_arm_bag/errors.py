"""The bag tools' exceptions: one base class, each message says which file and what is wrong."""


class BagError(Exception):
    """A bag cannot be read or written (missing, truncated, not MCAP, not ros2/cdr ...)."""


class BagExistsError(BagError):
    """The output file already exists; bags are never overwritten."""
