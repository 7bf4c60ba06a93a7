"""The live bridge: links move bytes, the codec frames them, handlers map messages; the event loop
and the runner tie them to the pipeline. It never imports the log tools (:mod:`mavnav.logs`)."""
