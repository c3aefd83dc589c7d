# solitary.sh DEADLINE NAME,NAME,...: runs of benchmarks/solitary_2d.runs (or of the runs file $RUNS names) one
# after another, checkpointed by DEADLINE [s].
# What comes back: $OUT/results.tar.gz (logs, run.h5, config.toml), ckpt_NAME.tar for each unfinished run
# and wait.txt; a tar larger than 15 MiB comes in pieces (NAME.part-aa, -ab, ...; cat them to rebuild),
# the device returning at most 16 MiB a file.
. "$(dirname "$0")/env.sh"
D=${1:-540}
# A run an earlier session left unfinished comes back as results.tar.gz and ckpt_NAME.tar; unpacked into
# .devrun/sol and carried (README.md here), it is copied into /tmp/sol where that lacks it, and --resume goes on.
if [ -d .devrun/sol ]; then
    mkdir -p /tmp/sol
    for d in .devrun/sol/*/; do
        n=$(basename "$d")
        [ -e "/tmp/sol/$n" ] || { cp -r "$d" "/tmp/sol/$n" && cp ".devrun/sol/$n.log" /tmp/sol/ 2>/dev/null; echo "resuming $n from .devrun/sol"; }
    done
fi
python3 benchmarks/solitary_batch.py start /tmp/sol --runs "${RUNS:-benchmarks/solitary_2d.runs}" --only $2 --device cuda --serial --deadline $D --resume > /tmp/start.txt
python3 benchmarks/solitary_batch.py wait /tmp/sol --for $D --ckpt --out $OUT > $OUT/wait.txt 2>&1
for f in $OUT/*.tar $OUT/*.tar.gz; do
    if [ -f "$f" ] && [ "$(stat -c %s "$f")" -gt 15728640 ]; then
        (cd $OUT && split -b 15M "$(basename "$f")" "$(basename "$f").part-" && rm "$(basename "$f")")
    fi
done
tail -12 $OUT/wait.txt
ls -la $OUT
