# tests of the xr layer against xr/sim
