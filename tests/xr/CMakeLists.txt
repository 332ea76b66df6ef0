# tests of xr/ and xr/sim
