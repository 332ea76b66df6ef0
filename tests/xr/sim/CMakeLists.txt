# tests of xr/sim through the Khronos loader
