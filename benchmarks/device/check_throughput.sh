# GPU check, then throughput of this tree, of each variant in TP_VARIANTS and of each older checkout given,
# side by side; Nsight Compute last. CHECK=0 skips the GPU check, NCU=0 Nsight Compute, SIZES sets the new
# tree's sizes [millions] (default 1.384,5.536).
# TP_VARIANTS: "label=throughput.py args;label=args;..." e.g. "cap0=--set numerics.cuda_max_registers=0".
. "$(dirname "$0")/env.sh"
R=/tmp/r; rm -rf $R; mkdir -p $R
nvidia-smi --query-gpu=name,driver_version,clocks.sm,clocks.max.sm --format=csv > $R/card.txt
t0=$(date +%s); T() { echo "$1 $(( $(date +%s) - t0 )) s" | tee -a $R/times.txt; tar czf $OUT/check_throughput.tar.gz -C /tmp r; }
TP="python3 benchmarks/throughput.py --block-sizes= --steps 30"
[ "${CHECK:-1}" = 0 ] || timeout 140 python3 benchmarks/gpu_check.py .devrun/ref > $R/gpu_check.md 2> $R/gpu_check.err; T gpu_check
timeout 120 $TP --sizes ${SIZES:-1.384,5.536} --sizes-2d 0.27 --out $R/tp_new.md > $R/tp_new.log 2>&1; T new
IFS=';' read -ra VARS <<< "${TP_VARIANTS:-}"
for v in "${VARS[@]}"; do
  timeout 100 $TP --sizes 1.384 --no-reference ${v#*=} --out $R/tp_${v%%=*}.md > $R/tp_${v%%=*}.log 2>&1; T ${v%%=*}
done
for old in "$@"; do
  (cd $old && timeout 90 $TP --sizes 1.384,5.536 --no-reference --out $R/tp_$(basename $old).md > $R/tp_$(basename $old).log 2>&1); T $old
done
[ "${NCU:-1}" = 0 ] || timeout 70 ncu --clock-control none -k regex:"derivatives|renormalized" --launch-skip 2 --launch-count 2 --section SpeedOfLight --section Occupancy --section LaunchStats --section WarpStateStats --section MemoryWorkloadAnalysis python3 benchmarks/device/ncu_case_e.py 2 > $R/ncu.txt 2>&1; T ncu
cat $R/times.txt; tail -9 $R/gpu_check.md; grep -h PSPS $R/tp_*.log; grep -E "Registers Per|Achieved Occupancy|Duration" $R/ncu.txt
