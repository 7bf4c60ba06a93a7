"""The MAVLink side, in layers: links move bytes, the codec frames them, handlers map messages."""
