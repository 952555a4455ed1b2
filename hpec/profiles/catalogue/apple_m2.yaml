# Apple M2 (10-core GPU): every number has value, unit, basis (datasheet | derived | assumed | unknown) and source.
key: apple_m2
name: Apple M2 (10-core GPU)
class: SoC
year: 2022
group: embedded today
peak_fp32:
  value: 3600
  unit: GFLOP/s
  basis: datasheet
  source: 'Apple M2 press release (June 2022): GPU 3.6 teraflops'
peak_int32:
  value: null
  unit: null
  basis: unknown
  source: not published
tdp:
  value: 20
  unit: W
  basis: assumed
  source: package power under combined load reported by reviews ~20 W; Apple publishes none
power_typical:
  value: null
  unit: null
  basis: unknown
  source: not published
memory_bandwidth:
  value: 100
  unit: GB/s
  basis: datasheet
  source: 'Apple M2 press release: 100 GB/s unified memory bandwidth'
caches:
  L2:
    value: 16777216
    unit: B
    basis: datasheet
    source: 'Apple: 16 MB shared L2 on the performance cluster'
radiation:
  tolerance: commercial, not radiation tolerant
notes: ''
