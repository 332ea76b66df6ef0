# xr/: OpenXR application side (binds, runtime choice, session lifecycle). Owned by the xr work.
add_subdirectory(sim)
