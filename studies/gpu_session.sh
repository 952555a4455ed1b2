#!/usr/bin/env bash
# Everything measured on the GPU machine in one device session, written under OUT.
# The machine has no taichi / warp-lang / pyoctomap / OpenCV: stage them first (see
# ../shared/device/stage-wheels.sh; pyoctomap's cp312 wheel unpacked into the same site), carry
# .data (the EuRoC pair as studies/gpu_stereo.py --save-pair writes it, OctoMap's scan) and
# set HPEC_DATA to it.
# slam needs the EuRoC and 3DMatch folders of ../shared/data under HPEC_DATA (the GPU machine has
# no Open3D: the ICP anchor is timed on the CPU, `hpec bench slam` there).
# studies/gpu_call.sh runs a share of these in one device call and packs its files into one .tgz.
#   usage: bash studies/gpu_session.sh OUT [stereo] [ogrid] [ogridk] [fiducial] [energy] [memory] [localise] [slam] [slambox] [slamsparse] [ahead] [cudatests] [taichihost] [atomics]
# HPEC_GPU_BACKENDS (default "warp taichi") picks the backends, HPEC_GPU_DEVICE (default cuda) the
# device (cpu for a dry run here).
set -uo pipefail
out=$1; shift
what=${*:-stereo ogrid}
mkdir -p "$out"
python3 -m hpec.cli info --json > "$out/gpu_info.json" || exit 1
status=0
for w in $what; do
  case $w in
    ogrid)
      for be in ${HPEC_GPU_BACKENDS:-warp taichi}; do   # Taichi keeps one arch per process: one process each
        python3 -m hpec.cli bench ogrid --scene synthetic --resolution 0.05 --max-range 5.6 --layout both \
          --backend $be --device ${HPEC_GPU_DEVICE:-cuda} --repeats 10 --min-time 1 --json "$out/ogrid_synthetic_$be.json" || status=1
        python3 -m hpec.cli bench ogrid --scene scan --resolution 0.1 --layout both \
          --backend $be --device ${HPEC_GPU_DEVICE:-cuda} --repeats 10 --min-time 1 --json "$out/ogrid_scan_$be.json" || status=1
      done ;;
    ogridk)  # the insertion's per-kernel GPU times (Warp on CUDA), for the study's cost model
      python3 studies/gpu_ogrid_kernels.py "$out/insert_kernels_warp.json" || status=1
      python3 studies/gpu_ogrid_kernels.py "$out/insert_kernels_sparse_warp.json" 50 sparse || status=1 ;;
    fiducial)
      for be in ${HPEC_GPU_BACKENDS:-warp taichi}; do
        python3 -m hpec.cli bench fiducial --backend $be --device ${HPEC_GPU_DEVICE:-cuda} --repeats 10 --min-time 1 \
          --json "$out/fiducial_$be.json" || status=1
      done
      # the host CPU's one-thread ceilings, so hpec study can predict its fiducial rows (named by
      # the folder's gpu_info.json as that host's, not this VM's)
      python3 -m hpec.cli bench peak --backend numpy --device cpu --repeats 10 --min-time 0.5 \
        --json "$out/host_peak_numpy.json" || status=1
      python3 -m hpec.cli bench stream --op triad --backend numpy --device cpu --repeats 5 --min-time 0.5 \
        --json "$out/host_stream_numpy.json" || status=1 ;;
    memory)
      for be in ${HPEC_GPU_BACKENDS:-warp taichi}; do
        python3 studies/gpu_memory.py $be "$out/memory_$be.json" ${HPEC_GPU_DEVICE:-cuda} || status=1
      done ;;
    localise)
      for be in ${HPEC_GPU_BACKENDS:-warp taichi}; do
        python3 studies/gpu_localise_profile.py $be ${HPEC_GPU_DEVICE:-cuda} "$out/localise_profile_$be.json" || status=1
      done ;;
    energy)
      for be in ${HPEC_GPU_BACKENDS:-warp taichi}; do
        python3 studies/gpu_energy.py $be "$out/energy_$be.json" || status=1
      done ;;
    slam)
      for be in ${HPEC_GPU_BACKENDS:-warp taichi}; do
        python3 -m hpec.cli bench slam --backend $be --device ${HPEC_GPU_DEVICE:-cuda} --no-icp --repeats 10 --min-time 1 \
          --pipeline "$HPEC_DATA/euroc_v1_01" --json "$out/slam_$be.json" || status=1
        python3 -m hpec.cli bench slam --backend $be --device ${HPEC_GPU_DEVICE:-cuda} --no-icp --repeats 3 --min-time 0 \
          --pipeline "$HPEC_DATA/euroc_v1_01" --pipeline-bounds auto --json "$out/slam_box_$be.json" || status=1
        # the A/B of the localiser's search and of the planner (the runs above: both on the device, the CUDA default),
        # alternated with a second run of the default so the pair's noise shows
        python3 -m hpec.cli bench slam --backend $be --device ${HPEC_GPU_DEVICE:-cuda} --no-icp --repeats 3 --min-time 0 \
          --pipeline "$HPEC_DATA/euroc_v1_01" --pipeline-bounds auto --pipeline-search host \
          --json "$out/slam_box_hostsearch_$be.json" || status=1
        python3 -m hpec.cli bench slam --backend $be --device ${HPEC_GPU_DEVICE:-cuda} --no-icp --repeats 3 --min-time 0 \
          --pipeline "$HPEC_DATA/euroc_v1_01" --pipeline-bounds auto --pipeline-plan host \
          --json "$out/slam_box_hostplan_$be.json" || status=1
        python3 -m hpec.cli bench slam --backend $be --device ${HPEC_GPU_DEVICE:-cuda} --no-icp --repeats 3 --min-time 0 \
          --pipeline "$HPEC_DATA/euroc_v1_01" --pipeline-bounds auto --json "$out/slam_box2_$be.json" || status=1
        python3 studies/slam_plan_profile.py $be ${HPEC_GPU_DEVICE:-cuda} "$HPEC_DATA/euroc_v1_01" \
          "$out/plan_profile_$be.json" || status=1
      done ;;
    slambox)  # the short form: the dense-box pipeline at the CUDA defaults, and the planners' profile
      for be in ${HPEC_GPU_BACKENDS:-warp taichi}; do
        python3 -m hpec.cli bench slam --backend $be --device ${HPEC_GPU_DEVICE:-cuda} --no-icp --repeats 3 --min-time 0 \
          --pipeline "$HPEC_DATA/euroc_v1_01" --pipeline-bounds auto --json "$out/slam_box_$be.json" || status=1
        python3 studies/slam_plan_profile.py $be ${HPEC_GPU_DEVICE:-cuda} "$HPEC_DATA/euroc_v1_01" \
          "$out/plan_profile_$be.json" || status=1
      done ;;
    ahead)  # the next stereo pair on a second CUDA stream (Warp): the tests on the card, then off / on / off / on
      python3 -m pytest -q -p no:cacheprovider tests/slam/test_pipeline.py -k ahead \
        --backend warp --device ${HPEC_GPU_DEVICE:-cuda} > "$out/ahead_tests.txt" 2>&1 || status=1
      tail -3 "$out/ahead_tests.txt"
      for run in $(seq "${HPEC_AHEAD_RUNS:-2}"); do  # pairs of off / on runs
        for a in off on; do
          python3 -m hpec.cli bench slam --backend warp --device ${HPEC_GPU_DEVICE:-cuda} --no-icp --repeats 3 --min-time 0 \
            --pipeline "$HPEC_DATA/euroc_v1_01" --pipeline-bounds auto --pipeline-ahead $a \
            --json "$out/slam_box_ahead_${a}_$run.json" || status=1
        done
      done ;;
    cudatests)  # the CUDA paths' agreement tests on the card (the stereo defaults, the pipeline's device paths, Taichi's graphs, the block map)
      for be in ${HPEC_GPU_BACKENDS:-warp taichi}; do   # one pytest process a backend (Taichi keeps one arch)
        { python3 -m pytest -q -p no:cacheprovider tests/stereo/test_sgm_agreement.py tests/slam/test_pipeline.py \
            tests/slam/test_edt_localise.py tests/slam/test_plan.py \
            -k "random or uint16 or words or tile or device or ahead or graph or reuse or grow" \
            --backend $be --device ${HPEC_GPU_DEVICE:-cuda} &&
          python3 -m pytest -q -p no:cacheprovider tests/ogrid/test_blocks.py --backend $be --device ${HPEC_GPU_DEVICE:-cuda}
        } > "$out/cuda_tests_$be.txt" 2>&1 || status=1
        tail -5 "$out/cuda_tests_$be.txt"
      done ;;
    slamsparse)  # the unbounded (block-sparse) pipeline, hpec slam's default, at the CUDA defaults
      for be in ${HPEC_GPU_BACKENDS:-warp taichi}; do
        python3 -m hpec.cli bench slam --backend $be --device ${HPEC_GPU_DEVICE:-cuda} --no-icp --repeats 3 --min-time 0 \
          --pipeline "$HPEC_DATA/euroc_v1_01" --json "$out/slam_sparse_$be.json" || status=1
      done ;;
    atomics)  # the atomic-minimum ceiling (the SGM selection's right-view pattern, distinct words, plain stores), Taichi
      python3 studies/gpu_atomic_ceiling.py ${HPEC_GPU_DEVICE:-cuda} "$out/atomic_ceiling.json" || status=1 ;;
    taichihost)  # Taichi's host costs: launches, ndarrays, reads (gpu_taichi_overhead.py), the SGM's kernels, the loop by call
      python3 studies/gpu_taichi_overhead.py ${HPEC_GPU_DEVICE:-cuda} "$out/taichi_overhead.json" || status=1
      python3 studies/gpu_taichi_overhead.py ${HPEC_GPU_DEVICE:-cuda} --sgm > "$out/taichi_sgm_kernels.txt" 2>&1 || status=1
      for l in sparse box; do
        python3 studies/gpu_taichi_host_time.py ${HPEC_GPU_DEVICE:-cuda} "$HPEC_DATA/euroc_v1_01" "$out/taichi_host_time_$l.json" $l \
          || status=1
      done ;;
    stereo)
      for be in ${HPEC_GPU_BACKENDS:-warp taichi}; do
        python3 studies/gpu_stereo.py $be "$out/stereo_$be.json" ${HPEC_GPU_DEVICE:-cuda} || status=1
      done ;;
  esac
done
exit $status
