# study.sh SPEC LIMIT: distsph study SPEC into /tmp/study (resumable on the warm machine), stopped after LIMIT [s].
export WARP_CACHE_PATH=/tmp/wcache PYTHONUNBUFFERED=1
t0=$(date +%s)
nvidia-smi --query-gpu=name,driver_version --format=csv > $OUT/card.txt
timeout ${2:-540} python3 -m distsph.cli study $1 --out /tmp/study >> /tmp/study.log 2>&1
echo "study rc $? $(( $(date +%s) - t0 )) s"
cp /tmp/study.log $OUT/
tar czf $OUT/study.tar.gz --exclude=checkpoints --exclude='*.vtk*' -C /tmp study
tail -3 /tmp/study.log
