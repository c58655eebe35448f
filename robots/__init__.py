"""Robot descriptions bundled with ilic (installed as ``ilic.robots``)."""
