# fastmath_ab.sh [STEPS] [ROUNDS] [MILLIONS]: the particle-steps per second of the 2D wide-kernel channel at
# series B-fit's settings (MILLIONS particles, default 0.603153: fq03h17_2d's lattice) with the defaults and with
# numerics.fast_math=true, alternated ROUNDS times in one call (the machine is noisy: compare medians of one
# call). Writes $OUT/ab.txt and prints its PSPS lines. (Until 0fa4cc8 it also ran throughput.py --lean-launch,
# every kernel without the grid-stride loop; since then that is how every kernel is built, and an older
# checkout beside this tree, check_throughput.sh, compares the two.)
. "$(dirname "$0")/env.sh"
S=${1:-300}; R=${2:-3}; M=${3:-0.603153}
T="python3 benchmarks/throughput.py --sizes= --block-sizes= --sizes-2d $M --case-2d cases/solitary_e_2d_wide.toml
   --set physics.mach=0.025 --set time.closing_softening=0.01 --set time.cfl=0.4 --no-reference --steps $S"
for r in $(seq "$R"); do
    for v in default fast_math; do
        case $v in default) a="" ;; fast_math) a="--set numerics.fast_math=true" ;; esac
        echo "## round $r: $v" >> "$OUT/ab.txt"
        $T $a 2>&1 | grep -v "^Module " >> "$OUT/ab.txt"
    done
done
grep -h "^## \|PSPS$" "$OUT/ab.txt"
