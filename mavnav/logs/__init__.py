"""The offline log tools: tlog reading and writing, recording, replay, import of PX4/ArduPilot
logs, comparison, Allan deviation and plots. They may use the live bridge's codec and messages."""
