# solitary.sh DEADLINE NAME,NAME,...: runs of benchmarks/solitary_2d.runs one after another, checkpointed by DEADLINE [s].
export WARP_CACHE_PATH=/tmp/wcache PYTHONUNBUFFERED=1
D=${1:-540}
python3 benchmarks/solitary_batch.py start /tmp/sol --runs benchmarks/solitary_2d.runs --only $2 --device cuda --serial --deadline $D --resume > /tmp/start.txt
python3 benchmarks/solitary_batch.py wait /tmp/sol --for $D --ckpt --out $OUT > $OUT/wait.txt 2>&1
tail -8 $OUT/wait.txt
