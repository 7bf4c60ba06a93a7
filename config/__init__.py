"""The configuration files shipped in the wheel as ``mavnav.config_files``: ``sitl.toml``,
``hardware.toml``, the noise presets in ``noise/`` and the systemd unit ``mavnav.service``.

Read them with :mod:`importlib.resources` (see :mod:`mavnav.config_files_access`); ``mavnav config
init DIR`` writes editable copies."""
