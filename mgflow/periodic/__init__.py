"""The periodic steady state of a microgrid with its converters' switching (``mgflow pss``)."""
