# tests of xr/sim (the simulated runtime through the real Khronos loader) and of the xr layer.
add_subdirectory(sim)
add_subdirectory(layer)
