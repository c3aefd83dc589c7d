# study.sh SPEC LIMIT [OUTDIR]: distsph study SPEC into OUTDIR (default /tmp/study; resumable on the warm
# machine), stopped after LIMIT [s]; the log and the study folder (no checkpoints, no VTK) come back.
. "$(dirname "$0")/env.sh"
O=${3:-/tmp/study}; N=$(basename $O)
t0=$(date +%s)
nvidia-smi --query-gpu=name,driver_version --format=csv > $OUT/card.txt
timeout ${2:-540} python3 -m distsph.cli study $1 --out $O >> /tmp/$N.log 2>&1
echo "study rc $? $(( $(date +%s) - t0 )) s"
cp /tmp/$N.log $OUT/
tar czf $OUT/$N.tar.gz --exclude=checkpoints --exclude='*.vtk*' -C $(dirname $O) $N
tail -3 /tmp/$N.log
