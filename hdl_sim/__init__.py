"""HDL simulation: Q16.16 quantisation, self-checking testbench generation against the C target,
and runners for Icarus Verilog, Verilator and GHDL (see docs/hdl.md)."""
