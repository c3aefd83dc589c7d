# fastmath_ab.sh [STEPS] [ROUNDS] [MILLIONS]: the particle-steps per second of the 2D wide-kernel channel at
# series B-fit's settings (MILLIONS particles, default 0.603153: fq03h17_2d's lattice) with the defaults and with
# numerics.fast_math=true, alternated ROUNDS times in one call (the machine is noisy: compare medians of one
# call). OLD="DIR ..." adds, in each round, the defaults of each older tree DIR, made here with
#     mkdir -p .devrun/tree_COMMIT && git archive COMMIT distsph benchmarks cases | tar -x -C .devrun/tree_COMMIT
# and carried with .devrun (its tables are labelled COMMIT: the part of DIR's name after "tree_").
# Writes $OUT/ab.txt and prints its PSPS lines. (Until 0fa4cc8 it also ran throughput.py --lean-launch, every
# kernel without the grid-stride loop; since 12968e9 that is how every kernel is built, and OLD=.devrun/tree_0fa4cc8
# compares the two.)
. "$(dirname "$0")/env.sh"
S=${1:-300}; R=${2:-3}; M=${3:-0.603153}
A="--sizes= --block-sizes= --sizes-2d $M --case-2d cases/solitary_e_2d_wide.toml --set physics.mach=0.025
   --set time.closing_softening=0.01 --set time.cfl=0.4 --no-reference --steps $S"
for r in $(seq "$R"); do
    for v in default fast_math ${OLD:-}; do
        echo "## round $r: $v" >> "$OUT/ab.txt"
        case $v in
            default) python3 benchmarks/throughput.py $A ;;
            fast_math) python3 benchmarks/throughput.py $A --set numerics.fast_math=true ;;
            *) (cd "$v" && DISTSPH_COMMIT="${v##*tree_}" python3 benchmarks/throughput.py $A) ;;
        esac 2>&1 | grep -v "^Module " >> "$OUT/ab.txt"
    done
done
grep -h "^## \|PSPS$" "$OUT/ab.txt"
