# TI OMAP3530 (Cortex-A8 600 MHz + C64x+ DSP 430 MHz): every number has value, unit, basis (datasheet | derived | assumed | unknown) and source.
key: omap3530
name: TI OMAP3530 (Cortex-A8 600 MHz + C64x+ DSP 430 MHz)
class: SoC
year: 2008
group: thesis 2009
peak_fp32:
  value: 2.4
  unit: GFLOP/s
  basis: derived
  source: '1 x 0.6 GHz x 4 FP32 ops/cycle; NEON: 2 FP32 lanes x multiply-accumulate (2 flops) a cycle (VFPLite not pipelined);
    TI OMAP3530 datasheet SPRS507 (clocks)'
peak_int32:
  value: 3.44
  unit: GOP/s
  basis: datasheet
  source: 'C64x+ DSP at 430 MHz: 3440 MMACS (8 16-bit MACs/cycle), TI SPRS507'
tdp:
  value: 1.8
  unit: W
  basis: assumed
  source: typical SoC power at full load, BeagleBoard measurements ~1.5-2 W
power_typical:
  value: null
  unit: null
  basis: unknown
  source: not published
memory_bandwidth:
  value: 1.3
  unit: GB/s
  basis: datasheet
  source: LPDDR 166 MHz 32-bit = 1.33 GB/s, TI SPRS507
caches:
  L1d:
    value: 16384
    unit: B
    basis: datasheet
    source: 'Cortex-A8: 16 KB L1 data, TI SPRS507; checked 2026-12-15 against the OMAP 3430 (the same Cortex-A8 subsystem;
      not a page about the 3530 itself): anandtech.com (Droid X review) says the 3630 doubled the 3430''s L1 to 32 KB
      data'
  L2:
    value: 262144
    unit: B
    basis: datasheet
    source: '256 KB L2, TI SPRS507; checked 2026-12-15 against the OMAP 3430: its L2 is 256 KB (anandtech.com, Droid X
      review)'
radiation:
  tolerance: commercial, not radiation tolerant
notes: ''
