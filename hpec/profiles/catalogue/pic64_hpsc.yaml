# Microchip PIC64-HPSC (8x SiFive X280): every number has value, unit, basis (datasheet | derived | assumed | unknown) and source.
key: pic64_hpsc
name: Microchip PIC64-HPSC (8x SiFive X280)
class: SoC
year: 2025
group: space
peak_fp32:
  value: null
  unit: null
  basis: unknown
  source: vector FP32 throughput not published at the time of writing
peak_int32:
  value: null
  unit: null
  basis: unknown
  source: Microchip quotes up to 2 TOPS int8 for the AI extensions; int32 not published
tdp:
  value: null
  unit: null
  basis: unknown
  source: 'Microchip: scalable power; figure not published per configuration'
power_typical:
  value: null
  unit: null
  basis: unknown
  source: not published
memory_bandwidth:
  value: null
  unit: null
  basis: unknown
  source: not published
caches: {}
radiation:
  tolerance: radiation tolerant (space grade) and hardened variants announced
  tid_krad_si:
    value: null
    unit: null
    basis: unknown
    source: not published
notes: ''
