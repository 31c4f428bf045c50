"""The controller outside the simulation: the discrete ``Controller``, its C export, and python-control
interop."""
