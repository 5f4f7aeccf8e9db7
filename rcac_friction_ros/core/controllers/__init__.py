"""Controllers behind one interface (:mod:`.base`): RCAC (:mod:`.rcac`) and a PID baseline
(:mod:`.pid`), selected by ``controller.type`` through :mod:`.registry`."""
