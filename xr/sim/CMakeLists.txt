# xr/sim: the simulated-device OpenXR runtime (a shared library + manifest JSON).
