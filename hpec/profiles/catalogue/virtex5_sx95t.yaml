# Xilinx Virtex-5 SX95T: every number has value, unit, basis (datasheet | derived | assumed | unknown) and source.
key: virtex5_sx95t
name: Xilinx Virtex-5 SX95T
class: FPGA
year: 2008
group: thesis 2009
peak_fp32:
  value: 704.0
  unit: GFLOP/s
  basis: assumed
  source: '640 x 0.55 GHz x 2 FP32 ops/cycle; as the fixed-point figure: 640 DSP48E x 550 MHz x 2 (an upper bound; float needs
    several slices each)'
peak_int32:
  value: 704.0
  unit: GOP/s
  basis: derived
  source: 640 x 0.55 GHz x 2 INT32 ops/cycle; 640 DSP48E slices at 550 MHz, one 25x18 multiply-add each (integer/fixed point);
    Xilinx DS100
tdp:
  value: null
  unit: null
  basis: unknown
  source: 'depends on the design: Xilinx XPE estimates only'
power_typical:
  value: null
  unit: null
  basis: unknown
  source: design dependent
memory_bandwidth:
  value: null
  unit: null
  basis: unknown
  source: board dependent
caches:
  block_ram:
    value: 1119744
    unit: B
    basis: datasheet
    source: 'Xilinx DS100: 8,784 Kb block RAM (SX95T)'
radiation:
  tolerance: commercial, not radiation tolerant
notes: 'the DSP48E slices are fixed-point units: the FP32 figure is an upper bound, assumed'
