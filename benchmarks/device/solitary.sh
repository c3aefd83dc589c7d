# solitary.sh DEADLINE NAME,NAME,...: runs of benchmarks/solitary_2d.runs one after another, checkpointed by DEADLINE [s].
# What comes back: $OUT/results.tar.gz (logs, run.h5, config.toml), cut into 15 MiB pieces
# (results.tar.gz.part-aa, -ab, ...; cat them to rebuild) when larger, the device allowing 16 MiB a file;
# ckpt_NAME.tar for each unfinished run; wait.txt.
export WARP_CACHE_PATH=/tmp/wcache PYTHONUNBUFFERED=1
D=${1:-540}
python3 benchmarks/solitary_batch.py start /tmp/sol --runs benchmarks/solitary_2d.runs --only $2 --device cuda --serial --deadline $D --resume > /tmp/start.txt
python3 benchmarks/solitary_batch.py wait /tmp/sol --for $D --ckpt --out $OUT > $OUT/wait.txt 2>&1
if [ "$(stat -c %s $OUT/results.tar.gz)" -gt 15728640 ]; then
    (cd $OUT && split -b 15M results.tar.gz results.tar.gz.part- && rm results.tar.gz)
fi
tail -12 $OUT/wait.txt
ls -la $OUT
