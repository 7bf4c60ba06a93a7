"""Software-in-the-loop simulation: truth, sensor error models, register-level fake devices,
fake serial link and fake autopilot. Only tests and the CLI's ``sitl`` command import it."""
